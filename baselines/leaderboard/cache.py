"""The per-cell result cache that lets an interrupted leaderboard run resume.

Each finished cell is one JSON file ``<cache>/<key>.json``, written atomically (a run killed
with ``kill -9`` leaves either the whole file or none). The key hashes everything the result
depends on: the cell's definition (env, agent, dataset, seed, env kwargs, plugins), the package
version, and a fingerprint of the code and data that produce the numbers (the sources and data
files of ``medrob_gym`` and ``baselines``, the repository's ``agents/`` and ``configs/``, and
the plugin modules). Editing an env or an agent therefore invalidates its cells; editing the
report or the gate does not.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
from pathlib import Path
from typing import Any

from baselines.leaderboard.grid import Cell
from medrob_gym.io import atomic_write_json

__all__ = ["CellCache", "cell_key", "code_fingerprint"]

#: files (relative to the package roots' parent) that do not change any number
_NOT_IN_FINGERPRINT = (
    "baselines/leaderboard/backends.py",
    "baselines/leaderboard/cache.py",
    "baselines/leaderboard/gate.py",
    "baselines/leaderboard/report.py",
    "medrob_gym/commands",
    "medrob_gym/bench",
)


def _package_root(name: str) -> Path:
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:  # pragma: no cover - the packages are installed
        raise RuntimeError(f"cannot locate package {name}")
    return Path(spec.origin).parent


def _hash_tree(h: Any, root: Path, base: Path) -> None:
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(base).as_posix()
        if (
            not path.is_file()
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
    roots = [_package_root("medrob_gym"), _package_root("baselines")]
    base = roots[0].parent
    for root in roots:
        _hash_tree(h, root, root.parent)
    for extra in ("agents", "configs"):  # repository folders next to the packages
        if (base / extra).is_dir():
            _hash_tree(h, base / extra, base)
    return h.hexdigest()[:16]


@functools.cache
def _module_hash(module: str) -> str:
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None or not Path(spec.origin).is_file():
        return ""
    return hashlib.sha256(Path(spec.origin).read_bytes()).hexdigest()[:16]


def cell_key(cell: Cell) -> str:
    """The cache key of ``cell`` (hex)."""
    from medrob_gym import __version__

    payload = {
        "cell": cell.as_dict(),
        "version": __version__,
        "code": code_fingerprint(),
        "plugins": {m: _module_hash(m) for m in cell.imports},
    }
    blob = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


class CellCache:
    """Cell results on disk; ``folder=None`` disables caching (every get misses)."""

    def __init__(self, folder: str | Path | None) -> None:
        self.folder = None if folder is None else Path(folder)

    def path(self, cell: Cell) -> Path | None:
        return None if self.folder is None else self.folder / f"{cell_key(cell)}.json"

    def get(self, cell: Cell) -> dict[str, Any] | None:
        """The cached result of ``cell``, or None (missing, unreadable or for another cell)."""
        path = self.path(cell)
        if path is None or not path.is_file():
            return None
        try:
            result: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if result.get("cell") != cell.as_dict() or "error" in result:
            return None
        return result

    def prune(self, keep: set[str] | frozenset[str] = frozenset()) -> int:
        """Delete the cached results made by other code than this one (never read again).

        ``keep``: file stems to keep whatever their code. Returns the number of deleted files.
        """
        if self.folder is None or not self.folder.is_dir():
            return 0
        current, deleted = code_fingerprint(), 0
        for path in self.folder.glob("*.json"):
            if path.stem in keep:
                continue
            try:
                stale = json.loads(path.read_text(encoding="utf-8")).get("code") != current
            except (OSError, ValueError):
                stale = True
            if stale:
                path.unlink(missing_ok=True)
                deleted += 1
        return deleted

    def put(self, cell: Cell, result: dict[str, Any]) -> None:
        path = self.path(cell)
        if path is not None and "error" not in result:
            atomic_write_json(path, result, indent=0)
