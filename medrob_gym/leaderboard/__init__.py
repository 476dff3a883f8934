"""The leaderboard: every agent on every environment, scored the same way.

``medrob leaderboard`` (and ``make leaderboard``) call :func:`run_leaderboard`, which returns a
:class:`LeaderboardRun` (``document`` is what ``leaderboard.json`` holds)::

    >>> from medrob_gym.leaderboard import run_leaderboard
    >>> run = run_leaderboard(
    ...     "quick", out=None, envs=["MedRob/Tracking-v1"], agents=["none", "nlms"], progress=False
    ... )
    >>> sorted({(row["agent"], row["dataset"]) for row in run.document["rows"]})
    [('nlms', 'extmarker'), ('nlms', 'synthetic'), ('none', 'extmarker'), ('none', 'synthetic')]
    >>> top = run.document["rows"][0]
    >>> top["agent"], top["rank"], top["primary_metric"], top["tied_with_best"]
    ('nlms', 1, 'rmse_mm', True)

Modules: :mod:`~medrob_gym.leaderboard.grid` (profiles and cells),
:mod:`~medrob_gym.leaderboard.runner` (one cell = one seeded episode),
:mod:`~medrob_gym.leaderboard.backends` (local processes or Ray),
:mod:`~medrob_gym.leaderboard.cache` (per-cell results, resume),
:mod:`~medrob_gym.leaderboard.report` (JSON, Markdown, plots, README block),
:mod:`~medrob_gym.leaderboard.gate` (the CI comparison with ``medrob_gym/leaderboard/expected.json``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.leaderboard.backends import run_cells
from medrob_gym.leaderboard.cache import CellCache
from medrob_gym.leaderboard.grid import PROFILES, Cell, Profile, build_cells, import_plugins
from medrob_gym.leaderboard.report import aggregate_rows, protocol_of, versions, write_outputs

__all__ = ["PROFILES", "LeaderboardRun", "run_leaderboard"]


@dataclass
class LeaderboardRun:
    """The outcome of :func:`run_leaderboard`."""

    #: the leaderboard.json document: {"profile", "versions", "protocol", "rows"}
    document: dict[str, Any]
    cells: list[Cell]
    results: dict[Cell, dict[str, Any]]
    #: failed cells -> why: a traceback (the agent raised) or one line (a refused action, an
    #: invalid result), which names the cell
    errors: dict[Cell, str] = field(default_factory=dict)
    #: written files ("json", "md", "html")
    files: dict[str, Path] = field(default_factory=dict)


def run_leaderboard(
    profile: str | Profile = "quick",
    *,
    out: str | Path | None = "results/leaderboard",
    backend: str = "local",
    address: str | None = None,
    workers: int = 2,
    envs: Sequence[str] | None = None,
    agents: Sequence[str] | None = None,
    data: Sequence[str | Path] | None = None,
    imports: Sequence[str] = (),
    cache: bool = True,
    plots: bool = True,
    html: bool = True,
    progress: bool = True,
    timeout_s: float = 1800.0,
) -> LeaderboardRun:
    """Run (or resume) a leaderboard and write its files into ``out`` (None: write nothing)."""
    import_plugins(imports)  # first: a plugin may add a profile
    if isinstance(profile, str):
        if profile not in PROFILES:
            raise InvalidArgumentError(
                f"--profile: unknown profile {profile!r}; available: {', '.join(PROFILES)}"
            )
        profile = PROFILES[profile]
    cells = build_cells(profile, envs=envs, agents=agents, data=data, imports=imports, out=out)
    folder = Path(out) / "cache" if (cache and out is not None) else None
    results, errors = run_cells(
        cells,
        backend=backend,
        workers=workers,
        address=address,
        cache=CellCache(folder),
        timeout_s=timeout_s,
        progress=progress,
    )
    # rows only from complete groups: a row with a failed seed would be a different row
    failed = {c.row_key for c in errors}
    done = {c: r for c, r in results.items() if c.row_key not in failed}
    rows = aggregate_rows(done, cells)
    proto = protocol_of(profile.name, cells)
    document = {"profile": profile.name, "versions": versions(), "protocol": proto, "rows": rows}
    files = (
        write_outputs(
            out,
            profile.name,
            rows,
            done,
            plots=plots,
            html=html,
            protocol=proto,
            prune=not errors,  # a run with failed cells keeps the earlier outputs it lacks
        )
        if out is not None
        else {}
    )
    return LeaderboardRun(document, cells, results, errors, files)
