"""The zoo-format hyperparameter files and their loader (medrob_gym.rl.config)."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import pytest
import stable_baselines3
import yaml
from torch import nn

from medrob_gym.errors import ConfigError
from medrob_gym.rl.config import (
    ALGOS,
    CONFIG_DIR,
    ZOO_KEYS,
    known_keys,
    load_config,
    parse_override,
    parse_safe_expression,
    read_config_file,
)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "cfg.yml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("algo", ALGOS)
def test_every_shipped_file_loads_with_a_default_block(algo: str) -> None:
    blocks = read_config_file(algo)
    assert "default" in blocks
    for section in blocks:
        cfg = load_config(algo, section)
        assert cfg.section == section
        assert cfg.n_timesteps > 0 and cfg.n_envs >= 1


@pytest.mark.parametrize("algo", ALGOS)
def test_shipped_floats_are_written_with_a_dot(algo: str) -> None:
    """YAML 1.1 (safe_load, rl_zoo3) reads 1e-4 as a string; 1.0e-4 is a float."""
    text = (CONFIG_DIR / f"{algo}.yml").read_text(encoding="utf-8")
    code = "\n".join(line.split("#", 1)[0] for line in text.splitlines())
    assert not re.search(r"(?<![\d.])\d+[eE][-+]?\d", code)


@pytest.mark.parametrize("algo", ALGOS)
def test_schema_keys_are_constructor_arguments(algo: str) -> None:
    """Every non-zoo key we accept is an argument of the SB3 class (guards against drift)."""
    cls = getattr(stable_baselines3, algo.upper())
    params = set(inspect.signature(cls).parameters)
    for key in known_keys(algo):
        assert key in ZOO_KEYS or key in params, key


def test_unknown_env_id_falls_back_to_default() -> None:
    cfg = load_config("ppo", "NoSuchEnv-v0")
    assert cfg.section == "default"
    assert cfg.env_id == "NoSuchEnv-v0"


def test_unknown_key_is_rejected_naming_file_env_and_key(tmp_path: Path) -> None:
    path = write(
        tmp_path, "Pendulum-v1:\n  n_timesteps: 100\n  n_stepz: 64\ndefault:\n  n_timesteps: 1\n"
    )
    with pytest.raises(ConfigError) as exc:
        load_config("ppo", "default", path)  # every block is checked, not only the one used
    msg = str(exc.value)
    assert str(path) in msg and "Pendulum-v1" in msg and "'n_stepz'" in msg


def test_key_of_another_algorithm_is_rejected_with_a_hint(tmp_path: Path) -> None:
    path = write(tmp_path, "default:\n  n_timesteps: 100\n  buffer_size: 1000\n")
    with pytest.raises(ConfigError, match=r"'buffer_size'.*sac/td3 key"):
        load_config("ppo", "X-v0", path)


@pytest.mark.parametrize(
    ("line", "pattern"),
    [
        ("n_steps: abc", r"'n_steps' must be int"),
        ("n_steps: 1.5", r"'n_steps' must be int"),
        ("n_steps: true", r"'n_steps' must be int"),
        ("gamma: high", r"'gamma' must be float"),
        ("learning_rate: 1e-4", r"write it with a dot"),
        ("learning_rate: exp_0.1", r"'learning_rate' must be float \| 'lin_<float>'"),
        ("normalize_advantage: 1", r"'normalize_advantage' must be bool"),
        ("policy: MyPolicy", r"'policy' must be"),
        ("policy_kwargs: [64, 64]", r"'policy_kwargs' must be mapping"),
        ("normalize: {norm_obs: true, bogus: 1}", r"unknown VecNormalize argument"),
    ],
)
def test_wrong_type_is_rejected(tmp_path: Path, line: str, pattern: str) -> None:
    path = write(
        tmp_path, f"MedRob/Tracking-v0:\n  n_timesteps: 100\n  {line}\ndefault:\n  n_timesteps: 1\n"
    )
    with pytest.raises(ConfigError, match=pattern) as exc:
        load_config("ppo", "MedRob/Tracking-v0", path)
    assert "MedRob/Tracking-v0" in str(exc.value) and str(path) in str(exc.value)


def test_file_level_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_config("ppo", "X-v0", tmp_path / "missing.yml")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config("ppo", "X-v0", write(tmp_path, "default: [unclosed\n"))
    # safe_load: no Python object tags
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(
            "ppo", "X-v0", write(tmp_path, "default: !!python/object/apply:os.system ['true']\n")
        )
    with pytest.raises(ConfigError, match="no block for 'X-v0' and no 'default'"):
        load_config("ppo", "X-v0", write(tmp_path, "Y-v0:\n  n_timesteps: 1\n"))
    with pytest.raises(ConfigError, match="'n_timesteps' is required"):
        load_config("ppo", "X-v0", write(tmp_path, "default:\n  n_steps: 8\n"))
    with pytest.raises(ConfigError, match="unknown algorithm"):
        load_config("dqn", "X-v0")


def test_zoo_style_strings_are_parsed_without_eval() -> None:
    value = parse_safe_expression(
        "dict(net_arch=dict(pi=[64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-2)"
    )
    assert value == {
        "net_arch": {"pi": [64], "vf": [64, 64]},
        "activation_fn": nn.Tanh,
        "log_std_init": -2,
    }
    assert parse_safe_expression("{'norm_obs': True, 'clip_obs': 5.0}") == {
        "norm_obs": True,
        "clip_obs": 5.0,
    }
    assert parse_safe_expression("dict(train_freq=(1, 'episode'))") == {
        "train_freq": (1, "episode")
    }


@pytest.mark.parametrize(
    "text",
    [
        "__import__('os').system('true')",
        "dict(a=open('x'))",
        "os.system",
        "nn.Module.__subclasses__()",
        "[1] * 10",
        "dict(**{'a': 1})",
        "lambda: 0",
        "dict(net_arch=[64], activation_fn=nn.functional.relu)",
    ],
)
def test_unsafe_strings_are_rejected(text: str) -> None:
    with pytest.raises(ValueError):
        parse_safe_expression(text)


def test_unsafe_string_in_a_file_is_a_config_error(tmp_path: Path) -> None:
    path = write(
        tmp_path, "default:\n  n_timesteps: 1\n  policy_kwargs: \"dict(x=__import__('os'))\"\n"
    )
    with pytest.raises(ConfigError, match=r"default: key 'policy_kwargs'.*not allowed"):
        load_config("ppo", "X-v0", path)


def test_values_are_converted_as_rl_zoo3_would(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        "default:\n"
        "  n_timesteps: !!float 2e4\n"
        '  normalize: "dict(norm_obs=True, norm_reward=False)"\n'
        "  train_freq: [1, episode]\n"
        "  noise_type: normal\n"
        "  noise_std: 0.1\n"
        '  policy_kwargs: "dict(net_arch=[32])"\n',
    )
    cfg = load_config("td3", "X-v0", path)
    assert cfg.n_timesteps == 20000 and isinstance(cfg.n_timesteps, int)
    assert cfg.normalize == {"norm_obs": True, "norm_reward": False}
    assert cfg.algo_kwargs == {"train_freq": [1, "episode"], "policy_kwargs": {"net_arch": [32]}}
    assert (cfg.noise_type, cfg.noise_std) == ("normal", 0.1)
    # the raw block (stored in agents) is what the file says, JSON-able
    assert cfg.raw["policy_kwargs"] == "dict(net_arch=[32])"


def test_noise_type_needs_noise_std(tmp_path: Path) -> None:
    path = write(tmp_path, "default:\n  n_timesteps: 1\n  noise_type: normal\n")
    with pytest.raises(ConfigError, match="needs 'noise_std'"):
        load_config("sac", "X-v0", path)


def test_env_wrapper_only_from_allowed_modules(tmp_path: Path) -> None:
    ok = write(
        tmp_path,
        "default:\n  n_timesteps: 1\n  env_wrapper:\n    - gymnasium.wrappers.ClipAction\n",
    )
    assert load_config("ppo", "X-v0", ok).env_wrapper == ["gymnasium.wrappers.ClipAction"]
    bad = write(tmp_path, "default:\n  n_timesteps: 1\n  env_wrapper: os.system\n")
    with pytest.raises(ConfigError, match="not from an allowed module"):
        load_config("ppo", "X-v0", bad)


def test_command_line_overrides_are_checked() -> None:
    cfg = load_config("ppo", "Pendulum-v1")
    new = parse_override(
        cfg, {"n_steps": "64", "learning_rate": "1.0e-4", "policy_kwargs": "{net_arch: [8]}"}
    )
    assert new.algo_kwargs["n_steps"] == 64
    assert new.algo_kwargs["learning_rate"] == pytest.approx(1.0e-4)
    assert new.algo_kwargs["policy_kwargs"] == {"net_arch": [8]}
    assert new.raw["n_steps"] == 64 and cfg.raw["n_steps"] == 1024  # cfg unchanged
    with pytest.raises(ConfigError, match=r"with --hyperparams.*'n_steps' must be int"):
        parse_override(cfg, {"n_steps": "many"})
    with pytest.raises(ConfigError, match="unknown key 'bogus'"):
        parse_override(cfg, {"bogus": "1"})


def test_shipped_files_are_plain_yaml_mappings() -> None:
    """What rl_zoo3 reads: yaml.safe_load gives {env id: {key: value}}."""
    for algo in ALGOS:
        data = yaml.safe_load((CONFIG_DIR / f"{algo}.yml").read_text(encoding="utf-8"))
        assert all(isinstance(block, dict) and "n_timesteps" in block for block in data.values())
