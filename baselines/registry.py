"""Which agents exist for which environment.

Modules that define agents call :func:`register_agent` at import time. :func:`agents_for`
imports them (the list :data:`AGENT_MODULES`) and returns what is registered for an env id;
:func:`envs_of` the env ids an agent name is registered for.
"""

from __future__ import annotations

import importlib
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from medrob_gym.baselines.agent import Agent, RandomAgent

from medrob_gym.envs import ENV_IDS
from medrob_gym.errors import InvalidArgumentError

#: modules that register agents when imported
AGENT_MODULES: tuple[str, ...] = (
    "medrob_gym.baselines.tracking",
    "medrob_gym.baselines.correlation",
    "medrob_gym.baselines.teleop",
    "medrob_gym.baselines.pid",
    "medrob_gym.baselines.rl",
)


@dataclass(frozen=True)
class AgentSpec:
    """A registered agent: its name, what it is, and how to build one."""

    env_id: str
    name: str
    factory: Callable[..., Agent]
    description: str
    #: keyword arguments passed to ``factory``
    kwargs: dict[str, Any] = field(default_factory=dict)
    #: "classical", "rl" or "reference" (random, none)
    kind: str = "classical"
    #: the module that registered it (a built-in agent module, or a plugin)
    origin: str = ""

    def make(self) -> Agent:
        agent = self.factory(**self.kwargs)
        agent.name = self.name
        return agent


_REGISTRY: dict[str, dict[str, AgentSpec]] = {env_id: {} for env_id in ENV_IDS}
_loaded = False
_loading = False  # the built-in agent modules are being imported (by _load_all)


def register_agent(
    env_id: str,
    name: str,
    factory: Callable[..., Agent],
    description: str,
    *,
    kind: str = "classical",
    **kwargs: Any,
) -> None:
    """Register ``factory(**kwargs)`` as agent ``name`` on ``env_id``.

    ``name`` is a row of the leaderboard and part of file names: letters, digits and
    ``_ . + -``, starting with a letter or digit. A name already registered on ``env_id`` by
    another module (a built-in agent module, another plugin) is refused, whichever was
    imported first, even with the same factory class; the module that registered it,
    registering it again (a re-import), replaces its own entry.
    """
    _check_env(env_id, "env_id")
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise InvalidArgumentError(
            f"name: {name!r} is not an agent name; use letters, digits and _ . + - (starting "
            "with a letter or digit): it names a leaderboard row and its files"
        )
    # who registers, not what: a plugin may register a built-in class (RandomAgent) under a
    # name of its own, and must not take a built-in name by doing so
    caller = str(sys._getframe(1).f_globals.get("__name__", "?"))
    if not _loading and not caller.startswith("medrob_gym.baselines."):
        # a plugin's name is checked against the built-in agents, loaded first (not while a
        # built-in module registers its own: the others may import it half-initialised)
        _load_all()
    old = _REGISTRY[env_id].get(name)
    if old is not None and old.origin != caller:
        raise InvalidArgumentError(
            f"name: agent {name!r} is already registered on {env_id} ({old.description!r}, "
            f"by {old.origin}, {_origin(old.factory)}); register yours under another name"
        )
    spec = AgentSpec(env_id, name, factory, description, dict(kwargs), kind, caller)
    _REGISTRY[env_id][name] = spec


#: the agent names register_agent takes
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")


def _origin(factory: Callable[..., Agent]) -> str:
    """``module.qualname`` of a factory (the same after a re-import of its module)."""
    module = getattr(factory, "__module__", "?")
    return f"{module}.{getattr(factory, '__qualname__', repr(factory))}"


def _check_env(env_id: str, name: str) -> None:
    if env_id not in _REGISTRY:
        raise InvalidArgumentError(
            f"{name}: unknown environment {env_id!r}; known: {', '.join(ENV_IDS)}"
        )


def _load_all() -> None:
    global _loaded, _loading
    if _loaded or _loading:
        return
    _loading = True
    try:
        for mod in AGENT_MODULES:
            importlib.import_module(mod)
    finally:
        _loading = False
    _loaded = True


def agents_for(env_id: str) -> dict[str, AgentSpec]:
    """Every agent registered for ``env_id``, by name (``random`` always among them)."""
    _load_all()
    _check_env(env_id, "env")
    return dict(_REGISTRY[env_id])


def envs_of(name: str) -> list[str]:
    """The env ids an agent called ``name`` is registered for (empty: no such agent)."""
    _load_all()
    return [env_id for env_id, specs in _REGISTRY.items() if name in specs]


def make_agent(env_id: str, name: str) -> Agent:
    """Build the agent registered as ``name`` for ``env_id``."""
    specs = agents_for(env_id)
    if name not in specs:
        elsewhere = envs_of(name)
        where = f" (it is registered for {', '.join(elsewhere)} only)" if elsewhere else ""
        raise InvalidArgumentError(
            f"agent: no agent {name!r} for {env_id}{where}; available: {', '.join(sorted(specs))}"
        )
    return specs[name].make()


for _env_id in ENV_IDS:
    register_agent(_env_id, "random", RandomAgent, "uniformly random actions", kind="reference")
