"""Replays for the web page: a PNG strip of one episode of each table's top agents.

For every (env, dataset) table the top :data:`TOP` rows replay their first scored episode (the
same seed and reset options as the scored cell) with ``render_mode="rgb_array"``, through the
leaderboard's one driving loop (:func:`medrob_gym.baselines.agent.play_episode`, so the agent
sees what it saw when scored). :data:`FRAMES` frames, evenly spaced over the first
:data:`MAX_STEPS` steps of the episode (or the whole episode if it is shorter), are put side by
side into ``replays/<env>-<dataset>-<agent>.png``. A replay is an illustration, not a score:
it stops after :data:`MAX_STEPS` steps, and an agent or env that cannot render is skipped with
a warning (the tables never depend on it).
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from medrob_gym.errors import DataWarning
from medrob_gym.io import atomic_path
from medrob_gym.leaderboard.grid import Cell
from medrob_gym.typing import UInt8Array

__all__ = ["FRAMES", "MAX_STEPS", "TOP", "ReplayWarning", "frame_steps", "write_replays"]

#: agents replayed per table
TOP = 3
#: frames per strip
FRAMES = 4
#: steps replayed at most (Tracking at 26 Hz: 23 s; Teleop at 100 Hz: 6 s; PID: an episode)
MAX_STEPS = 600
#: the height of a frame in the strip (px); frames are subsampled to about this
FRAME_HEIGHT_PX = 240


class ReplayWarning(UserWarning):
    """A replay could not be made (the env or agent cannot render); the page shows none."""


def frame_steps(n_steps: int, frames: int = FRAMES) -> list[int]:
    """The 1-based steps after which a frame is taken: ``frames`` evenly spaced, the last at
    ``n_steps``.

    >>> frame_steps(600)
    [150, 300, 450, 600]
    >>> frame_steps(10)
    [3, 5, 8, 10]
    >>> frame_steps(2)
    [1, 2]
    """
    n = max(1, int(n_steps))
    k = min(frames, n)
    return sorted({max(1, math.ceil(n * (i + 1) / k)) for i in range(k)})


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", text).strip("_")


def _episode_length(env: Any) -> int:
    """Steps of a full episode of ``env`` (its TimeLimit or its own length), capped."""
    limit = getattr(env.spec, "max_episode_steps", None) if env.spec is not None else None
    own = getattr(env.unwrapped, "max_episode_steps", None)
    known = [int(v) for v in (limit, own) if isinstance(v, int | np.integer) and v > 0]
    return min([MAX_STEPS, *known])


def _strip(frames: Sequence[UInt8Array]) -> UInt8Array:
    """The frames side by side (a 4 px white gap), each subsampled to ~FRAME_HEIGHT_PX."""
    shrunk = []
    for f in frames:
        rgb = np.asarray(f)[..., :3]
        step = max(1, rgb.shape[0] // FRAME_HEIGHT_PX)
        shrunk.append(rgb[::step, ::step])
    height = max(f.shape[0] for f in shrunk)
    gap = np.full((height, 4, 3), 255, np.uint8)
    parts: list[UInt8Array] = []
    for f in shrunk:
        pad = np.full((height - f.shape[0], f.shape[1], 3), 255, np.uint8)
        parts += [np.vstack([f.astype(np.uint8), pad]), gap]
    return np.hstack(parts[:-1])


def replay_frames(cell: Cell) -> list[UInt8Array]:
    """Play ``cell``'s episode with rendering and return its :func:`frame_steps` frames."""
    import gymnasium as gym

    import medrob_gym  # noqa: F401  (registers the envs)
    from medrob_gym.baselines.agent import play_episode
    from medrob_gym.baselines.registry import make_agent
    from medrob_gym.leaderboard.grid import import_plugins

    import_plugins(cell.imports)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", ".*is out of date", DeprecationWarning)
        warnings.filterwarnings("ignore", category=DataWarning)  # told once (grid)
        env = gym.make(cell.env_id, render_mode="rgb_array", **cell.env_kwargs)
    frames: list[UInt8Array] = []
    try:
        agent = make_agent(cell.env_id, cell.agent)
        n = _episode_length(env)
        wanted = set(frame_steps(n))

        def grab(step: int) -> None:
            if step in wanted:
                frames.append(np.asarray(env.render()))

        rec = play_episode(env, agent, cell.seed, steps=n, options=cell.options, after_step=grab)
        if len(rec.rewards) not in wanted:  # the episode ended early: its last frame too
            frames.append(np.asarray(env.render()))
    finally:
        env.close()
    return frames


def write_replays(
    out: str | Path,
    rows: Sequence[Mapping[str, Any]],
    cells: Sequence[Cell],
    *,
    top: int = TOP,
) -> dict[tuple[str, str | None], list[tuple[str, str]]]:
    """Write the replay strips of each table's ``top`` rows into ``out/replays``.

    Returns (env id, dataset) -> ``[(path relative to out, agent), ...]`` in rank order, as
    :func:`medrob_gym.leaderboard.html.render_html` takes them.
    """
    out = Path(out)
    first: dict[tuple[str, str, str | None], Cell] = {}
    for c in cells:
        key = c.row_key
        if key not in first or c.seed < first[key].seed:
            first[key] = c
    result: dict[tuple[str, str | None], list[tuple[str, str]]] = {}
    tables = dict.fromkeys((r["env"], r["dataset"]) for r in rows)
    for env_id, ds in tables:
        ranked = sorted(
            (r for r in rows if r["env"] == env_id and r["dataset"] == ds),
            key=lambda r: (r.get("rank", 0), r["agent"]),
        )
        for r in ranked[:top]:
            cell = first.get((env_id, r["agent"], ds))
            if cell is None:
                continue
            try:
                frames = replay_frames(cell)
            except Exception as exc:  # an illustration: never lose the leaderboard over it
                warnings.warn(
                    f"{cell.label()}: no replay ({type(exc).__name__}: {exc})",
                    ReplayWarning,
                    stacklevel=2,
                )
                continue
            if not frames:
                continue
            rel = Path("replays") / f"{_slug(env_id)}-{_slug(ds or 'all')}-{_slug(r['agent'])}.png"
            _write_png(out / rel, _strip(frames))
            result.setdefault((env_id, ds), []).append((rel.as_posix(), r["agent"]))
    return result


def _write_png(path: Path, image: UInt8Array) -> None:
    """``image`` as a PNG at ``path``, atomically (imageio comes with gymnasium[mujoco])."""
    import imageio.v3 as iio

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, suffix=".png") as tmp:
        iio.imwrite(tmp, image, extension=".png")
