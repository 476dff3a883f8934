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
Files are read with a ``yaml.SafeLoader`` (plain data only, no Python tags). rl_zoo3 accepts
Python expressions as strings for ``policy_kwargs``, ``normalize`` and ``replay_buffer_kwargs``
and ``eval``-s them; we never ``eval``. Such a value may be written either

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
The keys a block may hold are the rl_zoo3 keys (:data:`ZOO_KEYS`) and the arguments of the
algorithm's stable-baselines3 constructor, read from its signature (so an argument added by a
new stable-baselines3 release is accepted as is), except :data:`NOT_IN_FILE` (``env``, ``seed``,
``verbose``, ... : set by ``medrob train``, or objects). Every block of the file is checked when
it is loaded (not only the one used), and so is every ``--hyperparams`` value; each of these is a
:class:`~medrob_gym.errors.ConfigError` naming the file, the env id and the key:

- an unknown key, or a key of another algorithm (a file that another algorithm of ours takes
  as a whole, e.g. ``configs/ppo.yml`` given to ``--algo sac``, is called that algorithm's
  config: "configs/ppo.yml looks like a PPO config (...); pass --algo ppo or a SAC config");
- a key twice in a block, or an env block twice in the file (YAML would keep the last silently);
- a value of the wrong type or out of range: ``gamma`` outside [0, 1] (or NaN), ``batch_size``
  0, a non-positive learning rate, a ``net_arch`` that is not a list of layer sizes, an
  unknown ``policy_kwargs``/buffer argument (checked against the policy's signature), an
  ``env_wrapper`` that is not a ``gymnasium.Wrapper`` subclass or does not take the given
  arguments; an argument without a rule of its own is checked against its default's type;
- a file that is not UTF-8, not YAML (one line: ``FILE:LINE:COL: problem (YAML syntax)``), or
  not a mapping.

Floats must be written with a dot, ``1.0e-4``: YAML reads ``1e-4`` as a string (the error message
says so, and says to remove the quotes of a quoted number, ``n_steps: "64"``). Checking a file
imports stable-baselines3 (and torch).
"""

from __future__ import annotations

import ast
import functools
import importlib
import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from medrob_gym.baselines.sb3 import ALGOS, OFF_POLICY, ON_POLICY, algo_class
from medrob_gym.errors import ConfigError

__all__ = [
    "ALGOS",
    "CONFIG_DIR",
    "NOT_IN_FILE",
    "OFF_POLICY",
    "ON_POLICY",
    "SAFE_NAMES",
    "WRAPPER_MODULES",
    "ZOO_KEYS",
    "ZOO_UNSUPPORTED",
    "AlgoConfig",
    "config_path",
    "default_policy",
    "import_vector_wrappers",
    "import_wrappers",
    "known_keys",
    "load_config",
    "parse_override",
    "parse_safe_expression",
    "read_config_file",
    "vector_wrappable",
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
# the schema: which keys a block may hold (the SB3 constructor's signature + the zoo's keys),
# and the type and range of each
# --------------------------------------------------------------------------------------------


class _WrongType(Exception):
    """Raised by a converter; the loader turns it into a ConfigError with file/env/key."""


@dataclass(frozen=True)
class _Type:
    """A value's type as shown in error messages, and its converter (raises _WrongType)."""

    name: str
    conv: Callable[[Any], Any]


def _number(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _WrongType
    x = float(v)
    if not math.isfinite(x):
        raise _WrongType("not a finite number")
    return x


def _interval(low: float, high: float, low_open: bool, high_open: bool) -> str:
    if high == math.inf:
        return "" if low == -math.inf else f"{'>' if low_open else '>='} {low:g}"
    if low == -math.inf:
        return f"{'<' if high_open else '<='} {high:g}"
    return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"


def _float(
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> _Type:
    """A finite number in the interval (ints are accepted, as YAML writes ``1`` for 1.0)."""
    span = _interval(low, high, low_open, high_open)

    def conv(v: Any) -> float:
        x = _number(v)
        if x < low or x > high or (low_open and x == low) or (high_open and x == high):
            raise _WrongType(f"out of range: must be {span}")
        return x

    return _Type(f"float {span}".strip(), conv)


def _int(minimum: int | None = None) -> _Type:
    """An int (``!!float 1e6`` too: the zoo's idiom for counts), at least ``minimum``."""

    def conv(v: Any) -> int:
        if isinstance(v, float) and v.is_integer():
            v = int(v)
        if isinstance(v, bool) or not isinstance(v, int):
            raise _WrongType
        if minimum is not None and v < minimum:
            raise _WrongType(f"out of range: must be >= {minimum}")
        return v

    return _Type("int" if minimum is None else f"int >= {minimum}", conv)


def _bool_conv(v: Any) -> bool:
    if not isinstance(v, bool):
        raise _WrongType
    return v


def _str_conv(v: Any) -> str:
    if not isinstance(v, str):
        raise _WrongType
    return v


_BOOL = _Type("bool", _bool_conv)
_STR = _Type("str", _str_conv)


def _optional(t: _Type) -> _Type:
    return _Type(f"{t.name} | null", lambda v: None if v is None else t.conv(v))


def _choice(*choices: str) -> _Type:
    def conv(v: Any) -> str:
        if v not in choices:
            raise _WrongType
        return str(v)

    return _Type(" | ".join(map(repr, choices)), conv)


def _schedule() -> _Type:
    """A float >= 0, or zoo's ``lin_<float>`` (linear decay from it to 0); 0 freezes (as in
    rl_zoo3, which rejects only negative values)."""
    positive = _float(0.0)

    def conv(v: Any) -> float | str:
        if isinstance(v, str):
            kind, _, value = v.partition("_")
            try:
                start = float(value)
            except ValueError:
                raise _WrongType from None
            if kind != "lin":
                raise _WrongType
            positive.conv(start)
            return v
        return float(positive.conv(v))

    return _Type("float | 'lin_<float>', >= 0", conv)


def _plain(v: Any) -> Any:
    """Plain data (what JSON can store: the raw block is saved in every agent's metadata)."""
    if v is None or isinstance(v, bool | int | str):
        return v
    if isinstance(v, float):
        return _number(v)
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, dict) and all(isinstance(k, str) for k in v):
        return {k: _plain(x) for k, x in v.items()}
    raise _WrongType(f"{type(v).__name__} is not plain data")


_PLAIN = _Type("plain data (number, str, bool, list, mapping)", _plain)


def _mapping(*, expression: bool) -> _Type:
    """A mapping with str keys; ``expression``: a zoo-style ``dict(...)`` string too."""

    def conv(v: Any) -> dict[str, Any]:
        if isinstance(v, str) and expression:
            try:
                v = parse_safe_expression(v)
            except ValueError as exc:
                raise _WrongType(str(exc)) from exc
        if not isinstance(v, dict) or not all(isinstance(k, str) for k in v):
            raise _WrongType
        return dict(v)

    return _Type("mapping | zoo-style dict(...) string" if expression else "mapping", conv)


def _convert_fields(
    value: dict[str, Any], fields: Mapping[str, _Type], what: str
) -> dict[str, Any]:
    """``value`` with each entry converted by its type in ``fields`` (raises _WrongType)."""
    unknown = sorted(set(value) - set(fields))
    if unknown:
        allowed = ", ".join(sorted(fields))
        raise _WrongType(f"unknown {what} argument(s) {unknown}; allowed: {allowed}")
    out: dict[str, Any] = {}
    for key, item in value.items():
        try:
            out[key] = fields[key].conv(item)
        except _WrongType as exc:
            detail = f" ({exc})" if str(exc) else ""
            raise _WrongType(
                f"{what} argument {key!r} must be {fields[key].name}, got {item!r}{detail}"
            ) from None
    return out


def _checked_mapping(fields: Mapping[str, _Type], what: str, *, expression: bool) -> _Type:
    """A mapping whose keys are ``fields`` (each converted by its type)."""
    base = _mapping(expression=expression)
    return _Type(base.name, lambda v: _convert_fields(base.conv(v), fields, what))


_VEC_NORMALIZE = _checked_mapping(
    {
        "norm_obs": _BOOL,
        "norm_reward": _BOOL,
        "clip_obs": _float(0.0, low_open=True),
        "clip_reward": _float(0.0, low_open=True),
        "epsilon": _float(0.0, low_open=True),
        "gamma": _float(0.0, 1.0),
    },
    "VecNormalize",
    expression=True,
)


def _normalize_conv(v: Any) -> bool | dict[str, Any]:
    return v if isinstance(v, bool) else _VEC_NORMALIZE.conv(v)


def _train_freq_conv(v: Any) -> int | list[Any]:
    if isinstance(v, list | tuple) and len(v) == 2 and v[1] in ("step", "episode"):
        return [_int(1).conv(v[0]), v[1]]
    return int(_int(1).conv(v))


def _ent_coef(auto: bool) -> _Type:
    """PPO/A2C: a float >= 0; SAC also ``auto`` or ``auto_<initial value>``."""
    number = _float(0.0)

    def conv(v: Any) -> float | str:
        if auto and isinstance(v, str) and (v == "auto" or v.startswith("auto_")):
            if v != "auto":
                try:
                    start = float(v.removeprefix("auto_"))
                except ValueError:
                    raise _WrongType from None
                _float(0.0, low_open=True).conv(start)
            return v
        return float(number.conv(v))

    return _Type("float >= 0 | 'auto' | 'auto_<float>'" if auto else number.name, conv)


def _auto_or_float_conv(v: Any) -> float | str:
    return v if v == "auto" else _float().conv(v)


#: ``env_wrapper`` classes must live in one of these modules (or their submodules)
WRAPPER_MODULES: tuple[str, ...] = (
    "gymnasium.wrappers",
    "stable_baselines3.common",
    "sb3_contrib.common.wrappers",
    "rl_zoo3.wrappers",
    "medrob_gym",
)


def _wrapper_class(name: str) -> type:
    """The gymnasium.Wrapper subclass ``name`` (from an allowed module); raises _WrongType."""
    module, _, cls_name = name.rpartition(".")
    if not module or not any(module == m or module.startswith(m + ".") for m in WRAPPER_MODULES):
        raise _WrongType(f"wrapper {name!r} is not from an allowed module {WRAPPER_MODULES}")
    try:
        cls = getattr(importlib.import_module(module), cls_name)
    except (ImportError, AttributeError) as exc:
        raise _WrongType(f"cannot import {name!r} ({exc})") from exc
    import gymnasium as gym

    if not (isinstance(cls, type) and issubclass(cls, gym.Wrapper)):
        raise _WrongType(f"{name!r} is not a gymnasium.Wrapper subclass")
    return cls


def _env_wrapper_conv(v: Any) -> list[Any]:
    """Each entry: ``module.Class`` or ``{module.Class: {kwarg: value}}``, checked by importing
    the class (from :data:`WRAPPER_MODULES` only) and binding the kwargs to its signature."""
    items = v if isinstance(v, list) else [v]
    for item in items:
        name, kwargs = next(iter(item.items())) if isinstance(item, dict) else (item, None)
        if (isinstance(item, dict) and len(item) != 1) or not isinstance(name, str):
            raise _WrongType
        cls = _wrapper_class(name)
        if kwargs is not None and not (
            isinstance(kwargs, dict) and all(isinstance(k, str) for k in kwargs)
        ):
            raise _WrongType(f"the arguments of {name!r} must be a mapping")
        try:
            inspect.signature(cls).bind(None, **(kwargs or {}))
        except TypeError as exc:
            raise _WrongType(f"{name!r} does not take these arguments ({exc})") from None
    return list(items)


#: the types of the zoo's own keys (rl_zoo3 consumes them; they are not constructor arguments);
#: ``noise_type``/``noise_std`` only for the algorithms that take an ``action_noise``
_ZOO_TYPES: dict[str, _Type] = {
    "n_timesteps": _int(1),
    "n_envs": _int(1),
    "normalize": _Type("bool | mapping of VecNormalize arguments", _normalize_conv),
    "env_kwargs": _mapping(expression=False),
    "env_wrapper": _Type("dotted gymnasium.Wrapper class name | list of them", _env_wrapper_conv),
    "noise_type": _choice("normal", "ornstein-uhlenbeck"),
    "noise_std": _float(0.0),
    "frame_stack": _int(1),
}

#: keys that rl_zoo3 consumes itself; the rest are stable-baselines3 constructor arguments
ZOO_KEYS: frozenset[str] = frozenset({*_ZOO_TYPES, "policy"})  # policy: per algorithm

#: keys rl_zoo3 knows that ``medrob train`` does not support (rejected with this reason)
ZOO_UNSUPPORTED: dict[str, str] = {
    "callback": "callbacks are Python objects; medrob train sets its own",
    "vec_env_wrapper": "only env_wrapper (per-env gymnasium wrappers) is supported",
    "monitor_kwargs": "medrob train sets up the Monitor itself",
}

#: constructor arguments a config file cannot set, and why (every other argument of the
#: algorithm's class is accepted: new stable-baselines3 arguments need no change here)
NOT_IN_FILE: dict[str, str] = {
    "env": "the environment is made by medrob train from the env id (and env_kwargs)",
    "seed": "the seed is --seed (rl_zoo3 passes its own --seed as well)",
    "verbose": "the verbosity is --verbose (rl_zoo3 passes its own as well)",
    "tensorboard_log": "medrob train logs to <run>/tb (rl_zoo3: --tensorboard-log)",
    "_init_setup_model": "a private stable-baselines3 switch",
    "action_noise": "an object; write noise_type and noise_std (rl_zoo3's keys) instead",
    "replay_buffer_class": "a class; a config file names no code to import (only wrappers)",
    "rollout_buffer_class": "a class; a config file names no code to import (only wrappers)",
}

#: the types (with their ranges) of the constructor arguments we know; an argument not listed
#: here (a new one) is checked against the type of its default value
_ARG_TYPES: dict[str, _Type] = {
    "learning_rate": _schedule(),
    "gamma": _float(0.0, 1.0),
    "gae_lambda": _float(0.0, 1.0),
    "policy_kwargs": _optional(_mapping(expression=True)),
    "use_sde": _BOOL,
    "sde_sample_freq": _int(-1),
    "device": _STR,
    "n_steps": _int(1),
    "vf_coef": _float(0.0),
    "max_grad_norm": _float(0.0, low_open=True),
    "normalize_advantage": _BOOL,
    "batch_size": _int(1),
    "n_epochs": _int(1),
    "clip_range": _schedule(),
    "clip_range_vf": _optional(_schedule()),
    "target_kl": _optional(_float(0.0, low_open=True)),
    "rms_prop_eps": _float(0.0, low_open=True),
    "use_rms_prop": _BOOL,
    "stats_window_size": _int(1),
    "rollout_buffer_kwargs": _optional(_mapping(expression=False)),
    "buffer_size": _int(1),
    "learning_starts": _int(0),
    "tau": _float(0.0, 1.0, low_open=True),
    "train_freq": _Type("int >= 1 | [int >= 1, 'step' | 'episode']", _train_freq_conv),
    "gradient_steps": _int(-1),
    "optimize_memory_usage": _BOOL,
    "replay_buffer_kwargs": _optional(_mapping(expression=True)),
    "target_update_interval": _int(1),
    "target_entropy": _Type("float | 'auto'", _auto_or_float_conv),
    "use_sde_at_warmup": _BOOL,
    "policy_delay": _int(1),
    "target_policy_noise": _float(0.0),
    "target_noise_clip": _float(0.0),
}


def _type_of_default(default: Any) -> _Type:
    """The type of an argument we have no entry for, from its default value."""
    if isinstance(default, bool):
        return _BOOL
    if isinstance(default, int):
        return _int()
    if isinstance(default, float):
        return _float()
    if isinstance(default, str):
        return _STR
    return _PLAIN


@functools.cache
def _parameters(cls: type) -> dict[str, Any]:
    """Keyword parameter name -> default (``inspect.Parameter.empty`` if none) of ``cls``."""
    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    return {
        name: p.default for name, p in inspect.signature(cls).parameters.items() if p.kind in kinds
    }


def _constructor(algo: str) -> dict[str, Any]:
    """The arguments of ``algo``'s stable-baselines3 class (imports torch), name -> default."""
    return _parameters(algo_class(algo))


def _key_types(algo: str) -> dict[str, _Type]:
    """Every key a block of ``configs/<algo>.yml`` may contain -> its type."""
    params = _constructor(algo)
    types = {
        key: (_ent_coef(isinstance(default, str)) if key == "ent_coef" else None)
        or _ARG_TYPES.get(key)
        or _type_of_default(default)
        for key, default in params.items()
        if key not in NOT_IN_FILE and key not in ZOO_KEYS
    }
    for key, t in _ZOO_TYPES.items():
        if key not in ("noise_type", "noise_std") or "action_noise" in params:
            types[key] = t
    # the policy names are the class's own (RecurrentPPO's are MlpLstmPolicy, ...)
    types["policy"] = _choice(*algo_class(algo).policy_aliases)
    return types


def default_policy(algo: str) -> str:
    """The policy of a block with no ``policy`` key: the class's first alias (``MlpPolicy``;
    ``MlpLstmPolicy`` for ``ppo_lstm``)."""
    return next(iter(algo_class(algo).policy_aliases))


def known_keys(algo: str) -> list[str]:
    """Every key a block of ``configs/<algo>.yml`` may contain (imports stable-baselines3)."""
    return sorted(_key_types(algo))


# -- the nested mappings: policy_kwargs and the buffers' kwargs -------------------------------

#: arguments that stable-baselines3 passes to the policy / buffer itself (a duplicate in the
#: file would be a TypeError at train time); ``use_sde``: the top-level key sets it
_PASSED_TO_POLICY = frozenset({"observation_space", "action_space", "lr_schedule", "use_sde"})
_PASSED_TO_BUFFER = frozenset(
    {"buffer_size", "observation_space", "action_space", "device", "n_envs", "gamma"}
    | {"gae_lambda", "optimize_memory_usage"}
)
#: class-valued policy arguments: a file cannot name code to import
_CLASS_ARGS = frozenset({"features_extractor_class", "optimizer_class"})


def _layers(v: Any) -> bool:
    return isinstance(v, list | tuple) and all(
        isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in v
    )


def _net_arch(heads: tuple[str, ...], *, all_heads: bool) -> _Type:
    """A list of layer sizes (ints >= 1), or a mapping of the heads to such lists."""
    name = f"list of ints >= 1 | mapping {{{', '.join(heads)}}} -> list of ints >= 1"

    def conv(v: Any) -> Any:
        if _layers(v):
            return v
        if (
            isinstance(v, dict)
            and v
            and set(v) <= set(heads)
            and (not all_heads or set(v) == set(heads))
            and all(_layers(x) for x in v.values())
        ):
            return v
        raise _WrongType

    return _Type(name, conv)


def _activation_conv(v: Any) -> Any:
    if isinstance(v, type):  # only SAFE_NAMES can produce a class (parse_safe_expression)
        return v
    raise _WrongType(
        "an activation class needs the zoo-style string form, e.g. "
        'policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh)"'
    )


def _policy_types(policy_cls: type) -> dict[str, _Type]:
    from stable_baselines3.common.policies import ActorCriticPolicy

    on_policy = issubclass(policy_cls, ActorCriticPolicy)
    known: dict[str, _Type] = {
        "net_arch": _net_arch(("pi", "vf") if on_policy else ("pi", "qf"), all_heads=not on_policy),
        "activation_fn": _Type("an activation class (nn.ReLU, nn.Tanh, ...)", _activation_conv),
        "log_std_init": _float(),
        "n_critics": _int(1),
        "clip_mean": _float(0.0, low_open=True),
        "features_extractor_kwargs": _mapping(expression=False),
        "optimizer_kwargs": _mapping(expression=False),
    }
    return {
        key: known.get(key) or _type_of_default(default)
        for key, default in _parameters(policy_cls).items()
        if key not in _PASSED_TO_POLICY and key not in _CLASS_ARGS
    }


def _check_nested(where: str, key: str, out: dict[str, Any], types: Mapping[str, _Type]) -> None:
    """Convert the mapping ``out[key]`` entry by entry (ConfigError naming the entry)."""
    try:
        out[key] = _convert_fields(out[key], types, key)
    except _WrongType as exc:
        raise ConfigError(f"{where}: key {key!r}: {exc}") from None


def _check_cross(algo: str, where: str, out: dict[str, Any]) -> None:
    """The checks that involve more than one key (each would fail at train time)."""
    if "noise_type" in out and "noise_std" not in out:
        raise ConfigError(f"{where}: key 'noise_type' needs 'noise_std' too")
    params = _constructor(algo)
    if out.get("policy_kwargs"):
        cls = algo_class(algo).policy_aliases[out.get("policy", default_policy(algo))]
        _check_nested(where, "policy_kwargs", out, _policy_types(cls))
    for key, module, name in (
        ("replay_buffer_kwargs", "stable_baselines3.common.buffers", "ReplayBuffer"),
        ("rollout_buffer_kwargs", "stable_baselines3.common.buffers", "RolloutBuffer"),
    ):
        if out.get(key):
            buffer = getattr(importlib.import_module(module), name)
            types = {
                k: _type_of_default(d)
                for k, d in _parameters(buffer).items()
                if k not in _PASSED_TO_BUFFER
            }
            _check_nested(where, key, out, types)
    # PPO asserts batch_size > 1 when it normalises the advantage (its default)
    if "batch_size" in params and "normalize_advantage" in params:
        normalize = out.get("normalize_advantage", params["normalize_advantage"])
        if normalize and out.get("batch_size", params["batch_size"]) < 2:
            raise ConfigError(
                f"{where}: key 'batch_size' must be >= 2 when normalize_advantage is true "
                "(the advantage of one sample cannot be normalised)"
            )


# --------------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DroppedKeysNote:
    """A ``--hyperparams`` mapping (``env_kwargs``, ``policy_kwargs``, ...) that replaced the
    block's own mapping and so dropped some of its keys (as rl_zoo3 does, not merged).

    Kept as data, not as a sentence, so that a caller can tell two notes apart by what they
    say (``medrob tune`` shows each dropped set once per study) and phrase them its own way;
    ``str(note)`` is the line ``medrob train`` prints.
    """

    #: the block's key whose mapping was replaced (``env_kwargs``)
    key: str
    #: the block's entries the new mapping lacks (``{"dataset": "extmarker"}``)
    dropped: dict[str, Any]
    #: the new mapping with the dropped entries put back: what keeps them
    merged: dict[str, Any]

    def message(self, source: str = "--hyperparams") -> str:
        """One line; ``source`` names what gave the new mapping."""
        shown = ", ".join(f"{k}: {_flow(v)}" for k, v in self.dropped.items())
        return f"note: {source} {self.key} replaces the block's {self.key}: dropped {shown}"

    def __str__(self) -> str:
        # an activation class is written in a zoo-style string, not in a mapping: no example
        example = "" if "nn." in repr(self.merged) else f": {self.key}={_flow(self.merged)}"
        return f"{self.message()} (repeat the keys to keep them{example})"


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
    #: rl_zoo3's ``frame_stack``: the policy sees the newest this many observations,
    #: concatenated (``VecFrameStack`` over the normalised observations); None: one
    frame_stack: int | None = None
    noise_type: str | None = None
    noise_std: float | None = None
    #: stable-baselines3 constructor arguments (strings such as ``lin_3.0e-4`` still as written)
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    #: what the user may not expect, for the caller to print (``medrob train`` prints each
    #: ``str(note)`` before it trains): a ``--hyperparams`` mapping (``env_kwargs``,
    #: ``policy_kwargs``, ...) that dropped keys of the block's, see :func:`parse_override`
    notes: tuple[DroppedKeysNote, ...] = ()


def config_path(algo: str, path: str | Path | None = None) -> Path:
    """``path`` if given, else the shipped ``configs/<algo>.yml``.

    A bare file name, or ``configs/<name>`` as the README and ``--help`` write it, that is not
    a file here but is one of the shipped configs (e.g. ``ppo-residual.yml``) is the shipped
    file, so an installed package needs no checkout.
    """
    if algo not in ALGOS:
        raise ConfigError(f"algo: unknown algorithm {algo!r}; choose one of {', '.join(ALGOS)}")
    if path is None:
        return CONFIG_DIR / f"{algo}.yml"
    file = Path(path)
    shipped = CONFIG_DIR / file.name
    if not file.exists() and file.parent in (Path(), Path("configs")) and shipped.is_file():
        return shipped
    return file


def _unknown_key(algo: str, where: str, key: Any) -> ConfigError:
    if key in NOT_IN_FILE:
        return ConfigError(
            f"{where}: key {key!r} cannot be set in a config file: {NOT_IN_FILE[key]}"
        )
    if key in ZOO_UNSUPPORTED:
        return ConfigError(
            f"{where}: rl_zoo3 key {key!r} is not supported by medrob train: {ZOO_UNSUPPORTED[key]}"
        )
    other = [a for a in ALGOS if a != algo and key in _key_types(a)]
    hint = f" (it is a {'/'.join(other)} key)" if other else ""
    policy = default_policy(algo)
    if not other and key in _policy_types(algo_class(algo).policy_aliases[policy]):
        # e.g. lstm_hidden_size or net_arch at the top level: the policy's, not the algorithm's
        hint = f" (it is an argument of the policy {policy}: write policy_kwargs: {{{key}: ...}})"
    return ConfigError(
        f"{where}: unknown key {key!r} for {algo}{hint}; known keys: {', '.join(known_keys(algo))}"
    )


def _check_block(algo: str, path: Path, section: str, block: Any) -> dict[str, Any]:
    where = f"{path}: {section}"
    if not isinstance(block, dict):
        raise ConfigError(
            f"{where}: expected a mapping of hyperparameters, got {type(block).__name__}"
        )
    types = _key_types(algo)
    out: dict[str, Any] = {}
    for key, value in block.items():
        if key not in types:
            raise _unknown_key(algo, where, key)
        try:
            out[key] = types[key].conv(value)
        except _WrongType as exc:
            detail = f" ({exc})" if str(exc) else ""
            hint = _string_number_hint(key, value, types[key])
            raise ConfigError(
                f"{where}: key {key!r} must be {types[key].name}, got {value!r} "
                f"({type(value).__name__}){detail}{hint}"
            ) from None
    _check_cross(algo, where, out)
    return out


def _string_number_hint(key: str, value: Any, t: _Type) -> str:
    """The fix for a number that YAML read as a string, if that is why ``value`` was refused
    ("" otherwise: a string the key refuses as a number too, e.g. ``lin_-1.0e-3``).

    Unquoted, YAML 1.1 reads ``64`` and ``1.0e-4`` as numbers: such a string was quoted. It
    reads ``1e-4`` (no dot) as a string, quoted or not: the fix is the dot.
    """
    if not isinstance(value, str):
        return ""
    try:
        number = float(value)
        t.conv(int(number) if number.is_integer() and "." not in value else number)
    except (ValueError, OverflowError, _WrongType):
        return ""
    unquoted = _yaml_value(value) if value.strip() else None
    if isinstance(unquoted, int | float) and not isinstance(unquoted, bool):
        return f"; the quotes make it a string: remove them ({key}: {value.strip()})"
    mantissa, _, exponent = value.strip().lower().partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    if exponent and exponent[0] not in "+-":
        exponent = "+" + exponent  # YAML 1.1 reads 1.0e5 as a string too
    dotted = f"{mantissa}e{exponent}" if exponent else mantissa
    if not isinstance(_yaml_value(dotted), float):  # e.g. -.5e-3: YAML wants a digit first
        dotted = repr(number)
    return f"; YAML reads {value!r} as a string: write it with a dot ({key}: {dotted})"


def read_config_file(algo: str, path: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """Read and check every block of a config file; return ``{section: converted block}``."""
    file = config_path(algo, path)
    return _check_blocks(algo, file, _read_yaml(file))


class _DuplicateKey(yaml.constructor.ConstructorError):
    """A mapping with the same key twice (plain YAML keeps the last one without a word)."""


class _UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that rejects a mapping holding one key twice.

    A duplicate env block or hyperparameter would otherwise win silently over the first. Keys
    brought in by a merge (``<<: *anchor``) may be overridden, as YAML intends.
    """

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, yaml.Node] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=deep)  # type: ignore[no-untyped-call]
            try:
                first = seen.setdefault(key, key_node)
            except TypeError:  # an unhashable key: the base class reports it
                continue
            if first is not key_node:
                raise _DuplicateKey(
                    problem=f"duplicate key {key!r} (also on line {first.start_mark.line + 1})",
                    problem_mark=key_node.start_mark,
                )
        return super().construct_mapping(node, deep=deep)


def _yaml_value(text: str) -> Any:
    """``text`` read as YAML (safe: plain data only; a key twice is an error)."""
    return yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader subclass: safe


def _read_yaml(file: Path) -> dict[Any, Any]:
    """The config file as written (a non-empty mapping), or a ConfigError."""
    try:
        raw = file.read_bytes()
    except OSError as exc:
        names = ", ".join(sorted(p.name for p in CONFIG_DIR.glob("*.yml")))
        raise ConfigError(
            f"{file}: cannot read the config file ({exc.strerror}); the shipped ones are "
            f"{names} (give the bare name; `python -m medrob_gym.configs NAME` prints a path)"
        ) from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise ConfigError(
            f"{file}: line {line}: not UTF-8 text (byte 0x{raw[exc.start]:02x}); save the file "
            "as UTF-8"
        ) from None
    try:
        data = _yaml_value(text)
    except _DuplicateKey as exc:
        mark = exc.problem_mark
        at = "" if mark is None else f"line {mark.line + 1}: "
        raise ConfigError(
            f"{file}: {at}{exc.problem}: remove one (YAML would silently keep the last)"
        ) from None
    except yaml.YAMLError as exc:
        raise ConfigError(_yaml_error(file, text, exc)) from None
    if not isinstance(data, dict) or not data:
        raise ConfigError(f"{file}: expected a mapping 'env id -> hyperparameters' (and 'default')")
    return data


def _yaml_error(file: Path, text: str, exc: yaml.YAMLError) -> str:
    """PyYAML's multi-line message as one line: ``FILE:LINE:COL: problem (YAML syntax)``."""
    if isinstance(exc, yaml.reader.ReaderError):  # a control character: no mark, a position
        line = text[: exc.position].count("\n") + 1
        col = exc.position - (text.rfind("\n", 0, exc.position) + 1) + 1
        return (
            f"{file}:{line}:{col}: unacceptable character #x{exc.character:04x}: {exc.reason} "
            "(YAML syntax)"
        )
    if not isinstance(exc, yaml.MarkedYAMLError) or exc.problem_mark is None:
        return f"{file}: not valid YAML: {str(exc).splitlines()[0]}"  # pragma: no cover
    mark = exc.problem_mark
    problem = exc.problem or exc.context or "not valid YAML"
    if isinstance(exc, yaml.constructor.ConstructorError):  # e.g. !!python/object
        return (
            f"{file}:{mark.line + 1}:{mark.column + 1}: not valid YAML here: {problem} "
            "(a config file holds plain data only: no tags such as !!python/...)"
        )
    opened = exc.context_mark
    unclosed = exc.context is not None and ("flow" in exc.context or "quoted" in exc.context)
    if exc.problem and unclosed and opened is not None and opened.line != mark.line:
        # an unclosed bracket or quote: where it was opened is where to look
        problem += f", {exc.context} started at {opened.line + 1}:{opened.column + 1}"
    return f"{file}:{mark.line + 1}:{mark.column + 1}: {problem} (YAML syntax)"


def _check_shipped_owner(algo: str, file: Path) -> None:
    """A ConfigError if ``file`` is one of the shipped configs of another algorithm.

    ``_other_algo_file`` goes by the keys, and SAC's shipped blocks use only keys TD3 takes too:
    ``--algo td3 --config configs/sac.yml`` would train TD3 on hyperparameters tuned for SAC
    without a word. A shipped file's name says whose it is (``ppo-residual.yml``: PPO's); a
    user's own file may be named anything and is not checked here.
    """
    try:
        shipped = file.resolve().parent == CONFIG_DIR.resolve()
    except OSError:  # pragma: no cover - an unreadable path fails in _read_yaml first
        return
    owner = file.stem.split("-")[0]
    if not shipped or owner == algo or owner not in ALGOS:
        return
    theirs, ours = algo_class(owner).__name__, algo_class(algo).__name__
    raise ConfigError(
        f"{file}: the shipped {theirs} config (its blocks were tuned for {theirs}), not "
        f"{_article(ours)} {ours} one; leave out --config for {ours}'s own "
        f"(configs/{algo}.yml), pass --algo {owner}, or copy {file.name} under another name "
        f"to train {ours} with its blocks"
    )


def _other_algo_file(algo: str, file: Path, data: dict[Any, Any]) -> ConfigError | None:
    """A ConfigError if ``file`` is another algorithm's config: some of its keys (or policy
    names) are not ``algo``'s, and another algorithm takes every key and policy of every block
    (``medrob train --algo sac --config configs/ppo.yml``); None otherwise (the per-block
    errors say what is wrong)."""
    blocks = [b for b in data.values() if isinstance(b, dict)]
    keys = [k for b in blocks for k in b if k not in NOT_IN_FILE and k not in ZOO_UNSUPPORTED]
    policies = [b["policy"] for b in blocks if isinstance(b.get("policy"), str)]

    def foreign(a: str) -> tuple[list[Any], list[str]]:
        """The keys and the policy names of the file that ``a`` does not take."""
        types, aliases = _key_types(a), algo_class(a).policy_aliases
        return (
            list(dict.fromkeys(k for k in keys if k not in types)),
            list(dict.fromkeys(p for p in policies if p not in aliases)),
        )

    own_keys, own_policies = foreign(algo)
    if not own_keys and not own_policies:
        return None
    fits = [a for a in ALGOS if a != algo and foreign(a) == ([], [])]
    if not fits:
        return None
    # ppo and ppo_lstm take the same keys: the file's name (ppo-residual.yml: ppo) decides
    fits = [a for a in fits if a == file.stem.split("-")[0]] or fits
    names = [algo_class(a).__name__ for a in fits]
    owner = " or ".join(f"{n}'s" for n in names)
    evidence = []
    if own_keys:
        shown = ", ".join(map(str, own_keys[:4])) + (", ..." if len(own_keys) > 4 else "")
        evidence.append(f"key{'s' if len(own_keys) > 1 else ''} {shown} ")
        evidence[-1] += f"{'are' if len(own_keys) > 1 else 'is'} {owner}"
    if own_policies:
        verb = "are" if len(own_policies) > 1 else "is"
        evidence.append(f"policy {', '.join(own_policies)} {verb} {owner}")
    options = " or ".join(f"--algo {a}" for a in fits)
    return ConfigError(
        f"{file} looks like {_article(names[0])} {' or '.join(names)} config "
        f"({'; '.join(evidence)}); pass {options} or {_article(algo_class(algo).__name__)} "
        f"{algo_class(algo).__name__} config"
    )


def _article(name: str) -> str:
    """``a`` or ``an`` before an algorithm's class name (an A2C, a PPO)."""
    return "an" if name[:1] in "AEIOU" else "a"


def _check_blocks(algo: str, file: Path, data: dict[Any, Any]) -> dict[str, dict[str, Any]]:
    other = _other_algo_file(algo, file, data)
    if other is not None:
        raise other
    _check_shipped_owner(algo, file)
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

    A mapping replaces the block's mapping as a whole, as in rl_zoo3 (``env_kwargs={latency_ms:
    200}`` drops the block's ``dataset``); each key so dropped is told in the result's
    :attr:`~AlgoConfig.notes` (a :class:`DroppedKeysNote` per overridden key), for the
    caller to print.
    """
    parsed: dict[str, Any] = {}
    for key, value in overrides.items():
        if not isinstance(value, str):
            parsed[key] = value
            continue
        try:
            parsed[key] = _yaml_value(value)
        except yaml.YAMLError as exc:
            problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
            raise ConfigError(
                f"--hyperparams: {key}={value!r} is not a YAML value ({problem}); e.g. "
                'n_steps=64, learning_rate=1.0e-4, "policy_kwargs={net_arch: [64, 64]}"'
            ) from None
    raw = {**cfg.raw, **parsed}
    block = _check_block(cfg.algo, Path(cfg.path), f"{cfg.section} (with --hyperparams)", raw)
    new = _build(cfg.algo, cfg.env_id, Path(cfg.path), cfg.section, raw, block)
    notes = [_dropped_note(cfg, key, block[key]) for key in parsed if key in cfg.raw]
    return replace(new, notes=(*cfg.notes, *(n for n in notes if n is not None)))


def _dropped_note(cfg: AlgoConfig, key: str, value: Any) -> DroppedKeysNote | None:
    """The note for ``--hyperparams key=value`` when ``value`` (converted) is a mapping that
    lacks keys of the block's own mapping (None if nothing is dropped)."""
    old = _key_types(cfg.algo)[key].conv(cfg.raw[key])  # checked when the file was loaded
    if not (isinstance(old, dict) and isinstance(value, dict)):
        return None  # normalize: true, policy_kwargs: null, ...: plainly a whole new value
    dropped = {k: v for k, v in old.items() if k not in value}
    if not dropped:
        return None
    return DroppedKeysNote(key=key, dropped=dropped, merged={**old, **value})


def _flow(value: Any) -> str:
    """``value`` as one line of YAML (``{dataset: extmarker, latency_ms: 200}``); an activation
    class by its zoo name (``nn.Tanh``)."""
    if isinstance(value, type):
        return f"nn.{value.__name__}"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_flow(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_flow(v) for v in value) + "]"
    text: str = yaml.safe_dump(value, default_flow_style=True, width=math.inf)
    return text.removesuffix("\n").removesuffix("\n...")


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
        policy=block.pop("policy", default_policy(algo)),
        normalize=None if normalize is False else ({} if normalize is True else normalize),
        env_kwargs=block.pop("env_kwargs", {}),
        env_wrapper=block.pop("env_wrapper", None),
        frame_stack=_frame_stack(block.pop("frame_stack", None)),
        noise_type=block.pop("noise_type", None),
        noise_std=block.pop("noise_std", None),
        algo_kwargs=block,
    )


def _frame_stack(n: int | None) -> int | None:
    """``frame_stack`` as the code uses it: None for no stacking (a stack of 1 is none)."""
    return None if n is None or n == 1 else n


def _wrapper_list(spec: list[Any]) -> list[tuple[Any, dict[str, Any]]]:
    wrappers: list[tuple[Any, dict[str, Any]]] = []
    for item in spec:
        name, kwargs = next(iter(item.items())) if isinstance(item, dict) else (item, {})
        try:
            wrapper = _wrapper_class(name)
        except _WrongType as exc:
            raise ConfigError(f"env_wrapper: {exc}") from None
        wrappers.append((wrapper, dict(kwargs or {})))
    return wrappers


def vector_wrappable(spec: list[Any] | None) -> bool:
    """Whether every ``env_wrapper`` class has a vector counterpart (its ``vector_wrapper``
    attribute, e.g. :class:`~medrob_gym.baselines.residual.ResidualWrapper`'s), so the
    wrapped env can still run as a native vector env."""
    return all(hasattr(cls, "vector_wrapper") for cls, _ in _wrapper_list(spec or []))


def import_vector_wrappers(spec: list[Any] | None) -> Callable[[Any], Any] | None:
    """The ``env_wrapper`` entry as ``vector env -> wrapped vector env``, with each class's
    ``vector_wrapper`` (None: no wrapper); a class without one is a ConfigError."""
    if not spec:
        return None
    wrappers = []
    for cls, kwargs in _wrapper_list(spec):
        vector = getattr(cls, "vector_wrapper", None)
        if vector is None:
            raise ConfigError(
                f"env_wrapper: {cls.__module__}.{cls.__name__} has no vector counterpart; "
                "train with --vec-env dummy"
            )
        wrappers.append((vector, kwargs))
    return _chain(wrappers)


def import_wrappers(spec: list[Any] | None) -> Callable[[Any], Any] | None:
    """The ``env_wrapper`` entry as one callable ``env -> wrapped env`` (None: no wrapper)."""
    if not spec:
        return None
    return _chain(_wrapper_list(spec))


def _chain(wrappers: list[tuple[Any, dict[str, Any]]]) -> Callable[[Any], Any]:
    """``env -> wrapped env``: each ``(class, kwargs)`` applied in order."""

    def wrap(env: Any) -> Any:
        for cls, kwargs in wrappers:
            env = cls(env, **kwargs)
        return env

    return wrap
