"""The leaderboard cache is never trusted blindly: checksums, schema, temp files, --data hashes.

Runs the tiny plugin grid of ``test_leaderboard`` (its env, agents and profiles).
"""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import test_leaderboard as lbt
from medrob_gym.baselines import registry
from medrob_gym.baselines.agent import Agent

from medrob_gym.leaderboard import PROFILES, run_leaderboard
from medrob_gym.leaderboard import backends as backends_mod
from medrob_gym.leaderboard.backends import run_cells
from medrob_gym.leaderboard.cache import CacheWarning, CellCache, cell_key, check_result
from medrob_gym.leaderboard.grid import Cell, _hash_folder, build_cells
from medrob_gym.leaderboard.report import strip_timing
from medrob_gym.leaderboard.runner import run_cell

NAN_ENV = "LBTest/NaN-v0"


class NanAgent(Agent):
    """Predicts NaN: the env's reward, and so the cell's return, is NaN."""

    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        return np.array([np.nan])


if NAN_ENV not in gym.registry:
    gym.register(NAN_ENV, entry_point="test_leaderboard:WalkEnv")
registry._REGISTRY.setdefault(NAN_ENV, {})
registry.register_agent(NAN_ENV, "nan", NanAgent, "predicts NaN")


def _run(out: Path, **kw: Any) -> Any:
    kw.setdefault("agents", ["hold"])
    kw.setdefault("workers", 1)
    kw.setdefault("progress", False)
    kw.setdefault("imports", ["test_leaderboard"])
    kw.setdefault("plots", False)
    kw.setdefault("envs", [lbt.PLAIN])
    return run_leaderboard("lbtest", out=out, **kw)


@pytest.fixture
def computed(monkeypatch: pytest.MonkeyPatch) -> list[Cell]:
    """The cells the next runs compute (not load from the cache), in order."""
    calls: list[Cell] = []
    real = backends_mod.run_cell_safe

    def counting(cell: Cell) -> dict[str, Any]:
        calls.append(cell)
        return real(cell)

    monkeypatch.setattr(backends_mod, "run_cell_safe", counting)
    return calls


def _entry(path: Path) -> dict[str, Any]:
    entry: dict[str, Any] = json.loads(path.read_text())
    return entry


# -- every entry carries a checksum and is schema-checked ------------------------------------


def test_an_entry_carries_its_key_format_and_a_checksum(tmp_path: Path) -> None:
    lb = _run(tmp_path)
    cell = lb.cells[0]
    path = CellCache(tmp_path / "cache").path(cell)
    assert path is not None
    entry = _entry(path)
    assert entry["key"] == cell_key(cell) == path.stem and entry["format"] == 2
    assert len(entry["checksum"]) == 64
    assert (
        check_result({k: entry[k] for k in entry if k not in ("key", "format", "checksum")}, cell)
        is None
    )


def _edit_return(path: Path) -> None:
    entry = _entry(path)
    entry["return"] = 12345.0
    path.write_text(json.dumps(entry))


def _wrong_shape(path: Path) -> None:
    path.write_text("[]")


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _only_the_cell(path: Path) -> None:
    path.write_text(json.dumps({"cell": _entry(path)["cell"]}))


def _nan_return(path: Path) -> None:
    path.write_text(path.read_text().replace('"return":', '"return":NaN,"was":', 1))


def _not_utf8(path: Path) -> None:
    path.write_bytes(b"\xff\xfe" + path.read_bytes())


@pytest.mark.parametrize(
    ("damage", "reason"),
    [
        (_edit_return, "checksum mismatch"),  # a hand-edited score was used as is
        (_wrong_shape, "not a JSON object but list"),  # crashed: list has no .get
        (_truncate, "not JSON"),
        (_only_the_cell, "not a format-2 entry"),  # crashed later: KeyError 'return'
        (_nan_return, "NaN is not a JSON number"),
        (_not_utf8, "unreadable or not JSON"),  # crashed: UnicodeDecodeError
    ],
)
def test_a_bad_entry_is_recomputed_with_a_warning_never_used(
    tmp_path: Path, computed: list[Cell], damage: Any, reason: str
) -> None:
    first = _run(tmp_path)
    victim = first.cells[1]
    path = CellCache(tmp_path / "cache").path(victim)
    assert path is not None
    damage(path)
    computed.clear()
    with pytest.warns(CacheWarning, match=rf"{victim.label()} not used: .*{reason}.*recomputing"):
        again = _run(tmp_path)
    assert computed == [victim]  # only the bad one
    assert strip_timing(again.document["rows"]) == strip_timing(first.document["rows"])
    assert CellCache(tmp_path / "cache").get(victim) is not None  # rewritten, valid


def test_an_entry_copied_to_another_cells_name_is_not_used(
    tmp_path: Path, computed: list[Cell]
) -> None:
    """A valid entry under the wrong key (its checksum covers its key) must not score a cell."""
    first = _run(tmp_path)
    cache = CellCache(tmp_path / "cache")
    a, b = (cache.path(c) for c in first.cells[:2])
    assert a is not None and b is not None
    b.write_bytes(a.read_bytes())
    computed.clear()
    with pytest.warns(CacheWarning, match=f"not a format-2 entry for key {b.stem}"):
        again = _run(tmp_path)
    assert computed == [first.cells[1]]
    assert strip_timing(again.document["rows"]) == strip_timing(first.document["rows"])


def test_a_checksum_valid_entry_of_the_wrong_shape_is_not_used(tmp_path: Path) -> None:
    """The schema is checked after the checksum: a re-signed bad entry is still rejected."""
    from medrob_gym.leaderboard.cache import _checksum

    first = _run(tmp_path)
    cache = CellCache(tmp_path / "cache")
    cell = first.cells[0]
    path = cache.path(cell)
    assert path is not None
    entry = _entry(path)
    entry["rewards"] = entry["rewards"][:-1]  # one reward short of "steps"
    entry["checksum"] = _checksum(entry)
    path.write_text(json.dumps(entry))
    with pytest.warns(CacheWarning, match=r"19 rewards for 20 steps"):
        assert cache.get(cell) is None
    assert not path.exists()


def test_a_nan_result_is_a_failed_cell_not_a_crash_or_a_cache_entry(tmp_path: Path) -> None:
    """Caught: a NaN return crashed the run when it was written (allow_nan=False)."""
    cells = [Cell(NAN_ENV, "nan", None, 0, '{"steps": 5}', ("test_leaderboard_cache",))]
    results, errors = run_cells(cells, workers=1, cache=CellCache(tmp_path), progress=False)
    assert results == {}
    assert "invalid result ('return' must be a finite number, got nan)" in errors[cells[0]]
    assert not list(tmp_path.glob("*.json"))


def test_prune_deletes_foreign_files_of_any_shape(tmp_path: Path) -> None:
    """Caught: a foreign ``[]`` in the cache folder crashed the pruning (list has no .get)."""
    _run(tmp_path)
    cache_dir = tmp_path / "cache"
    (cache_dir / "foreign.json").write_text("[]")
    (cache_dir / "older.json").write_text('{"code": "older code"}')
    _run(tmp_path)
    assert not (cache_dir / "foreign.json").exists() and not (cache_dir / "older.json").exists()


def test_check_result_names_the_first_problem() -> None:
    cell = build_cells(PROFILES["lbtest"], envs=[lbt.PLAIN], agents=["hold"])[0]
    good = run_cell(cell)
    assert check_result(good, cell) is None
    for change, problem in [
        ({"steps": 0}, "'steps' must be an int >= 1"),
        ({"steps": True}, "'steps' must be an int >= 1"),
        ({"return": float("inf")}, "'return' must be a finite number"),
        ({"act_s": -1.0}, "'act_s' must be a finite number >= 0"),
        ({"metrics": {"rmse_mm": "x"}}, "'metrics' must be a mapping"),
        ({"rewards": [1.0]}, "1 rewards for 20 steps"),
        ({"cell": {**cell.as_dict(), "seed": 99}}, "made for another cell"),
        ({"error": "x"}, "unknown fields ['error']"),
    ]:
        assert problem in str(check_result({**good, **change}, cell)), change


# -- temporary files of a killed write --------------------------------------------------------


def test_temp_files_of_a_killed_write_are_deleted_by_the_next_run(tmp_path: Path) -> None:
    _run(tmp_path)
    cache_dir = tmp_path / "cache"
    key = next(cache_dir.glob("*.json")).name
    temp = cache_dir / f".{key}.k1ll3d.tmp"  # what medrob_gym.io.atomic_path leaves on kill -9
    temp.write_text('{"cell": ')
    _run(tmp_path)
    assert not temp.exists()
    assert {p.name for p in cache_dir.iterdir() if p.name.startswith(".")} == {".lock"}


def test_temp_files_are_kept_while_another_run_uses_the_cache(tmp_path: Path) -> None:
    """They may be that run's writes in flight: deleting one would crash its rename."""
    _run(tmp_path)
    cache_dir = tmp_path / "cache"
    temp = cache_dir / ".abc.json.inflight.tmp"
    temp.write_text("{")
    fd = os.open(cache_dir / ".lock", os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH)  # "another run" (a separate open file description)
        _run(tmp_path)
        assert temp.exists()
    finally:
        os.close(fd)
    _run(tmp_path)
    assert not temp.exists()


# -- --out inside a --data folder -------------------------------------------------------------


@pytest.mark.parametrize("inside", [True, False])
def test_out_inside_the_data_folder_is_not_part_of_its_hash(
    tmp_path: Path, computed: list[Cell], inside: bool
) -> None:
    """Caught: the run's own outputs changed the data hash: every run recomputed every cell
    and the cache grew by one set of entries per run."""
    data = tmp_path / "traces"
    data.mkdir()
    (data / "a.csv").write_text("time,x\n0,1\n")
    out = data / "results" if inside else data
    kw: dict[str, Any] = {"envs": [lbt.WALK], "data": [data]}
    first = _run(out, **kw)
    n = len(first.cells)
    assert len(computed) == n
    second = _run(out, **kw)
    third = _run(out, **kw)
    assert len(computed) == n  # nothing recomputed
    assert len(list((out / "cache").glob("*.json"))) == n
    assert strip_timing(third.document["rows"]) == strip_timing(second.document["rows"])
    (data / "b.csv").write_text("time,x\n0,2\n")  # new data: new cells
    _run(out, **kw)
    assert len(computed) == 2 * n


def test_data_hash_separates_names_from_contents(tmp_path: Path) -> None:
    """Caught: name and bytes were hashed back to back, so ("a", "bc") == ("ab", "c")."""
    one, two = tmp_path / "one", tmp_path / "two"
    one.mkdir()
    two.mkdir()
    (one / "a").write_text("bc")
    (two / "ab").write_text("c")
    assert _hash_folder(one) != _hash_folder(two)
    (two / "ab").unlink()
    (two / "a").write_text("bc")
    assert _hash_folder(one) == _hash_folder(two)


def test_the_replays_of_a_run_into_its_data_folder_are_not_data(tmp_path: Path) -> None:
    """Caught: ``--out`` = the ``--data`` folder hashed the run's replays/ as data (every run
    with the web page changed the hash and recomputed every cell)."""
    (tmp_path / "a.csv").write_text("time,x\n0,1\n")
    before = _hash_folder(tmp_path, tmp_path)
    for sub in ("replays", "plots", "cache"):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "x.png").write_bytes(b"png")
    (tmp_path / "index.html").write_text("<html></html>")
    assert _hash_folder(tmp_path, tmp_path) == before
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "x.png").write_bytes(b"png")  # anything else is data
    assert _hash_folder(tmp_path, tmp_path) != before
