"""Load a trained agent file and evaluate it: the score stored in the file must reproduce.

An agent file is a stable-baselines3 ``.zip`` written by :mod:`medrob_gym.rl.train`. Besides the
policy it carries, in the model's ``medrob_metadata`` attribute (saved inside the zip's ``data``
and copied to a ``.json`` sidecar beside it), the config it was trained with, the seed, the
library versions, the observation-normalisation statistics (if the config used
``normalize``) and its evaluation score.

.. warning::

   Loading a ``.zip`` unpickles Python objects: it can run arbitrary code. Load agent files only
   from this repository or from a path you trust. The sidecar ``.json`` is plain data and safe to
   read; :func:`read_metadata` reads it without unpickling anything.

Evaluation is deterministic: episode ``i`` is run on ``gym.make(env_id)`` reset with seed
``seed + i``, with the deterministic policy; the score is the mean episode return and the mean of
each ``env.unwrapped.episode_metrics()`` key (``rmse_mm``, ``itae``, ...).
"""

from __future__ import annotations

import importlib
import inspect
import math
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import medrob_gym  # (importing it registers the MedRob/* ids)
from medrob_gym._validation import check_int, did_you_mean
from medrob_gym.baselines.sb3 import (
    ObsNormalizer,
    SB3Policy,
    frame_stack_of,
    load_agent,
    metadata_path,
    read_metadata,
)
from medrob_gym.envs import registered_id
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.rl.config import import_wrappers

__all__ = [
    "EVAL_SEED",
    "MAX_SEED",
    "EvalResult",
    "ObsNormalizer",
    "check_env_id",
    "check_seed",
    "check_video_path",
    "env_id_hint",
    "evaluate_policy_fn",
    "load_agent",
    "metadata_path",
    "read_metadata",
    "video_rate",
]

#: the first seed of the final evaluation (episodes use EVAL_SEED, EVAL_SEED + 1, ...);
#: far from the training seeds (0, 1, ... for the n_envs training envs)
EVAL_SEED = 1_000_000
#: the largest seed numpy and gymnasium take (their seeds are unsigned 32-bit integers)
MAX_SEED = 2**32 - 1
#: a video keeps every k-th step so that it plays at most this many frames per second in real
#: time (Teleop steps at 200 Hz: a frame per step would be 2000 frames that no GIF viewer plays
#: at 200 fps, browsers clamp such GIF delays to 100 ms, and ~1.4 GB of frames in memory)
VIDEO_MAX_FPS = 30.0


@dataclass
class EvalResult:
    """The score of a policy over ``episodes`` seeded episodes."""

    env_id: str
    episodes: int
    seed: int
    mean_return: float
    std_return: float
    returns: list[float]
    lengths: list[int]
    #: mean over episodes of each ``episode_metrics()`` key (empty if the env has none)
    metrics: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    def summary(self) -> str:
        parts = [f"return {self.mean_return:.4f} ± {self.std_return:.4f} over {self.episodes} ep."]
        parts += [f"{k} {v:.4g}" for k, v in sorted(self.metrics.items())]
        return ", ".join(parts)


def env_id_hint(env_id: str) -> str:
    """``" (did you mean 'MedRob/Tracking-v1'?)"`` for an id that is not registered: the one
    registered id whose name without its namespace is ``env_id`` (a short id such as
    ``Tracking-v1``), else the closest of ours (a typo); ``""`` when none fits.

    Only a hint for the error: train and tune take the full id (it names the run folder and
    is stored in the agent file), so a short id is not accepted in its place.
    """
    if not isinstance(env_id, str) or env_id in gym.registry:
        return ""
    full = registered_id(env_id)
    if full is not None:
        return f" (did you mean {full!r}?)"
    return did_you_mean(env_id, medrob_gym.ENV_IDS)


def check_env_id(env_id: str, name: str = "env") -> str:
    """``env_id``, checking that it is a registered gymnasium id (else a one-line error, with
    the full id a short one stands for: :func:`env_id_hint`)."""
    if env_id not in gym.registry:
        ours = ", ".join(medrob_gym.ENV_IDS)
        raise InvalidArgumentError(
            f"{name}: unknown environment id {env_id!r}{env_id_hint(env_id)}; ours: {ours}"
        )
    return env_id


def check_seed(seed: Any, name: str = "seed", *, span: int = 0, uses: str = "") -> int:
    """``seed`` as an int, checking that it and every seed derived from it (up to
    ``seed + span``; ``uses`` says which, for the error) lie in 0 ... :data:`MAX_SEED`.

    Raises :class:`~medrob_gym.errors.InvalidArgumentError` (a one-line message) instead of
    numpy's or gymnasium's errors deep inside a run (after its folders were made).
    """
    seed = check_int(seed, name)
    if seed < 0:
        raise InvalidArgumentError(f"{name}: must be >= 0 (seeds are 0 ... 2**32 - 1), got {seed}")
    if seed + span > MAX_SEED:
        why = f" ({uses} use seeds up to {name} + {span})" if span else ""
        raise InvalidArgumentError(
            f"{name}: must be at most {MAX_SEED - span}{why}, since seeds must be < 2**32; "
            f"got {seed}"
        )
    return seed


def unknown_env_kwargs(env_id: str, env_kwargs: dict[str, Any] | None) -> list[str]:
    """The keys of ``env_kwargs`` that are neither arguments of ``gym.make`` nor of the
    constructor ``env_id`` is registered with ([] when the constructor takes ``**kwargs``, or
    its entry point is not an importable name), found without building the env."""
    entry = gym.spec(env_id).entry_point
    if not env_kwargs or not isinstance(entry, str):
        return []
    module, _, name = entry.partition(":")
    params = inspect.signature(getattr(importlib.import_module(module), name)).parameters
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return []
    return sorted(set(env_kwargs) - set(params) - set(inspect.signature(gym.make).parameters))


def make_eval_env(
    env_id: str,
    env_kwargs: dict[str, Any] | None = None,
    env_wrapper: list[Any] | None = None,
    render_mode: str | None = None,
) -> gym.Env[Any, Any]:
    """``gym.make(env_id)`` with the config's ``env_kwargs`` and ``env_wrapper``."""
    kwargs = dict(env_kwargs or {})
    if render_mode is not None:
        kwargs["render_mode"] = render_mode
    env = gym.make(env_id, **kwargs)
    wrap = import_wrappers(env_wrapper)
    return wrap(env) if wrap is not None else env


def evaluate_policy_fn(
    policy: Callable[[np.ndarray], np.ndarray],
    env_id: str,
    *,
    episodes: int = 5,
    seed: int = EVAL_SEED,
    env_kwargs: dict[str, Any] | None = None,
    env_wrapper: list[Any] | None = None,
    frames: list[np.ndarray] | None = None,
    progress: Any | None = None,
) -> EvalResult:
    """Run ``policy(obs) -> action`` for ``episodes`` episodes seeded ``seed, seed + 1, ...``.

    If ``frames`` is a list, the first episode is rendered (``render_mode="rgb_array"``) into
    it: the frame before every ``video_rate(env_id)[0]``-th step. ``progress``: an optional
    tqdm-like object whose ``update(1)`` is called after every step (and whose ``total``, if
    None, is set to ``episodes`` x the env's ``spec.max_episode_steps``, or x PIDTuning's
    ``iterations``, the most its episodes can last).
    """
    episodes = check_int(episodes, "episodes", minimum=1)
    seed = check_seed(seed, span=episodes - 1, uses=f"the {episodes} episodes")
    stride = video_rate(env_id)[0] if frames is not None else 1
    returns: list[float] = []
    lengths: list[int] = []
    metrics: dict[str, list[float]] = {}
    for i in range(episodes):
        record = frames is not None and i == 0
        env = make_eval_env(env_id, env_kwargs, env_wrapper, "rgb_array" if record else None)
        if i == 0 and progress is not None and getattr(progress, "total", 0) is None:
            length = env.spec.max_episode_steps if env.spec is not None else None
            # PIDTuning has no time limit: its episodes end after at most `iterations` trials
            length = length or getattr(env.unwrapped, "iterations", None)
            if length:
                progress.total = episodes * length
                getattr(progress, "refresh", lambda: None)()
        try:
            obs, _ = env.reset(seed=seed + i)
            reset = getattr(policy, "reset", None)
            if callable(reset):  # a stateful policy (frame stacking, an LSTM): a new episode
                reset()
            total, n = 0.0, 0
            while True:
                if record and n % stride == 0:
                    frames.append(_render(env, env_id))  # type: ignore[union-attr]
                obs, reward, terminated, truncated, _ = env.step(policy(obs))
                total += float(reward)
                n += 1
                if progress is not None:
                    progress.update(1)
                if terminated or truncated:
                    break
            returns.append(total)
            lengths.append(n)
            episode_metrics = getattr(env.unwrapped, "episode_metrics", None)
            if callable(episode_metrics):
                for key, value in episode_metrics().items():
                    metrics.setdefault(key, []).append(float(value))
        finally:
            env.close()
    return EvalResult(
        env_id=env_id,
        episodes=episodes,
        seed=seed,
        mean_return=float(np.mean(returns)),
        std_return=float(np.std(returns)),
        returns=returns,
        lengths=lengths,
        metrics={k: float(np.mean(v)) for k, v in metrics.items()},
    )


def evaluate_agent(
    path: str | Path,
    *,
    env_id: str | None = None,
    episodes: int | None = None,
    seed: int | None = None,
    frames: list[np.ndarray] | None = None,
    progress: Any | None = None,
) -> tuple[EvalResult, dict[str, Any]]:
    """Re-evaluate an agent file; defaults (env, episodes, seed) are those stored in it."""
    model, meta = load_agent(path)
    result = _evaluate_model(model, meta, env_id, episodes, seed, frames, progress)
    return result, meta


def _evaluate_model(
    model: Any,
    meta: dict[str, Any],
    env_id: str | None = None,
    episodes: int | None = None,
    seed: int | None = None,
    frames: list[np.ndarray] | None = None,
    progress: Any | None = None,
) -> EvalResult:
    stored = meta["evaluation"]
    env_id = check_env_id(env_id or meta["env_id"])
    episodes = check_int(
        stored["episodes"] if episodes is None else episodes, "episodes", minimum=1
    )
    seed = check_seed(
        stored["seed"] if seed is None else seed, span=episodes - 1, uses=f"the {episodes} episodes"
    )
    _check_env(env_id, meta)
    _check_spaces(model, env_id, meta)
    return evaluate_policy_fn(
        SB3Policy.from_metadata(model, meta),
        env_id,
        episodes=episodes,
        seed=seed,
        env_kwargs=meta.get("env_kwargs"),
        env_wrapper=meta.get("env_wrapper"),
        frames=frames,
        progress=progress,
    )


def _check_env(env_id: str, meta: dict[str, Any]) -> None:
    """Another env than the agent's must take the env_kwargs it was trained with (they are
    applied to it): else the one-line "trained on X; pass the env it was trained on" error,
    before any env is built with them (whose own error would not say that the env is wrong)."""
    trained = meta["env_id"]
    if env_id == trained:
        return
    unknown = unknown_env_kwargs(env_id, meta.get("env_kwargs"))
    if unknown:
        raise InvalidArgumentError(
            f"env: the agent was trained on {trained} (with env_kwargs "
            f"{', '.join(sorted(meta['env_kwargs']))}); {env_id} does not take "
            f"{', '.join(unknown)}: pass the env it was trained on (or leave out --env)"
        )


def _check_spaces(model: Any, env_id: str, meta: dict[str, Any]) -> None:
    """The agent's observation/action shapes must be the env's (else a one-line error)."""
    trained = meta["env_id"]
    try:
        env = make_eval_env(env_id, meta.get("env_kwargs"), meta.get("env_wrapper"))
    except (TypeError, ValueError, gym.error.Error) as exc:
        if env_id == trained:
            raise
        # another env that takes **kwargs, or whose wrapper (env_wrapper) does not fit it
        raise InvalidArgumentError(
            f"env: the agent was trained on {trained}; {env_id} cannot be made with its "
            f"env_kwargs and wrappers ({_first_line(exc).split('; ')[0]}): pass the env it was "
            "trained on (or leave out --env)"
        ) from None
    n_stack = frame_stack_of(meta)
    try:
        for kind in ("observation", "action"):
            want = getattr(model, f"{kind}_space").shape
            got = getattr(env, f"{kind}_space").shape
            if kind == "observation" and n_stack is not None:
                got = (*got[:-1], got[-1] * n_stack)  # VecFrameStack concatenates on the last axis
            if want != got:
                raise InvalidArgumentError(
                    f"env: the agent was trained on {trained} ({kind} shape {want}); "
                    f"{env_id} has {kind} shape {got}: pass the env it was trained on"
                )
    finally:
        env.close()


def _first_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type's name if it has none)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _render(env: gym.Env[Any, Any], env_id: str) -> np.ndarray:
    """One rgb_array frame; a renderer that needs a missing package is a one-line user error."""
    try:
        return np.asarray(env.render())
    except gym.error.DependencyNotInstalled as exc:
        raise InvalidArgumentError(
            f"video: rendering {env_id} needs a missing package: {exc}"
        ) from exc


def same_score(a: float, b: float) -> bool:
    """Scores agree to float32 round-off (the policy runs in float32)."""
    return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-9)


def video_rate(env_id: str) -> tuple[int, float]:
    """``(stride, fps)`` of a video of ``env_id``: a frame every ``stride`` steps, played at
    ``fps`` = steps per second / ``stride`` (real time, at most :data:`VIDEO_MAX_FPS`); the
    steps per second are the env's ``metadata["render_fps"]`` (default 30)."""
    steps_per_s = float(_render_fps(env_id))
    stride = max(1, math.ceil(steps_per_s / VIDEO_MAX_FPS - 1e-9))
    return stride, steps_per_s / stride


#: how to get a writer for each video file type
_VIDEO_FIX = {
    ".gif": "`pip install pillow`",
    ".mp4": "`pip install imageio[ffmpeg]`; or use a .gif file name",
}


def check_video_path(path: str | Path, name: str = "video") -> Path:
    """Check, before any episode is run and rendered, that a video can be written to ``path``:
    a .gif (Pillow) or an .mp4 (imageio with its ffmpeg backend, tried on a two-frame video
    in a temporary folder). Else a one-line InvalidArgumentError naming the fix."""
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in _VIDEO_FIX:
        raise InvalidArgumentError(f"{name}: use a .gif or .mp4 file name, got {target}")
    try:
        if suffix == ".gif":
            import PIL.Image  # noqa: F401
        else:
            import imageio.v2 as imageio

            frames: list[Any] = [np.zeros((16, 16, 3), dtype=np.uint8)] * 2
            with tempfile.TemporaryDirectory(prefix="medrob-video-check.") as folder:
                imageio.mimwrite(Path(folder) / "probe.mp4", frames, fps=10)
    except Exception as exc:  # a missing package, backend or ffmpeg binary: all the same fix
        if suffix == ".gif":
            reason = "Pillow is not installed"
        elif isinstance(exc, ImportError) or "backend" in str(exc):
            reason = "imageio has no mp4 backend: imageio-ffmpeg is not installed"
        else:
            reason = _first_line(exc)
        raise InvalidArgumentError(
            f"{name}: cannot write {suffix} videos ({reason}); {_VIDEO_FIX[suffix]}"
        ) from None
    return target


def write_video(path: str | Path, frames: list[np.ndarray], env_id: str) -> float:
    """Write rendered ``frames`` (one every ``video_rate(env_id)[0]`` steps) to ``path``
    (.gif with Pillow, .mp4 with imageio-ffmpeg), played in real time.

    Returns the frame rate used (``video_rate(env_id)[1]``).
    """
    from medrob_gym.io import atomic_path

    if not frames:
        raise InvalidArgumentError(f"video: {env_id} rendered no frames")
    fps = video_rate(env_id)[1]
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in _VIDEO_FIX:
        raise InvalidArgumentError(f"video: use a .gif or .mp4 file name, got {target}")
    with atomic_path(target, suffix=suffix) as tmp:
        if suffix == ".gif":
            from PIL import Image

            images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
            images[0].save(
                tmp, save_all=True, append_images=images[1:], duration=1000 / fps, loop=0
            )
        elif suffix == ".mp4":
            try:
                import imageio.v2 as imageio

                imageio.mimwrite(tmp, [np.asarray(f, dtype=np.uint8) for f in frames], fps=fps)
            except (ImportError, ValueError) as exc:
                if isinstance(exc, ValueError) and "backend" not in str(exc):
                    raise  # not a missing backend ("Could not find a backend"): a bug
                raise InvalidArgumentError(
                    f"video: cannot write {target} ({_first_line(exc)}); {_VIDEO_FIX['.mp4']} "
                    "(check_video_path tests this before the episodes are run)"
                ) from exc
    return fps


def _render_fps(env_id: str) -> int:
    """The env's ``metadata["render_fps"]`` (default 30), read from its registered creator as
    ``gym.make`` does, without building an env (a MuJoCo model for Teleop)."""
    from gymnasium.envs.registration import load_env_creator

    entry = gym.spec(env_id).entry_point
    creator = load_env_creator(entry) if isinstance(entry, str) else entry
    return int(getattr(creator, "metadata", {}).get("render_fps") or 30)


def deflate_zip(path: Path) -> None:
    """Rewrite the zip at ``path`` with its members deflated (SB3's ``save`` stores them
    uncompressed; weights and their JSON metadata shrink by ~12 %); the members are unchanged."""
    with zipfile.ZipFile(path) as src:
        members = [(info.filename, src.read(info)) for info in src.infolist()]
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as out:
        for name, data in members:
            out.writestr(name, data)


def rescore_agent(path: str | Path) -> tuple[EvalResult, dict[str, Any]]:
    """Re-evaluate an agent on the current env code and store the new score in it.

    For when an environment changed after the agent was trained: the previous score moves to
    ``metadata["evaluation_history"]``; the zip and its sidecar are rewritten atomically.
    """
    import datetime as dt

    from medrob_gym.io import atomic_path, atomic_write_json

    file = Path(path)
    model, meta = load_agent(file)
    result = _evaluate_model(model, meta)
    old = dict(meta["evaluation"])
    meta = {
        **meta,
        "evaluation": result.as_dict(),
        "evaluation_history": [*meta.get("evaluation_history", []), old],
        "rescored_utc": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    model.medrob_metadata = meta
    with atomic_path(file, suffix=".zip") as tmp:
        model.save(tmp)
        deflate_zip(tmp)  # as train() writes it: a committed agent stays under 1 MB
    atomic_write_json(metadata_path(file), meta)
    return result, meta
