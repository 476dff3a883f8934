"""What a leaderboard run computes: profiles and the grid of cells.

A *cell* is one episode: (env id, agent, dataset, seed) plus the keyword arguments given to
``gym.make``. A *row* of the leaderboard aggregates the cells that differ only in the seed.
A *profile* fixes, per environment, the seeds, the env kwargs (episode length, ...) and the
datasets, so that a profile's numbers mean the same on every machine:

- ``quick``: 10 test episodes per synthetic/randomised env; ``make leaderboard`` and the CI
  gate run it.
- ``full``: 50 test episodes per synthetic/randomised env.

The protocol (benchmark v1, :data:`PROFILE_ENVS`): every env is scored on its ``split="test"``
(:mod:`medrob_gym.signals.splits`; learned agents see only ``"train"``).
Synthetic and randomised envs play a fixed list of test episodes (seeds ``0..n-1`` of the test
stream), the same for every agent. Recorded datasets are scored on every test recording, whole
and once: episode ``k`` is ``reset(seed=k, options={"trace": k})`` with ``episode_s`` long
enough for the longest recording (:data:`WHOLE_TRACE_S`).

Datasets apply to the envs in ``DATASET_ENVS``: the synthetic generator,
the bundled ``extmarker`` recordings (their test sessions), or the trace files in a user's
``--data`` folder (given to the env as ``dataset=<path>``, every file whole, no split: your
folder is the test set; the row's ``dataset`` is the folder's name, :func:`user_dataset_label`:
a folder named like a built-in dataset, e.g. a copy ``./extmarker`` of the recordings, is
``"extmarker (folder)"``, never the built-in ``extmarker``).
"""

from __future__ import annotations

import hashlib
import importlib
import json
import traceback
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from medrob_gym.errors import DataError, DataWarning, InvalidArgumentError
from medrob_gym.signals.loaders import load_traces

__all__ = [
    "DATASET_ENVS",
    "PROFILES",
    "PROFILE_ENVS",
    "WHOLE_TRACE_S",
    "Cell",
    "EnvPlan",
    "Profile",
    "build_cells",
    "resolve_env_ids",
    "user_dataset_label",
]

#: environments that take a ``dataset`` kwarg ("synthetic", "extmarker" or a path); the
#: Correlation env needs internal/external pairs, which only its synthetic model provides
DATASET_ENVS: tuple[str, ...] = ("MedRob/Tracking-v0", "MedRob/Tracking-v1")

#: the ``episode_s`` of recorded datasets: the envs' longest episode (a day), so that an
#: episode is one whole recording (an episode ends with its trace)
WHOLE_TRACE_S = 86400.0


@dataclass(frozen=True)
class EnvPlan:
    """How a profile runs one environment."""

    env_id: str
    seeds: tuple[int, ...]
    #: keyword arguments for ``gym.make`` (besides ``dataset``)
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    #: dataset labels; empty for an env without a ``dataset`` kwarg
    datasets: tuple[str, ...] = ()
    #: recorded datasets play every trace whole, once (episode k: ``reset(seed=k,
    #: options={"trace": k})`` with ``episode_s=WHOLE_TRACE_S``), not ``seeds``; the env must
    #: take ``episode_s``, the ``trace`` option and have ``trace_names`` (as Tracking)
    whole_traces: bool = False


@dataclass(frozen=True)
class Profile:
    """A named set of :class:`EnvPlan` (the order is the order of the tables)."""

    name: str
    envs: tuple[EnvPlan, ...]

    def plan(self, env_id: str) -> EnvPlan:
        for plan in self.envs:
            if plan.env_id == env_id:
                return plan
        raise KeyError(env_id)


_BUILTIN_DATASETS = ("synthetic", "extmarker")
#: the env ids a built-in profile scores (the newest version of each task; older versions stay
#: registered and reproducible, but are not ranked)
PROFILE_ENVS: tuple[str, ...] = (
    "MedRob/Tracking-v1",  # causal measurements from recordings (v0 interpolated them)
    "MedRob/Correlation-v0",
    "MedRob/Teleop-v1",  # a tremor term in the reward (v0: tracking only)
    "MedRob/PIDTuning-v0",
)
#: the split every built-in profile scores
TEST_SPLIT = "test"


def _profile(name: str, episodes: int) -> Profile:
    return Profile(
        name,
        tuple(
            EnvPlan(
                env_id,
                tuple(range(episodes)),
                {"split": TEST_SPLIT},
                _BUILTIN_DATASETS if env_id in DATASET_ENVS else (),
                whole_traces=env_id in DATASET_ENVS,
            )
            for env_id in PROFILE_ENVS
        ),
    )


#: the built-in profiles (plugins may add more): test episodes per synthetic/randomised env
PROFILES: dict[str, Profile] = {
    "quick": _profile("quick", 10),
    "full": _profile("full", 50),
}


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


@dataclass(frozen=True)
class Cell:
    """One episode of the grid."""

    env_id: str
    agent: str
    #: dataset label ("synthetic", "extmarker", a --data folder's name) or None
    dataset: str | None
    seed: int
    #: canonical JSON of the ``gym.make`` kwargs (dataset path included)
    env_kwargs_json: str = "{}"
    #: modules imported before the env and agent are made (plugins registering agents)
    imports: tuple[str, ...] = ()
    #: hash of a --data folder's files ("" for built-in datasets)
    data_hash: str = ""
    #: canonical JSON of the ``env.reset`` options ("" for none), e.g. ``{"trace":3}``
    options_json: str = ""

    @property
    def env_kwargs(self) -> dict[str, Any]:
        kwargs: dict[str, Any] = json.loads(self.env_kwargs_json)
        return kwargs

    @property
    def options(self) -> dict[str, Any] | None:
        """The reset options of the episode (None: none)."""
        if not self.options_json:
            return None
        options: dict[str, Any] = json.loads(self.options_json)
        return options

    @property
    def row_key(self) -> tuple[str, str, str | None]:
        return (self.env_id, self.agent, self.dataset)

    def as_dict(self) -> dict[str, Any]:
        return {
            "env": self.env_id,
            "agent": self.agent,
            "dataset": self.dataset,
            "seed": self.seed,
            "env_kwargs": self.env_kwargs,
            "imports": list(self.imports),
            "data_hash": self.data_hash,
            "options": self.options,
        }

    def label(self) -> str:
        ds = f" [{self.dataset}]" if self.dataset else ""
        trace = f" trace {self.options['trace']}" if self.options else ""
        return f"{self.env_id} {self.agent}{ds} seed {self.seed}{trace}"


def _registered_id(name: str) -> str | None:
    """The registered gym id ``name`` stands for (``Tracking-v0``: ``MedRob/Tracking-v0``)."""
    import medrob_gym  # noqa: F401  (registers the envs)
    from medrob_gym.envs import registered_id

    return registered_id(name)


def resolve_env_ids(profile: Profile, envs: Sequence[str] | None) -> list[str]:
    """The profile's env ids selected by ``envs`` (``Tracking-v0`` or ``MedRob/Tracking-v0``)."""
    known = [p.env_id for p in profile.envs]
    if not envs:
        return known
    short = {k.split("/", 1)[-1]: k for k in known}
    chosen: list[str] = []
    for name in envs:
        env_id = name if name in known else short.get(name)
        if env_id is None:
            registered = _registered_id(name)
            if registered is not None:
                raise InvalidArgumentError(
                    f"--envs: {registered} is registered, but profile {profile.name!r} does "
                    f"not score it; available: {', '.join(known)}"
                )
            raise InvalidArgumentError(
                f"--envs: unknown environment {name!r}; available: {', '.join(known)}"
            )
        if env_id not in chosen:
            chosen.append(env_id)
    return [k for k in known if k in chosen]


#: what a run writes into its ``--out`` folder (report.write_outputs, with the web page, the cache)
_OUTPUTS = ("cache", "plots", "replays", "leaderboard.json", "leaderboard.md", "index.html")


def _hash_folder(folder: Path, out: Path | None = None) -> str:
    """A hash of the files under ``folder`` (names and contents), without the run's outputs.

    ``out`` (the run's ``--out``) may lie inside the data folder: its files are not data (else
    every run would change the hash, recompute every cell and grow the cache). An ``out`` that
    *is* the data folder leaves out only what a run writes there (:data:`_OUTPUTS`).
    """
    skip: tuple[Path, ...] = ()
    if out is not None:
        out = out.expanduser().resolve()
        if out == folder:
            skip = tuple(out / name for name in _OUTPUTS)
        elif out.is_relative_to(folder):
            skip = (out,)
    h = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        if any(path == s or path.is_relative_to(s) for s in skip):
            continue
        name = path.relative_to(folder).as_posix().encode()
        data = path.read_bytes()
        # lengths first: ("a", b"bc") and ("ab", b"c") must not hash the same
        h.update(b"%d:%d:" % (len(name), len(data)) + name + data)
    return h.hexdigest()[:16]


#: what a --data folder named like a built-in dataset is called (``./extmarker``, a copy of
#: the recordings, is not the built-in ``extmarker``: its rows, cache keys and gate rows differ)
USER_FOLDER_SUFFIX = " (folder)"


def user_dataset_label(folder: str | Path, builtin: Iterable[str] = _BUILTIN_DATASETS) -> str:
    """The ``dataset`` of the rows of a ``--data`` folder: its name, or for a folder named like
    a ``builtin`` dataset (``synthetic``, ``extmarker``, a plugin profile's) the name plus
    :data:`USER_FOLDER_SUFFIX`, so that the built-in dataset and the folder are never one row.

    >>> user_dataset_label("/data/my_traces"), user_dataset_label("./extmarker")
    ('my_traces', 'extmarker (folder)')
    """
    name = Path(folder).expanduser().resolve().name
    return name + USER_FOLDER_SUFFIX if name in set(builtin) else name


def _user_datasets(
    data: Sequence[str | Path],
    out: str | Path | None = None,
    builtin: Iterable[str] = _BUILTIN_DATASETS,
) -> list[tuple[str, str, str]]:
    """(label, path, hash) of each --data folder, checked (``out``: see :func:`_hash_folder`;
    ``builtin``: the dataset names a folder's label must differ from)."""
    out_path = None if out is None else Path(out)
    result: list[tuple[str, str, str]] = []
    labels: set[str] = set()
    for entry in data:
        folder = Path(entry).expanduser().resolve()
        if not folder.is_dir():
            raise InvalidArgumentError(
                f"--data: {entry} is not a folder; give a folder of trace files "
                "(ExtMarker .csv or time,x[,y,z] .csv)"
            )
        if not any(p.is_file() for p in folder.rglob("*")):
            raise InvalidArgumentError(f"--data: folder {entry} holds no files")
        label = user_dataset_label(folder, builtin)
        if label in labels:
            raise InvalidArgumentError(
                f"--data: two of the folders given would both be called {label!r} (the "
                f"second: {entry}); rename one of them"
            )
        labels.add(label)
        # what is wrong with the files (a DataWarning per file: its repairs, a unit that looks
        # wrong) is told once, here, not again by every cell's env. A file that cannot be read is left to the env (a
        # plugin's env may take other files than traces) and fails its cells as before.
        try:
            load_traces(folder)
        except DataError:
            pass
        result.append((label, str(folder), _hash_folder(folder, out_path)))
    return result


def import_plugins(imports: Iterable[str]) -> None:
    """Import plugin modules (they register agents).

    A module that is not on the path, or that fails to import (a SyntaxError, an ImportError of
    its own, any exception it raises), is a user error (InvalidArgumentError): one line naming
    the module, where it failed (``file:line``; a SyntaxError's line text) and why.
    """
    for mod in imports:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            # the module itself (or its package) is missing, not a module it imports
            if exc.name is not None and (mod == exc.name or mod.startswith(exc.name + ".")):
                raise InvalidArgumentError(
                    f"--import: no module {mod!r} on the Python path (PYTHONPATH)"
                ) from exc
            raise _import_failed(mod, exc) from exc
        except Exception as exc:
            raise _import_failed(mod, exc) from exc


#: modules whose frames never hold the line that broke a plugin's import (the import machinery,
#: medrob_gym's own functions a plugin calls, e.g. register_agent raising on a taken name)
_NOT_THE_PLUGIN = ("importlib", "_frozen_importlib", "medrob_gym")


def _import_failed(mod: str, exc: Exception) -> InvalidArgumentError:
    """The one-line error for plugin ``mod`` whose import raised ``exc``."""
    frames = [
        (frame.f_code.co_filename, line, str(frame.f_globals.get("__name__", "")))
        for frame, line in traceback.walk_tb(exc.__traceback__)
    ]
    # the plugin's own file: the frame running its module code (none for its own SyntaxError)
    origin = next((f for f, _, name in frames if name == mod), None)
    if isinstance(exc, SyntaxError):  # its file, line and text (no frame of the broken file)
        where = f"{exc.filename or '?'}:{exc.lineno or '?'}"
        text = (exc.text or "").strip()
        what = f"{type(exc).__name__}: {exc.msg}" + (f": {text}" if text else "")
    else:
        # the deepest frame of code outside medrob_gym and the import machinery: the plugin's
        # line (or the line of a library it imports) that raised
        mine = [
            (f, line)
            for f, line, name in frames
            if not f.startswith("<frozen") and name.split(".")[0] not in _NOT_THE_PLUGIN
        ]
        file, line = (mine or [(f, line) for f, line, _ in frames] or [("?", 0)])[-1]
        where = f"{file}:{line}"
        message = (str(exc).strip().splitlines() or [""])[0]
        what = f"{type(exc).__name__}: {message}" if message else type(exc).__name__
    named = f" ({origin})" if origin is not None and not where.startswith(f"{origin}:") else ""
    return InvalidArgumentError(
        f"--import: cannot import {mod!r}{named}: {where}: {what} "
        f"(python -c 'import {mod}' shows the whole traceback)"
    )


def _trace_names(env_id: str, kwargs: Mapping[str, Any]) -> tuple[str, ...]:
    """The traces of an env made with ``kwargs`` (the episodes of a recorded dataset)."""
    import warnings

    import gymnasium as gym

    import medrob_gym  # noqa: F401  (registers the envs)

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", ".*is out of date", DeprecationWarning)
        warnings.filterwarnings("ignore", category=DataWarning)  # told by _user_datasets
        env = gym.make(env_id, **kwargs)
    try:
        names: tuple[str, ...] = env.unwrapped.trace_names  # type: ignore[attr-defined]
    finally:
        env.close()
    return names


def _unknown_agents(
    names: Sequence[str], available: Mapping[str, Sequence[str]], profile: Profile
) -> InvalidArgumentError:
    """The error for ``--agents`` names not registered for any of the chosen envs
    (``available``: their agents): an unknown name, or one registered for other envs only."""
    from medrob_gym.baselines.registry import envs_of

    names = list(dict.fromkeys(names))  # each name once
    nowhere = [a for a in names if not envs_of(a)]
    problems = [f"unknown agent(s) {', '.join(map(repr, nowhere))}"] if nowhere else []
    scored = {plan.env_id for plan in profile.envs}
    chosen = ", ".join(available)
    for name in names:
        others = envs_of(name)
        if not others:
            continue
        runnable = [e for e in others if e in scored]
        fix = (
            f"run it with --envs {' '.join(runnable)}"
            if runnable
            else f"profile {profile.name!r} does not score {', '.join(others)}: register it "
            f"for {chosen if len(available) == 1 else 'one of those'}"
        )
        problems.append(
            f"agent {name!r} exists but is registered for {', '.join(others)} only, not for "
            f"{chosen} ({fix})"
        )
    per_env = "; ".join(f"{e}: {', '.join(n)}" for e, n in available.items())
    return InvalidArgumentError(f"--agents: {'; '.join(problems)}; available: {per_env}")


def build_cells(
    profile: Profile,
    *,
    envs: Sequence[str] | None = None,
    agents: Sequence[str] | None = None,
    data: Sequence[str | Path] | None = None,
    imports: Sequence[str] = (),
    out: str | Path | None = None,
) -> list[Cell]:
    """Every cell of ``profile`` restricted to ``envs`` and ``agents``, in a fixed order.

    ``out``: the run's output folder, left out of the hash of a ``data`` folder holding it.
    """
    from medrob_gym.baselines.registry import agents_for

    import_plugins(imports)
    env_ids = resolve_env_ids(profile, envs)
    available = {env_id: sorted(agents_for(env_id)) for env_id in env_ids}
    if agents:
        every = {a for names in available.values() for a in names}
        unknown = [a for a in agents if a not in every]
        if unknown:
            raise _unknown_agents(unknown, available, profile)
    builtin = {*_BUILTIN_DATASETS, *(d for plan in profile.envs for d in plan.datasets)}
    user = _user_datasets(data, out, builtin) if data else None
    cells: list[Cell] = []
    for env_id in env_ids:
        plan = profile.plan(env_id)
        names = [a for a in available[env_id] if not agents or a in agents]
        datasets: list[tuple[str | None, Any, str]]
        if not plan.datasets:
            datasets = [(None, None, "")]
        elif user is not None:
            datasets = list(user)
        else:
            datasets = [(d, d, "") for d in plan.datasets]
        for label, value, data_hash in datasets:
            kwargs = dict(plan.env_kwargs)
            episodes: list[tuple[int, str]] = [(s, "") for s in plan.seeds]
            if label is not None:
                kwargs["dataset"] = value
                if data_hash:  # a user's folder: its own traces, no split
                    kwargs.pop("split", None)
                if plan.whole_traces and (data_hash or label != "synthetic"):
                    kwargs["episode_s"] = WHOLE_TRACE_S
                    n = len(_trace_names(env_id, kwargs))
                    episodes = [(k, _canonical({"trace": k})) for k in range(n)]
            kwargs_json = _canonical(kwargs)
            for name in names:
                for seed, options in episodes:
                    cells.append(
                        Cell(
                            env_id,
                            name,
                            label,
                            seed,
                            kwargs_json,
                            tuple(imports),
                            data_hash,
                            options,
                        )
                    )
    if not cells:
        raise InvalidArgumentError("--agents: no selected agent is registered for the chosen envs")
    return cells
