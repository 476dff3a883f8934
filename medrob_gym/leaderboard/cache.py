"""The per-cell result cache that lets an interrupted leaderboard run resume.

Each finished cell is one JSON file ``<cache>/<key>.json``, written atomically (a run killed
with ``kill -9`` leaves either the whole file or none, plus at most a temporary file, which the
next run deletes). The key hashes everything the result depends on: the cell's definition (env,
agent, dataset, seed, env kwargs, plugins), the package version, and a fingerprint of the code
and data that produce the numbers (the sources and data files of ``medrob_gym`` with its
``baselines`` (the trained agents included) and ``configs``, and the plugin modules). Editing an
env or an agent therefore invalidates its cells; editing the report or the gate does not.

A cache entry is never trusted blindly. It carries a checksum (SHA-256) over its content and its
key, and it is schema-checked when read: finite numbers of the right types, as many rewards as
steps, made for this very cell. An entry that fails (edited by hand, truncated, valid JSON of
the wrong shape, copied to another key's name) is deleted and its cell recomputed, with a
:class:`CacheWarning`. The checksum detects corruption and edits, not a forger: anyone can
recompute it.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.util
import json
import math
import os
import sys
import time
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.io import atomic_write_json
from medrob_gym.leaderboard.grid import Cell

__all__ = [
    "CACHE_FORMAT",
    "CacheWarning",
    "CellCache",
    "cell_key",
    "check_result",
    "code_fingerprint",
]

#: the layout of an entry (part of the key: an entry of another layout is never read)
CACHE_FORMAT = 2

#: the packages whose files determine the numbers (``medrob_gym.baselines`` and
#: ``medrob_gym.configs`` live in the repository's ``baselines/`` and ``configs/`` folders)
_PACKAGES = ("medrob_gym", "medrob_gym.baselines", "medrob_gym.configs")
#: files (as package paths, ``medrob_gym/...``) that do not change any number
_NOT_IN_FINGERPRINT = (
    "medrob_gym/leaderboard/backends.py",
    "medrob_gym/leaderboard/cache.py",
    "medrob_gym/leaderboard/gate.py",
    "medrob_gym/leaderboard/report.py",
    "medrob_gym/leaderboard/expected.json",
    "medrob_gym/commands",
    "medrob_gym/bench",
)
#: what a temporary file of an interrupted write looks like (medrob_gym.io.atomic_path)
_TEMP_GLOB = ".*.json.*.tmp"
#: without file locks (Windows), only temporary files older than this are deleted, in s
_TEMP_MAX_AGE_S = 3600.0


class CacheWarning(UserWarning):
    """A cache entry could not be used (edited, truncated, of the wrong shape): recomputed."""


def _package_root(name: str) -> Path:
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:  # pragma: no cover - the packages are installed
        raise RuntimeError(f"cannot locate package {name}")
    return Path(spec.origin).parent


def _hash_tree(h: Any, root: Path, prefix: str, skip: tuple[Path, ...]) -> None:
    for path in sorted(root.rglob("*")):
        rel = f"{prefix}/{path.relative_to(root).as_posix()}"
        if (
            not path.is_file()
            or any(path.is_relative_to(s) for s in skip)
            or "__pycache__" in path.parts
            or path.suffix in (".pyc", ".pyo")
            or any(rel == x or rel.startswith(x + "/") for x in _NOT_IN_FINGERPRINT)
        ):
            continue
        h.update(rel.encode())
        h.update(b"\0")
        h.update(path.read_bytes())


@functools.cache
def code_fingerprint() -> str:
    """A hash of the code and data files that determine a cell's numbers."""
    h = hashlib.sha256()
    roots = {name: _package_root(name) for name in _PACKAGES}
    for name, root in roots.items():
        # files are named by their package path, so a checkout and a wheel hash the same; a
        # subpackage inside the installed medrob_gym/ folder is hashed once, under its own name
        inner = tuple(r for n, r in roots.items() if n.startswith(name + "."))
        _hash_tree(h, root, name.replace(".", "/"), inner)
    return h.hexdigest()[:16]


@functools.cache
def _module_hash(module: str) -> str:
    """A plugin's fingerprint: its module file, or for a package every file in its folder
    (its other modules, an agent file it ships; ``__pycache__`` left out). Files it reads from
    elsewhere are not seen: ``--no-cache`` recomputes those cells."""
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None or not Path(spec.origin).is_file():
        return ""
    h = hashlib.sha256()
    if spec.submodule_search_locations:  # a package: its whole folder
        for folder in map(Path, spec.submodule_search_locations):
            for f in sorted(folder.rglob("*")):
                if f.is_file() and "__pycache__" not in f.parts:
                    h.update(str(f.relative_to(folder)).encode() + b"\0" + f.read_bytes())
    else:
        h.update(Path(spec.origin).read_bytes())
    return h.hexdigest()[:16]


def _canonical(obj: Any) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def cell_key(cell: Cell) -> str:
    """The cache key of ``cell`` (hex)."""
    from medrob_gym import __version__

    payload = {
        "cell": cell.as_dict(),
        "format": CACHE_FORMAT,
        "version": __version__,
        "code": code_fingerprint(),
        "plugins": {m: _module_hash(m) for m in cell.imports},
    }
    return hashlib.sha256(_canonical(payload)).hexdigest()[:24]


# -- the schema of a result ------------------------------------------------------------------


def _finite(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _count(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x >= 1


def _metric_values(x: Any) -> bool:
    return isinstance(x, dict) and all(
        isinstance(k, str) and (v is None or _finite(v)) for k, v in x.items()
    )


#: field -> (what it must be, check) of a result of :func:`~medrob_gym.leaderboard.runner.run_cell`
_RESULT_FIELDS: dict[str, tuple[str, Any]] = {
    "cell": ("the cell's definition", lambda x: isinstance(x, dict)),
    "return": ("a finite number", _finite),
    "steps": ("an int >= 1", _count),
    "metrics": ("a mapping of finite numbers or null", _metric_values),
    "act_s": ("a finite number >= 0", lambda x: _finite(x) and x >= 0),
    "wall_s": ("a finite number >= 0", lambda x: _finite(x) and x >= 0),
    "rewards": ("a list of finite numbers", lambda x: isinstance(x, list) and all(map(_finite, x))),
    "code": ("a code fingerprint (str)", lambda x: isinstance(x, str)),
}


def check_result(result: Any, cell: Cell) -> str | None:
    """What is wrong with ``result`` as the result of ``cell`` (None: nothing)."""
    if not isinstance(result, dict):
        return f"not a JSON object but {type(result).__name__}"
    missing = sorted(set(_RESULT_FIELDS) - set(result))
    unknown = sorted(set(result) - set(_RESULT_FIELDS))
    if missing or unknown:
        return f"missing fields {missing}, unknown fields {unknown}"
    for name, (what, ok) in _RESULT_FIELDS.items():
        if not ok(result[name]):
            return f"{name!r} must be {what}, got {result[name]!r:.60}"
    if result["cell"] != cell.as_dict():
        return "made for another cell"
    if len(result["rewards"]) != result["steps"]:
        return f"{len(result['rewards'])} rewards for {result['steps']} steps"
    return None


def _checksum(entry: Mapping[str, Any]) -> str:
    return hashlib.sha256(
        _canonical({k: v for k, v in entry.items() if k != "checksum"})
    ).hexdigest()


class CellCache:
    """Cell results on disk; ``folder=None`` disables caching (every get misses)."""

    def __init__(self, folder: str | Path | None) -> None:
        self.folder = None if folder is None else Path(folder)

    def path(self, cell: Cell) -> Path | None:
        return None if self.folder is None else self.folder / f"{cell_key(cell)}.json"

    def _problem(self, path: Path, cell: Cell) -> tuple[str | None, dict[str, Any]]:
        """(what is wrong with the entry in ``path``, the result it holds)."""
        try:
            entry = json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            return f"unreadable or not JSON, truncated? ({exc})", {}
        if not isinstance(entry, dict):
            return f"not a JSON object but {type(entry).__name__}", {}
        try:
            intact = entry.get("checksum") == _checksum(entry)
        except (TypeError, ValueError):  # an unhashable key, NaN: not written by us
            intact = False
        if entry.get("format") != CACHE_FORMAT or entry.get("key") != path.stem:
            return f"not a format-{CACHE_FORMAT} entry for key {path.stem}", {}
        if not intact:
            return "checksum mismatch: edited or corrupted", {}
        result = {k: v for k, v in entry.items() if k not in ("format", "key", "checksum")}
        return check_result(result, cell), result

    def get(self, cell: Cell) -> dict[str, Any] | None:
        """The cached result of ``cell``, or None (missing, or unusable: then deleted)."""
        path = self.path(cell)
        if path is None or not path.is_file():
            return None
        problem, result = self._problem(path, cell)
        if problem is None:
            return result
        warnings.warn(
            f"{path}: cache entry of {cell.label()} not used: {problem}; recomputing the cell",
            CacheWarning,
            stacklevel=2,
        )
        with contextlib.suppress(OSError):
            path.unlink()
        return None

    def put(self, cell: Cell, result: dict[str, Any]) -> None:
        """Store ``result`` (a valid :func:`check_result` result) with its key and checksum."""
        path = self.path(cell)
        if path is None or "error" in result:
            return
        problem = check_result(result, cell)
        if problem is not None:
            raise ValueError(f"{cell.label()}: not caching an invalid result ({problem})")
        entry = {**result, "format": CACHE_FORMAT, "key": path.stem}
        entry["checksum"] = _checksum(entry)
        atomic_write_json(path, entry, indent=0)

    def prune(self, keep: set[str] | frozenset[str] = frozenset()) -> int:
        """Delete the entries that no run of this code would read (other code, other format,
        broken). ``keep``: file stems to keep whatever they hold. Returns the number deleted.
        """
        if self.folder is None or not self.folder.is_dir():
            return 0
        current, deleted = code_fingerprint(), 0
        for path in self.folder.glob("*.json"):
            if path.stem in keep:
                continue
            try:
                entry = json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)
                stale = not (
                    isinstance(entry, dict)
                    and entry.get("code") == current
                    and entry.get("format") == CACHE_FORMAT
                    and entry.get("checksum") == _checksum(entry)
                )
            except (OSError, UnicodeDecodeError, ValueError, TypeError):
                stale = True
            if stale:
                path.unlink(missing_ok=True)
                deleted += 1
        return deleted

    @contextlib.contextmanager
    def session(self) -> Iterator[None]:
        """Use the cache for one run: delete the temporary files of killed writes first.

        Every run holds a shared lock on ``<cache>/.lock`` while it runs; the temporary files
        are deleted only when no other run holds it (they could be that run's writes in
        flight). The lock goes with the process, even with ``kill -9``.
        """
        if self.folder is None:
            yield
            return
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.folder / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise InvalidArgumentError(
                f"--out: cannot use {self.folder} as the cache folder ({exc.strerror}); "
                "choose another --out"
            ) from exc
        try:
            if sys.platform == "win32":  # pragma: no cover - no flock
                self._delete_temp_files(min_age_s=_TEMP_MAX_AGE_S)
            else:
                import fcntl

                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    pass  # another run uses this cache: its temporary files may be live
                else:
                    self._delete_temp_files(min_age_s=0.0)
                fcntl.flock(fd, fcntl.LOCK_SH)
            yield
        finally:
            os.close(fd)

    def _delete_temp_files(self, min_age_s: float) -> int:
        assert self.folder is not None
        deleted = 0
        for path in self.folder.glob(_TEMP_GLOB):
            with contextlib.suppress(OSError):
                if time.time() - path.stat().st_mtime >= min_age_s:
                    path.unlink()
                    deleted += 1
        return deleted


def _no_constant(name: str) -> Any:
    """``json.loads`` hook: NaN and ±Infinity are not JSON (and never written by us)."""
    raise ValueError(f"{name} is not a JSON number")
