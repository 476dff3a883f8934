"""The zoo-format hyperparameter files and their loader (medrob_gym.rl.config)."""

from __future__ import annotations

import inspect
import re
from pathlib import Path
from typing import Any

import pytest
import stable_baselines3
import yaml
from medrob_gym.baselines.sb3 import algo_class
from torch import nn

from medrob_gym.errors import ConfigError
from medrob_gym.rl.config import (
    ALGOS,
    CONFIG_DIR,
    NOT_IN_FILE,
    ZOO_KEYS,
    default_policy,
    known_keys,
    load_config,
    parse_override,
    parse_safe_expression,
    read_config_file,
)
from medrob_gym.rl.train import Args as TrainArgs
from medrob_gym.rl.train import build_model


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
    params = set(inspect.signature(algo_class(algo)).parameters)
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
    # n_epochs: a PPO key, so the file is no other algorithm's: the key's own hint
    path = write(tmp_path, "default:\n  n_timesteps: 100\n  n_epochs: 5\n  buffer_size: 1000\n")
    with pytest.raises(ConfigError, match=r"'buffer_size'.*sac/td3 key"):
        load_config("ppo", "X-v0", path)
    path = write(tmp_path, "default:\n  n_timesteps: 100\n  buffer_size: 1000\n")
    with pytest.raises(
        ConfigError, match=r"cfg.yml looks like a SAC or TD3 config \(key buffer_size is SAC's"
    ):
        load_config("ppo", "X-v0", path)


@pytest.mark.parametrize(
    ("algo", "name", "message"),
    [
        (
            "sac",
            "ppo.yml",
            "looks like a PPO config (keys gae_lambda, n_epochs, clip_range are PPO's); "
            "pass --algo ppo or a SAC config",
        ),
        (
            "ppo",
            "ppo_lstm.yml",
            "looks like a RecurrentPPO config (policy MlpLstmPolicy is RecurrentPPO's); "
            "pass --algo ppo_lstm or a PPO config",
        ),
        ("a2c", "ppo.yml", "looks like a PPO config (keys batch_size, n_epochs, clip_range are"),
        ("ppo", "sac.yml", "looks like a SAC config (keys buffer_size, learning_starts, tau, "),
    ],
)
def test_another_algorithms_file_is_named_so(algo: str, name: str, message: str) -> None:
    """Caught: ``--algo sac --config ppo.yml`` blamed "CartPole-v1: unknown key 'gae_lambda'",
    as if the file had a typo, instead of the --algo/--config mismatch."""
    path = CONFIG_DIR / name
    with pytest.raises(ConfigError) as exc:
        load_config(algo, "CartPole-v1", path)
    assert str(exc.value).startswith(f"{path} {message}")


def test_a_shipped_file_of_another_algorithm_with_shared_keys_is_refused(tmp_path: Path) -> None:
    """Caught: ``--algo td3 --config configs/sac.yml`` trained TD3 on SAC's tuned blocks
    without a word (they use only keys TD3 takes too, so the key check above passes)."""
    for algo, name, owner in [("td3", "sac.yml", "SAC"), ("sac", "td3.yml", "TD3")]:
        path = CONFIG_DIR / name
        with pytest.raises(ConfigError) as exc:
            load_config(algo, "MedRob/Tracking-v0", path)
        ours = algo_class(algo).__name__
        assert str(exc.value) == (
            f"{path}: the shipped {owner} config (its blocks were tuned for {owner}), not a "
            f"{ours} one; leave out --config for {ours}'s own (configs/{algo}.yml), pass "
            f"--algo {owner.lower()}, or copy {name} under another name to train {ours} with "
            "its blocks"
        )
    # a copy under another name is the user's own file: read as given, with the same block
    copy = tmp_path / "mine.yml"
    copy.write_text((CONFIG_DIR / "sac.yml").read_text())
    mine = load_config("td3", "MedRob/Tracking-v0", copy)
    assert mine.raw == load_config("sac", "MedRob/Tracking-v0").raw
    # each shipped file still loads for its own algorithm (ppo-residual.yml is PPO's)
    assert load_config("ppo", "MedRob/Teleop-v1", CONFIG_DIR / "ppo-residual.yml").algo == "ppo"


@pytest.mark.parametrize(
    ("algo", "key", "policy"),
    [("ppo_lstm", "lstm_hidden_size", "MlpLstmPolicy"), ("sac", "net_arch", "MlpPolicy")],
)
def test_policy_argument_at_the_top_level_points_to_policy_kwargs(
    tmp_path: Path, algo: str, key: str, policy: str
) -> None:
    # bug caught: the hint names no place for the key, or the wrong policy class
    path = write(tmp_path, f"default:\n  n_timesteps: 100\n  {key}: 64\n")
    with pytest.raises(
        ConfigError,
        match=rf"'{key}' for {algo} \(it is an argument of the "
        rf"policy {policy}: write policy_kwargs: \{{{key}: \.\.\.\}}\)",
    ):
        load_config(algo, "X-v0", path)
    with pytest.raises(ConfigError, match=r"unknown key 'bogus' for ppo; known"):
        load_config("ppo", "X-v0", write(tmp_path, "default:\n  n_timesteps: 100\n  bogus: 1\n"))


@pytest.mark.parametrize(
    ("line", "pattern"),
    [
        ("n_steps: abc", r"'n_steps' must be int"),
        ("n_steps: 1.5", r"'n_steps' must be int"),
        ("n_steps: true", r"'n_steps' must be int"),
        ("gamma: high", r"'gamma' must be float"),
        ("learning_rate: 1e-4", r"write it with a dot \(learning_rate: 1\.0e-4\)$"),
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


@pytest.mark.parametrize(
    ("line", "hint"),
    [
        ('n_steps: "64"', "; the quotes make it a string: remove them (n_steps: 64)"),
        ("n_steps: '64'", "; the quotes make it a string: remove them (n_steps: 64)"),
        ('gamma: "0.9"', "; the quotes make it a string: remove them (gamma: 0.9)"),
        ("gamma: 9e-1", "; YAML reads '9e-1' as a string: write it with a dot (gamma: 9.0e-1)"),
        ('gamma: "9e-1"', "; YAML reads '9e-1' as a string: write it with a dot (gamma: 9.0e-1)"),
        (
            "n_timesteps: 1e6",
            "; YAML reads '1e6' as a string: write it with a dot (n_timesteps: 1.0e+6)",
        ),
        ("learning_rate: lin_-1.0e-3", ""),  # out of range: no hint about strings
        ('gamma: "2.0"', ""),  # out of range unquoted too
    ],
)
def test_a_number_read_as_a_string_gets_the_right_fix(tmp_path: Path, line: str, hint: str) -> None:
    """Caught: ``n_steps: "64"`` was told to "write it with a dot, e.g. 1.0e-4" (only right for
    1e-4, which YAML reads as a string); the suggested line must load."""
    steps = "" if line.startswith("n_timesteps") else "\n  n_timesteps: 100"
    with pytest.raises(ConfigError) as exc:
        load_config("ppo", "X-v0", write(tmp_path, f"default:{steps}\n  {line}\n"))
    message = str(exc.value)
    assert message.endswith(f"(str){hint}") or (hint == "" and "(str) (" in message)
    if hint:
        fixed = hint.rsplit("(", 1)[1].removesuffix(")")
        load_config("ppo", "X-v0", write(tmp_path, f"default:{steps}\n  {fixed}\n"))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "default: [unclosed\n",
            ":2:1: expected ',' or ']', but got '<stream end>', while parsing a flow sequence "
            "started at 1:10 (YAML syntax)",
        ),
        (
            "default:\n  n_timesteps: 1\n  gamma: a: b\n",
            ":3:11: mapping values are not allowed here (YAML syntax)",
        ),
        (
            "default:\n  n_timesteps: 1\n policy: MlpPolicy\n",
            ":3:2: expected <block end>, but found '<block mapping start>' (YAML syntax)",
        ),
        (
            "default:\n  n_timesteps: 1\n  policy: \x07\n",
            ":3:11: unacceptable character #x0007: special characters are not allowed "
            "(YAML syntax)",
        ),
    ],
)
def test_a_yaml_syntax_error_is_one_line_with_its_place(
    tmp_path: Path, text: str, message: str
) -> None:
    """Caught: PyYAML's multi-line message (with '<unicode string>' for the file's name)."""
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_config("ppo", "X-v0", path)
    assert str(exc.value) == f"{path}{message}"


def test_file_level_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_config("ppo", "X-v0", tmp_path / "missing.yml")
    with pytest.raises(ConfigError, match=r"cfg.yml:2:1: .* \(YAML syntax\)$"):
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


def test_a_hyperparams_mapping_replaces_the_blocks_and_notes_what_it_dropped() -> None:
    """Caught: ``--hyperparams 'env_kwargs={latency_ms: 200}'`` silently dropped the Tracking-v1
    block's ``dataset: extmarker`` (the run trained on synthetic breathing). It still replaces
    the mapping (as rl_zoo3 does), but says which keys went, for the caller to print."""
    cfg = load_config("ppo", "MedRob/Tracking-v1", CONFIG_DIR / "ppo.yml")
    assert cfg.notes == ()
    new = parse_override(
        cfg,
        {"env_kwargs": "{latency_ms: 200}", "policy_kwargs": "{net_arch: [8]}", "n_steps": "8"},
    )
    assert new.env_kwargs == {"latency_ms": 200}
    assert new.algo_kwargs["policy_kwargs"] == {"net_arch": [8]}
    assert tuple(map(str, new.notes)) == (
        "note: --hyperparams env_kwargs replaces the block's env_kwargs: dropped dataset: "
        "extmarker, split: train (repeat the keys to keep them: "
        "env_kwargs={dataset: extmarker, split: train, latency_ms: 200})",
        "note: --hyperparams policy_kwargs replaces the block's policy_kwargs: dropped "
        "log_std_init: -1.5 (repeat the keys to keep them: "
        "policy_kwargs={net_arch: [8], log_std_init: -1.5})",
    )
    # the suggested value keeps them, and says nothing
    kept = parse_override(
        cfg, {"env_kwargs": "{dataset: extmarker, split: train, latency_ms: 200}"}
    )
    assert kept.env_kwargs == {"dataset": "extmarker", "split": "train", "latency_ms": 200}
    assert kept.notes == ()
    # the notes as data: what a caller (medrob tune) tells apart and phrases its own way
    env_note = new.notes[0]
    assert (env_note.key, env_note.dropped) == (
        "env_kwargs",
        {"dataset": "extmarker", "split": "train"},
    )
    assert env_note.message(source="X") == (
        "note: X env_kwargs replaces the block's env_kwargs: dropped dataset: extmarker, "
        "split: train"
    )
    # a key the block does not have, a scalar, or a mapping made a bool: nothing dropped
    pendulum = load_config("ppo", "Pendulum-v1")
    assert parse_override(pendulum, {"env_kwargs": "{a: 1}", "gamma": "0.5"}).notes == ()
    assert parse_override(cfg, {"normalize": "false"}).notes == ()


def test_shipped_files_are_plain_yaml_mappings() -> None:
    """What rl_zoo3 reads: yaml.safe_load gives {env id: {key: value}}."""
    for algo in ALGOS:
        data = yaml.safe_load((CONFIG_DIR / f"{algo}.yml").read_text(encoding="utf-8"))
        assert all(isinstance(block, dict) and "n_timesteps" in block for block in data.values())


# -- the schema comes from the SB3 constructor's signature -----------------------------------

#: a file value for each constructor argument whose default a file cannot hold or that needs a
#: non-None example (the rest are tried with their SB3 default)
SAMPLES: dict[str, Any] = {
    "policy_kwargs": {"net_arch": [8]},
    "rollout_buffer_kwargs": {},
    "replay_buffer_kwargs": {"handle_timeout_termination": True},
    "clip_range_vf": 0.2,
    "target_kl": 0.05,
    "device": "cpu",
    "buffer_size": 1000,
}


def _constructor_args(algo: str) -> dict[str, Any]:
    params = inspect.signature(algo_class(algo)).parameters
    return {k: p.default for k, p in params.items() if p.kind is not p.VAR_KEYWORD}


@pytest.mark.parametrize("algo", ALGOS)
def test_every_constructor_argument_is_accepted_and_reaches_sb3(tmp_path: Path, algo: str) -> None:
    """Catches a stale hand-written key list (SB3's new ``stats_window_size`` was rejected) and
    a key that is accepted but dropped or mangled on its way to the constructor.

    Not in a file (NOT_IN_FILE): ``env`` (made from the env id), ``seed``/``verbose``/
    ``tensorboard_log`` (command-line options: a file value would clash with them, in rl_zoo3
    too), ``_init_setup_model`` (private), ``action_noise`` (an object: the zoo's noise_type /
    noise_std), ``replay_buffer_class``/``rollout_buffer_class`` (classes: a file imports no code).
    ``policy`` is the zoo's policy *name* (a class cannot be written in YAML).
    """
    args = _constructor_args(algo)
    assert set(NOT_IN_FILE) - {
        "replay_buffer_class",
        "rollout_buffer_class",
        "action_noise",
    } <= set(args)
    values = {
        k: SAMPLES.get(k, d) for k, d in args.items() if k not in NOT_IN_FILE and k != "policy"
    }
    assert "stats_window_size" in values and len(values) >= 15
    block = {"n_timesteps": 64, "policy": default_policy(algo), **values}
    path = tmp_path / f"{algo}.yml"
    path.write_text(yaml.safe_dump({"default": block}), encoding="utf-8")
    assert set(values) <= set(known_keys(algo))
    cfg = load_config(algo, "Pendulum-v1", path)
    assert cfg.algo_kwargs == values  # nothing dropped, renamed or converted away
    model = build_model(
        TrainArgs(algo=algo, env_id="Pendulum-v1", config=path, n_envs=1, progress_bar=False)
    )
    for key in ("gamma", "learning_rate", "stats_window_size"):
        assert (
            getattr(model, key if key != "stats_window_size" else "_stats_window_size")
            == (values[key])
        )


@pytest.mark.parametrize("key", sorted(NOT_IN_FILE))
def test_arguments_a_file_cannot_set_are_rejected_with_the_reason(tmp_path: Path, key: str) -> None:
    """Catches ``seed: 3`` in a file silently overriding --seed (a different run than asked)."""
    path = write(tmp_path, f"default:\n  n_timesteps: 1\n  {key}: 1\n")
    with pytest.raises(ConfigError, match=rf"key '{key}' cannot be set in a config file: "):
        load_config("sac", "X-v0", path)


def test_unsupported_zoo_key_says_so(tmp_path: Path) -> None:
    path = write(tmp_path, "default:\n  n_timesteps: 1\n  vec_env_wrapper: x.Y\n")
    with pytest.raises(ConfigError, match="rl_zoo3 key 'vec_env_wrapper' is not supported"):
        load_config("ppo", "X-v0", path)


def test_frame_stack_is_read_as_the_zoo_does_and_checked(tmp_path: Path) -> None:
    """Catches frame_stack left among the constructor arguments (PPO would reject it), or a
    zero/fractional stack accepted."""
    cfg = load_config(
        "ppo", "X-v0", write(tmp_path, "default:\n  n_timesteps: 1\n  frame_stack: 4\n")
    )
    assert cfg.frame_stack == 4 and "frame_stack" not in cfg.algo_kwargs
    assert (
        load_config("ppo", "X-v0", write(tmp_path, "default:\n  n_timesteps: 1\n")).frame_stack
        is None
    )
    for bad in ("0", "2.5", "two"):
        path = write(tmp_path, f"default:\n  n_timesteps: 1\n  frame_stack: {bad}\n")
        with pytest.raises(ConfigError, match="frame_stack"):
            load_config("ppo", "X-v0", path)


class FuturePPO(stable_baselines3.PPO):
    """PPO with an argument a future stable-baselines3 might add."""

    def __init__(self, *args: Any, future_window: int = 7, future_flag: bool = False, **kw: Any):
        self.future_window = future_window
        super().__init__(*args, **kw)


_ppo_params = list(inspect.signature(stable_baselines3.PPO).parameters.values())
FuturePPO.__signature__ = inspect.Signature(  # type: ignore[attr-defined]
    [
        *_ppo_params,
        inspect.Parameter("future_window", inspect.Parameter.KEYWORD_ONLY, default=7),
        inspect.Parameter("future_flag", inspect.Parameter.KEYWORD_ONLY, default=False),
    ]
)


def test_a_new_sb3_argument_needs_no_change_and_is_typed_by_its_default(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Catches the key list being hand-kept again, and an unknown argument taking any value."""
    monkeypatch.setitem(ALGOS, "ppo", "test_rl_config:FuturePPO")
    ok = write(tmp_path, "default:\n  n_timesteps: 1\n  future_window: 12\n  future_flag: true\n")
    assert load_config("ppo", "X-v0", ok).algo_kwargs == {"future_window": 12, "future_flag": True}
    for line, pattern in (
        ("future_window: abc", "must be int"),
        ("future_flag: 1", "must be bool"),
    ):
        bad = write(tmp_path, f"default:\n  n_timesteps: 1\n  {line}\n")
        with pytest.raises(ConfigError, match=rf"'{line.split(':')[0]}' {pattern}"):
            load_config("ppo", "X-v0", bad)


# -- duplicates, encodings, --hyperparams, ranges --------------------------------------------


def test_a_key_twice_in_a_block_is_an_error_not_last_wins(tmp_path: Path) -> None:
    path = write(tmp_path, "default:\n  n_timesteps: 1\n  gamma: 0.9\n  gamma: 0.5\n")
    with pytest.raises(ConfigError, match=r"line 4: duplicate key 'gamma' \(also on line 3\)"):
        load_config("ppo", "X-v0", path)


def test_an_env_block_twice_is_an_error(tmp_path: Path) -> None:
    text = "Pendulum-v1:\n  n_timesteps: 1\ndefault:\n  n_timesteps: 2\n"
    text += "Pendulum-v1:\n  n_timesteps: 3\n"
    with pytest.raises(
        ConfigError, match=r"line 5: duplicate key 'Pendulum-v1' \(also on line 1\)"
    ):
        read_config_file("ppo", write(tmp_path, text))


def test_yaml_merge_keys_may_still_be_overridden(tmp_path: Path) -> None:
    """A merge (``<<: *base``) then an own value is YAML's override, not a duplicate."""
    text = "base: &base\n  n_timesteps: 1\n  gamma: 0.9\ndefault:\n  <<: *base\n  gamma: 0.5\n"
    assert load_config("ppo", "X-v0", write(tmp_path, text)).algo_kwargs == {"gamma": 0.5}


def test_a_non_utf8_file_is_a_config_error(tmp_path: Path) -> None:
    path = tmp_path / "latin1.yml"
    path.write_bytes("default:\n  n_timesteps: 1\n# caf\xe9\n".encode("latin-1"))
    with pytest.raises(ConfigError, match=r"latin1.yml: line 3: not UTF-8 text \(byte 0xe9\)"):
        load_config("ppo", "X-v0", path)


@pytest.mark.parametrize("value", ["[64, 64", "{net_arch: [8]", "a: b: c"])
def test_a_malformed_hyperparams_value_is_a_config_error(value: str) -> None:
    cfg = load_config("ppo", "Pendulum-v1")
    with pytest.raises(ConfigError, match=r"^--hyperparams: policy_kwargs='.*' is not a YAML"):
        parse_override(cfg, {"policy_kwargs": value})


@pytest.mark.parametrize(
    ("algo", "line", "pattern"),
    [
        # NaN/inf and the probability bounds (a NaN gamma trains to NaN weights silently)
        ("ppo", "gamma: .nan", r"'gamma' must be float in \[0, 1\].*not a finite number"),
        ("ppo", "gamma: 1.01", r"'gamma' must be float in \[0, 1\]"),
        ("ppo", "gamma: -0.1", r"'gamma' must be float in \[0, 1\]"),
        ("ppo", "gae_lambda: 1.5", r"'gae_lambda' must be float in \[0, 1\]"),
        ("sac", "tau: 0.0", r"'tau' must be float in \(0, 1\]"),
        # counts (0 crashes SB3 deep inside: a ZeroDivisionError or an empty buffer)
        ("ppo", "batch_size: 0", r"'batch_size' must be int >= 1"),
        ("ppo", "batch_size: 1", r"'batch_size' must be >= 2 when normalize_advantage"),
        ("ppo", "n_steps: 0", r"'n_steps' must be int >= 1"),
        ("ppo", "n_epochs: 0", r"'n_epochs' must be int >= 1"),
        ("ppo", "n_timesteps: 0", r"'n_timesteps' must be int >= 1"),
        ("ppo", "n_envs: 0", r"'n_envs' must be int >= 1"),
        ("ppo", "stats_window_size: 0", r"'stats_window_size' must be int >= 1"),
        ("sac", "buffer_size: 0", r"'buffer_size' must be int >= 1"),
        ("sac", "learning_starts: -1", r"'learning_starts' must be int >= 0"),
        ("sac", "train_freq: [0, step]", r"'train_freq' must be int >= 1"),
        ("td3", "policy_delay: 0", r"'policy_delay' must be int >= 1"),
        # rates and coefficients
        ("ppo", "learning_rate: -1.0e-3", r"'learning_rate' must be float \| 'lin_<float>', >= 0"),
        ("ppo", "learning_rate: lin_-1.0e-3", r"'learning_rate' must be"),
        ("ppo", "learning_rate: .inf", r"'learning_rate' must be.*not a finite number"),
        ("ppo", "clip_range: -0.1", r"'clip_range' must be"),
        ("ppo", "ent_coef: -0.01", r"'ent_coef' must be float >= 0"),
        ("ppo", "ent_coef: auto", r"'ent_coef' must be float >= 0"),  # 'auto' is SAC-only
        ("sac", "ent_coef: auto_-1.0", r"'ent_coef' must be float >= 0 \| 'auto'"),
        ("ppo", "max_grad_norm: 0.0", r"'max_grad_norm' must be float > 0"),
        ("td3", "noise_std: -0.1", r"'noise_std' must be float >= 0"),
        ("sac", "normalize: {clip_obs: -1.0}", r"VecNormalize argument 'clip_obs' must be float"),
        # policy_kwargs: checked against the policy's signature, net_arch's shape
        ("ppo", "policy_kwargs: {net_arch: big}", r"'net_arch' must be list of ints >= 1"),
        ("ppo", "policy_kwargs: {net_arch: [64, 0]}", r"'net_arch' must be list of ints"),
        ("ppo", "policy_kwargs: {net_arch: [64.0]}", r"'net_arch' must be list of ints"),
        ("ppo", "policy_kwargs: {net_arch: [true]}", r"'net_arch' must be list of ints"),
        ("ppo", "policy_kwargs: {net_arch: {pi: [8], qf: [8]}}", r"mapping \{pi, vf\}"),
        ("sac", "policy_kwargs: {net_arch: {pi: [8]}}", r"mapping \{pi, qf\}"),
        (
            "ppo",
            "policy_kwargs: {net_arc: [8]}",
            r"unknown policy_kwargs argument\(s\) \['net_arc'\]; allowed: activ",
        ),
        (
            "ppo",
            "policy_kwargs: {use_sde: true}",
            r"unknown policy_kwargs argument\(s\) \['use_sde'\]",
        ),
        (
            "ppo",
            "policy_kwargs: {optimizer_class: Adam}",
            r"unknown policy_kwargs argument\(s\) \['optimizer_class'\]",
        ),
        ("ppo", "policy_kwargs: {log_std_init: .nan}", r"'log_std_init' must be float"),
        ("ppo", "policy_kwargs: {ortho_init: 0}", r"'ortho_init' must be bool"),
        ("ppo", "policy_kwargs: {activation_fn: nn.Tanh}", r"needs the zoo-style string form"),
        ("sac", "policy_kwargs: {n_critics: 0}", r"'n_critics' must be int >= 1"),
        (
            "sac",
            "replay_buffer_kwargs: {bogus: 1}",
            r"unknown replay_buffer_kwargs argument\(s\) \['bogus'\]",
        ),
        (
            "sac",
            "replay_buffer_kwargs: {n_envs: 2}",
            r"unknown replay_buffer_kwargs argument\(s\) \['n_envs'\]",
        ),
        (
            "ppo",
            "rollout_buffer_kwargs: {gamma: 0.5}",
            r"unknown rollout_buffer_kwargs argument\(s\) \['gamma'\]",
        ),
    ],
)
def test_out_of_range_values_fail_at_load_time(
    tmp_path: Path, algo: str, line: str, pattern: str
) -> None:
    """Each would be a traceback (or silently wrong training) at train time: catches a dropped
    range check, an open/closed interval bound swapped, a rule applied to the wrong algorithm."""
    steps = "" if line.startswith("n_timesteps") else "\n  n_timesteps: 100"
    path = write(tmp_path, f"default:{steps}\n  {line}\n")
    with pytest.raises(ConfigError, match=pattern) as exc:
        load_config(algo, "X-v0", path)
    assert str(exc.value).startswith(f"{path}: default: ")


@pytest.mark.parametrize(
    ("algo", "line"),
    [
        ("ppo", "gamma: 1.0"),  # the closed bounds are allowed
        ("ppo", "learning_rate: 0.0"),  # a frozen policy (tests/test_rl_train.py uses it)
        ("ppo", "gamma: 0"),
        ("ppo", "ent_coef: 0"),
        ("sac", "tau: 1.0"),
        ("sac", "ent_coef: auto_0.1"),
        ("sac", "gradient_steps: -1"),  # SB3: as many gradient steps as env steps
        ("sac", "learning_starts: 0"),
        ("ppo", "batch_size: 1\n  normalize_advantage: false"),
        ("ppo", "sde_sample_freq: -1"),
        ("ppo", "policy_kwargs: {net_arch: {pi: [8], vf: [16, 16]}}"),
        ("ppo", "policy_kwargs: {net_arch: []}"),  # a linear policy
        ("sac", "policy_kwargs: {net_arch: {pi: [8], qf: [8]}, n_critics: 1}"),
        ("ppo", 'policy_kwargs: "dict(net_arch=[8], activation_fn=nn.ReLU)"'),
        ("td3", "replay_buffer_kwargs: {handle_timeout_termination: false}"),
    ],
)
def test_values_on_the_edge_of_the_ranges_are_accepted(
    tmp_path: Path, algo: str, line: str
) -> None:
    """Catches an interval made open where SB3 allows the bound (gamma 1, tau 1, ...)."""
    load_config(algo, "X-v0", write(tmp_path, f"default:\n  n_timesteps: 100\n  {line}\n"))


@pytest.mark.parametrize(
    ("spec", "pattern"),
    [
        ("medrob_gym.errors.ConfigError", "is not a gymnasium.Wrapper subclass"),
        ("gymnasium.wrappers.NoSuchWrapper", "cannot import 'gymnasium.wrappers.NoSuchWrapper'"),
        ("{gymnasium.wrappers.TimeLimit: {max_steps: 5}}", "does not take these arguments"),
        ("[gymnasium.wrappers.ClipAction, gymnasium.wrappers]", "is not from an allowed module"),
    ],
)
def test_env_wrapper_must_name_a_gymnasium_wrapper(tmp_path: Path, spec: str, pattern: str) -> None:
    """Catches a non-wrapper class (or a typo'd kwarg) failing only when the env is built."""
    path = write(tmp_path, f"default:\n  n_timesteps: 1\n  env_wrapper: {spec}\n")
    with pytest.raises(ConfigError, match=rf"'env_wrapper' must be .*{pattern}"):
        load_config("ppo", "X-v0", path)
    ok = write(
        tmp_path,
        "default:\n  n_timesteps: 1\n  env_wrapper:\n"
        "    - gymnasium.wrappers.TimeLimit: {max_episode_steps: 5}\n",
    )
    assert load_config("ppo", "X-v0", ok).env_wrapper == [
        {"gymnasium.wrappers.TimeLimit": {"max_episode_steps": 5}}
    ]


def test_the_readmes_configs_path_finds_the_shipped_file_from_any_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # caught: from the wheel, `medrob train --config configs/ppo.yml` (the README's and the
    # --help's spelling) failed with "No such file or directory": there is no configs/ folder
    from medrob_gym.rl.config import config_path

    monkeypatch.chdir(tmp_path)
    assert config_path("ppo", "configs/ppo-residual.yml") == CONFIG_DIR / "ppo-residual.yml"
    assert config_path("ppo", "ppo-residual.yml") == CONFIG_DIR / "ppo-residual.yml"
    # a file of the user's own wins; other folders are theirs, not the shipped ones
    (tmp_path / "configs").mkdir()
    mine = tmp_path / "configs" / "ppo.yml"
    mine.write_text("default:\n  n_timesteps: 8\n")
    assert config_path("ppo", "configs/ppo.yml") == Path("configs/ppo.yml")
    assert config_path("ppo", "elsewhere/ppo.yml") == Path("elsewhere/ppo.yml")
    with pytest.raises(ConfigError, match=r"cannot read .*the shipped ones are .*ppo\.yml.* bare"):
        load_config("ppo", "X-v0", tmp_path / "nope.yml")
