"""Hyperparameter files in rl-baselines3-zoo's format: ``configs/<algo>.yml``.

A file maps env ids to blocks of hyperparameters; ``default`` is used for an env id that has no
block of its own (the same lookup rl_zoo3 does)::

    MedRob/Tracking-v0:
      n_timesteps: 200000        # zoo keys: n_timesteps, n_envs, policy, normalize, ...
      policy: MlpPolicy
      learning_rate: lin_3.0e-4  # "lin_<x>": linear schedule from x to 0 (zoo syntax)
      n_steps: 512               # ... and the algorithm's constructor arguments
      policy_kwargs:
        net_arch: [64, 64]
    default:
      n_timesteps: 100000
      policy: MlpPolicy

The same files work unchanged with ``python -m rl_zoo3.train --conf-file configs/ppo.yml``.

Safety policy (no ``eval``)
---------------------------
Files are read with ``yaml.safe_load``. rl_zoo3 accepts Python expressions as strings for
``policy_kwargs``, ``normalize`` and ``replay_buffer_kwargs`` and ``eval``-s them; we never
``eval``. Such a value may be written either

- as a YAML mapping (preferred; rl_zoo3 takes it as is)::

      policy_kwargs:
        net_arch: [64, 64]
        log_std_init: -1.0

- or as a zoo-style string, which we parse with :mod:`ast` and evaluate with a tiny interpreter
  that knows only literals (numbers, strings, ``True``/``False``/``None``, lists, tuples, dicts),
  ``dict(key=value, ...)`` and the activation classes in :data:`SAFE_NAMES`
  (``nn.Tanh``, ``nn.ReLU``, ...). Anything else (a call, an attribute of another module, an
  operator) is a :class:`~medrob_gym.errors.ConfigError`. Use this form when you need an
  ``activation_fn``, which a YAML mapping cannot express in a way rl_zoo3 understands::

      policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh)"

``env_wrapper`` names classes to import; only classes from the modules in
:data:`WRAPPER_MODULES` are accepted.

Checks
------
Every block of the file is checked when it is loaded (not only the one used): an unknown key, or
a value of the wrong type, raises :class:`~medrob_gym.errors.ConfigError` naming the file, the
env id and the key. Floats must be written with a dot, ``1.0e-4``: YAML reads ``1e-4`` as a
string (the error message says so).
"""

from __future__ import annotations

import ast
import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from medrob_gym.baselines.sb3 import ALGOS, OFF_POLICY, ON_POLICY
from medrob_gym.errors import ConfigError

__all__ = [
    "ALGOS",
    "CONFIG_DIR",
    "SAFE_NAMES",
    "WRAPPER_MODULES",
    "AlgoConfig",
    "config_path",
    "load_config",
    "parse_override",
    "parse_safe_expression",
    "read_config_file",
]


#: the folder with the shipped ``<algo>.yml`` files: the package data ``medrob_gym.configs``
#: (the repository's top-level ``configs/``, installed inside the package by the wheel)
CONFIG_DIR: Path = Path(str(resources.files("medrob_gym.configs")))


_ACTIVATIONS = ("ReLU", "Tanh", "ELU", "LeakyReLU", "SiLU", "GELU", "Sigmoid", "Identity")
#: the only names a zoo-style string may mention: torch activation classes, spelled as rl_zoo3
#: spells them (``nn.Tanh``; ``th.nn.Tanh`` and ``torch.nn.Tanh`` work too)
SAFE_NAMES: tuple[str, ...] = tuple(
    f"{prefix}.{cls}" for cls in _ACTIVATIONS for prefix in ("nn", "th.nn", "torch.nn")
)


def _torch_activations() -> dict[str, Any]:
    """:data:`SAFE_NAMES` -> class (imports torch, so only when a string mentions one)."""
    from torch import nn

    return {name: getattr(nn, name.rsplit(".", 1)[1]) for name in SAFE_NAMES}


#: ``env_wrapper`` classes must live in one of these modules (or their submodules)
WRAPPER_MODULES: tuple[str, ...] = (
    "gymnasium.wrappers",
    "stable_baselines3.common",
    "sb3_contrib.common.wrappers",
    "rl_zoo3.wrappers",
    "medrob_gym",
)


# --------------------------------------------------------------------------------------------
# the restricted expression parser (zoo-style strings, without eval)
# --------------------------------------------------------------------------------------------


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return None if base is None else f"{base}.{node.attr}"
    return None


def _interpret(node: ast.expr, names: Mapping[str, Any]) -> Any:
    if isinstance(node, ast.Constant) and isinstance(
        node.value, int | float | str | bool | type(None)
    ):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        value = _interpret(node.operand, names)
        if isinstance(value, int | float) and not isinstance(value, bool):
            return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, ast.List):
        return [_interpret(e, names) for e in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_interpret(e, names) for e in node.elts)
    if isinstance(node, ast.Dict) and all(k is not None for k in node.keys):
        return {
            _interpret(k, names): _interpret(v, names)  # type: ignore[arg-type]
            for k, v in zip(node.keys, node.values, strict=True)
        }
    if (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == "dict"
        and not node.args
        and all(kw.arg is not None for kw in node.keywords)
    ):
        return {kw.arg: _interpret(kw.value, names) for kw in node.keywords}
    dotted = _dotted(node)
    if dotted is not None and dotted in names:
        return names[dotted]
    if dotted in ("True", "False", "None"):  # pragma: no cover - ast gives Constant
        return {"True": True, "False": False, "None": None}[dotted]
    raise ValueError(
        f"{ast.unparse(node)!r} is not allowed (only literals, lists, dicts, dict(...) and "
        f"{', '.join(n for n in SAFE_NAMES if n.startswith('nn.'))})"
    )


def parse_safe_expression(text: str) -> Any:
    """Evaluate a zoo-style Python expression string without ``eval``.

    >>> parse_safe_expression("dict(net_arch=[64, 64], log_std_init=-1.0)")
    {'net_arch': [64, 64], 'log_std_init': -1.0}

    Raises ``ValueError`` for anything beyond literals, ``dict(...)`` and :data:`SAFE_NAMES`.
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"not a Python expression: {text!r} ({exc.msg})") from exc
    needs_torch = any(
        isinstance(n, ast.Attribute | ast.Name) and _dotted(n) in SAFE_NAMES  # type: ignore[arg-type]
        for n in ast.walk(tree)
    )
    names = _torch_activations() if needs_torch else {}
    return _interpret(tree.body, names)


# --------------------------------------------------------------------------------------------
# the schema: key -> (type description, converter, algorithms)
# --------------------------------------------------------------------------------------------


class _WrongType(Exception):
    """Raised by a converter; the loader turns it into a ConfigError with file/env/key."""


def _float(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _WrongType
    return float(v)


def _int(v: Any) -> int:
    if isinstance(v, float) and v.is_integer():  # zoo idiom: `n_timesteps: !!float 1e6`
        return int(v)
    if isinstance(v, bool) or not isinstance(v, int):
        raise _WrongType
    return v


def _bool(v: Any) -> bool:
    if not isinstance(v, bool):
        raise _WrongType
    return v


def _optional(conv: Callable[[Any], Any]) -> Callable[[Any], Any]:
    return lambda v: None if v is None else conv(v)


def _schedule(v: Any) -> float | str:
    """A float, or zoo's ``lin_<float>`` (linear decay to 0)."""
    if isinstance(v, str):
        kind, _, value = v.partition("_")
        try:
            float(value)
        except ValueError:
            raise _WrongType from None
        if kind != "lin":
            raise _WrongType
        return v
    return _float(v)


def _str(v: Any) -> str:
    if not isinstance(v, str):
        raise _WrongType
    return v


def _policy(v: Any) -> str:
    if v not in ("MlpPolicy", "MultiInputPolicy", "CnnPolicy"):
        raise _WrongType
    return str(v)


def _mapping_or_expression(v: Any) -> dict[str, Any]:
    if isinstance(v, str):
        try:
            v = parse_safe_expression(v)
        except ValueError as exc:
            raise _WrongType(str(exc)) from exc
    if not isinstance(v, dict) or not all(isinstance(k, str) for k in v):
        raise _WrongType
    return dict(v)


def _normalize(v: Any) -> bool | dict[str, Any]:
    if isinstance(v, bool):
        return v
    value = _mapping_or_expression(v)
    allowed = {"norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon", "gamma"}
    unknown = set(value) - allowed
    if unknown:
        raise _WrongType(
            f"unknown VecNormalize argument(s) {sorted(unknown)}; allowed: {sorted(allowed)}"
        )
    return value


def _train_freq(v: Any) -> int | list[Any]:
    if isinstance(v, list) and len(v) == 2 and v[1] in ("step", "episode"):
        return [_int(v[0]), v[1]]
    return _int(v)


def _sac_ent_coef(v: Any) -> float | str:
    if isinstance(v, str) and (v == "auto" or v.startswith("auto_")):
        if v != "auto":
            _float_str(v.removeprefix("auto_"))
        return v
    return _float(v)


def _float_str(s: str) -> float:
    try:
        return float(s)
    except ValueError:
        raise _WrongType from None


def _auto_or_float(v: Any) -> float | str:
    return v if v == "auto" else _float(v)


def _noise_type(v: Any) -> str:
    if v not in ("normal", "ornstein-uhlenbeck"):
        raise _WrongType
    return str(v)


def _env_kwargs(v: Any) -> dict[str, Any]:
    if not isinstance(v, dict) or not all(isinstance(k, str) for k in v):
        raise _WrongType
    return dict(v)


def _env_wrapper(v: Any) -> list[Any]:
    items = v if isinstance(v, list) else [v]
    for item in items:
        name = next(iter(item)) if isinstance(item, dict) and len(item) == 1 else item
        if not isinstance(name, str) or "." not in name:
            raise _WrongType
        module = name.rsplit(".", 1)[0]
        if not any(module == m or module.startswith(m + ".") for m in WRAPPER_MODULES):
            raise _WrongType(f"wrapper {name!r} is not from an allowed module {WRAPPER_MODULES}")
    return list(items)


_ALL = frozenset(ALGOS)
# key: (type shown in errors, converter, algorithms that accept it)
_SCHEMA: dict[str, tuple[str, Callable[[Any], Any], frozenset[str]]] = {
    # rl_zoo3's own keys (not constructor arguments)
    "n_timesteps": ("int", _int, _ALL),
    "n_envs": ("int", _int, _ALL),
    "policy": ("'MlpPolicy' | 'MultiInputPolicy' | 'CnnPolicy'", _policy, _ALL),
    "normalize": ("bool | mapping of VecNormalize arguments", _normalize, _ALL),
    "env_kwargs": ("mapping", _env_kwargs, _ALL),
    "env_wrapper": ("dotted class name | list of them", _env_wrapper, _ALL),
    "noise_type": ("'normal' | 'ornstein-uhlenbeck'", _noise_type, OFF_POLICY),
    "noise_std": ("float", _float, OFF_POLICY),
    # constructor arguments shared by all
    "learning_rate": ("float | 'lin_<float>'", _schedule, _ALL),
    "gamma": ("float", _float, _ALL),
    "policy_kwargs": ("mapping | zoo-style dict(...) string", _mapping_or_expression, _ALL),
    "use_sde": ("bool", _bool, frozenset({"ppo", "a2c", "sac"})),
    "sde_sample_freq": ("int", _int, frozenset({"ppo", "a2c", "sac"})),
    "device": ("str", _str, _ALL),
    # on-policy
    "n_steps": ("int", _int, _ALL),  # off-policy: n-step returns (SB3 >= 2.7)
    "gae_lambda": ("float", _float, ON_POLICY),
    "ent_coef": ("float (SAC: also 'auto' | 'auto_<float>')", _sac_ent_coef, ON_POLICY | {"sac"}),
    "vf_coef": ("float", _float, ON_POLICY),
    "max_grad_norm": ("float", _float, ON_POLICY),
    "normalize_advantage": ("bool", _bool, ON_POLICY),
    "batch_size": ("int", _int, frozenset({"ppo", "sac", "td3"})),
    "n_epochs": ("int", _int, frozenset({"ppo"})),
    "clip_range": ("float | 'lin_<float>'", _schedule, frozenset({"ppo"})),
    "clip_range_vf": ("float | 'lin_<float>' | null", _optional(_schedule), frozenset({"ppo"})),
    "target_kl": ("float | null", _optional(_float), frozenset({"ppo"})),
    "rms_prop_eps": ("float", _float, frozenset({"a2c"})),
    "use_rms_prop": ("bool", _bool, frozenset({"a2c"})),
    # off-policy
    "buffer_size": ("int", _int, OFF_POLICY),
    "learning_starts": ("int", _int, OFF_POLICY),
    "tau": ("float", _float, OFF_POLICY),
    "train_freq": ("int | [int, 'step' | 'episode']", _train_freq, OFF_POLICY),
    "gradient_steps": ("int", _int, OFF_POLICY),
    "optimize_memory_usage": ("bool", _bool, OFF_POLICY),
    "replay_buffer_kwargs": (
        "mapping | zoo-style dict(...) string",
        _mapping_or_expression,
        OFF_POLICY,
    ),
    "target_update_interval": ("int", _int, frozenset({"sac"})),
    "target_entropy": ("float | 'auto'", _auto_or_float, frozenset({"sac"})),
    "use_sde_at_warmup": ("bool", _bool, frozenset({"sac"})),
    "policy_delay": ("int", _int, frozenset({"td3"})),
    "target_policy_noise": ("float", _float, frozenset({"td3"})),
    "target_noise_clip": ("float", _float, frozenset({"td3"})),
}

#: keys that rl_zoo3 consumes itself; the rest are stable-baselines3 constructor arguments
ZOO_KEYS: frozenset[str] = frozenset(
    {
        "n_timesteps",
        "n_envs",
        "policy",
        "normalize",
        "env_kwargs",
        "env_wrapper",
        "noise_type",
        "noise_std",
    }
)


def known_keys(algo: str) -> list[str]:
    """Every key a block of ``configs/<algo>.yml`` may contain."""
    return sorted(k for k, (_, _, algos) in _SCHEMA.items() if algo in algos)


# --------------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AlgoConfig:
    """The hyperparameters of one (algorithm, env id) pair, checked and converted."""

    algo: str
    env_id: str
    #: the file they come from
    path: str
    #: the block used: the env id, or ``"default"``
    section: str
    #: the block as written in the file (JSON-able; stored in every saved agent)
    raw: dict[str, Any]
    n_timesteps: int
    n_envs: int
    policy: str
    #: VecNormalize keyword arguments, or None for no normalisation
    normalize: dict[str, Any] | None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    env_wrapper: list[Any] | None = None
    noise_type: str | None = None
    noise_std: float | None = None
    #: stable-baselines3 constructor arguments (strings such as ``lin_3.0e-4`` still as written)
    algo_kwargs: dict[str, Any] = field(default_factory=dict)


def config_path(algo: str, path: str | Path | None = None) -> Path:
    """``path`` if given, else the shipped ``configs/<algo>.yml``."""
    if algo not in ALGOS:
        raise ConfigError(f"algo: unknown algorithm {algo!r}; choose one of {', '.join(ALGOS)}")
    return Path(path) if path is not None else CONFIG_DIR / f"{algo}.yml"


def _check_block(algo: str, path: Path, section: str, block: Any) -> dict[str, Any]:
    where = f"{path}: {section}"
    if not isinstance(block, dict):
        raise ConfigError(
            f"{where}: expected a mapping of hyperparameters, got {type(block).__name__}"
        )
    out: dict[str, Any] = {}
    allowed = known_keys(algo)
    for key, value in block.items():
        if key not in _SCHEMA or algo not in _SCHEMA[key][2]:
            other = [a for a in ALGOS if key in _SCHEMA and a in _SCHEMA[key][2]]
            hint = f" (it is a {'/'.join(other)} key)" if other else ""
            raise ConfigError(
                f"{where}: unknown key {key!r} for {algo}{hint}; known keys: {', '.join(allowed)}"
            )
        type_name, conv, _ = _SCHEMA[key]
        try:
            out[key] = conv(value)
        except _WrongType as exc:
            detail = f" ({exc})" if str(exc) else ""
            hint = ""
            if isinstance(value, str) and _looks_like_float(value):
                hint = f"; YAML reads {value!r} as a string: write it with a dot, e.g. 1.0e-4"
            raise ConfigError(
                f"{where}: key {key!r} must be {type_name}, got {value!r} "
                f"({type(value).__name__}){detail}{hint}"
            ) from None
    if "noise_type" in out and "noise_std" not in out:
        raise ConfigError(f"{where}: key 'noise_type' needs 'noise_std' too")
    return out


def _looks_like_float(s: str) -> bool:
    try:
        float(s.removeprefix("lin_"))
    except ValueError:
        return False
    return True


def read_config_file(algo: str, path: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """Read and check every block of a config file; return ``{section: converted block}``."""
    file = config_path(algo, path)
    return _check_blocks(algo, file, _read_yaml(file))


def _read_yaml(file: Path) -> dict[Any, Any]:
    """The config file as written (a non-empty mapping), or a ConfigError."""
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{file}: cannot read the config file ({exc.strerror})") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{file}: not valid YAML: {exc}") from exc
    if not isinstance(data, dict) or not data:
        raise ConfigError(f"{file}: expected a mapping 'env id -> hyperparameters' (and 'default')")
    return data


def _check_blocks(algo: str, file: Path, data: dict[Any, Any]) -> dict[str, dict[str, Any]]:
    return {
        str(section): _check_block(algo, file, str(section), block)
        for section, block in data.items()
    }


def load_config(algo: str, env_id: str, path: str | Path | None = None) -> AlgoConfig:
    """The hyperparameters for ``env_id`` from ``path`` (default ``configs/<algo>.yml``).

    The env id's block if there is one, else ``default`` (as rl_zoo3 does). Raises
    :class:`ConfigError` if the file is malformed or has neither.
    """
    file = config_path(algo, path)
    data = _read_yaml(file)
    blocks = _check_blocks(algo, file, data)
    section = env_id if env_id in blocks else "default"
    if section not in blocks:
        raise ConfigError(f"{file}: no block for {env_id!r} and no 'default' block")
    return _build(algo, env_id, file, section, data[section], blocks[section])


def parse_override(cfg: AlgoConfig, overrides: Mapping[str, Any]) -> AlgoConfig:
    """``cfg`` with single hyperparameters replaced (checked like the file's keys).

    A value given as a string (from the command line, ``n_steps=64``) is read as YAML, so
    ``64`` is an int, ``1.0e-4`` a float and ``[64, 64]`` a list.
    """
    parsed = {k: yaml.safe_load(v) if isinstance(v, str) else v for k, v in overrides.items()}
    raw = {**cfg.raw, **parsed}
    block = _check_block(cfg.algo, Path(cfg.path), f"{cfg.section} (with --hyperparams)", raw)
    return _build(cfg.algo, cfg.env_id, Path(cfg.path), cfg.section, raw, block)


def _build(
    algo: str, env_id: str, file: Path, section: str, raw: dict[str, Any], block: dict[str, Any]
) -> AlgoConfig:
    block = dict(block)
    if "n_timesteps" not in block:
        raise ConfigError(f"{file}: {section}: key 'n_timesteps' is required (rl_zoo3 needs it)")
    normalize = block.pop("normalize", False)
    return AlgoConfig(
        algo=algo,
        env_id=env_id,
        path=str(file),
        section=section,
        raw=dict(raw),
        n_timesteps=block.pop("n_timesteps"),
        n_envs=block.pop("n_envs", 1),
        policy=block.pop("policy", "MlpPolicy"),
        normalize=None if normalize is False else ({} if normalize is True else normalize),
        env_kwargs=block.pop("env_kwargs", {}),
        env_wrapper=block.pop("env_wrapper", None),
        noise_type=block.pop("noise_type", None),
        noise_std=block.pop("noise_std", None),
        algo_kwargs=block,
    )


def import_wrappers(spec: list[Any] | None) -> Callable[[Any], Any] | None:
    """The ``env_wrapper`` entry as one callable ``env -> wrapped env`` (None: no wrapper)."""
    if not spec:
        return None
    wrappers: list[tuple[Any, dict[str, Any]]] = []
    for item in spec:
        name, kwargs = next(iter(item.items())) if isinstance(item, dict) else (item, {})
        module, _, cls = name.rpartition(".")
        try:
            wrapper = getattr(importlib.import_module(module), cls)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"env_wrapper: cannot import {name!r} ({exc})") from exc
        wrappers.append((wrapper, dict(kwargs or {})))

    def wrap(env: Any) -> Any:
        for cls, kwargs in wrappers:
            env = cls(env, **kwargs)
        return env

    return wrap
