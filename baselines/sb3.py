"""Trained stable-baselines3 policies as leaderboard agents, and the agent files they come in.

An agent file is a stable-baselines3 ``.zip`` written by ``medrob train``
(:mod:`medrob_gym.rl.train`). Besides the policy it carries, in the model's ``medrob_metadata``
attribute (saved inside the zip's ``data`` and copied to a ``.json`` sidecar beside it), the
config it was trained with, the seed, the library versions, the observation-normalisation
statistics (if the config used ``normalize``) and its evaluation score.

.. warning::

   Loading a ``.zip`` unpickles Python objects: it can run arbitrary code. Load agent files only
   from this package (:mod:`medrob_gym.baselines.trained`) or from a path you trust. The sidecar
   ``.json`` is plain data and safe to read; :func:`read_metadata` reads it without unpickling.

torch and stable-baselines3 are imported only when a policy is loaded.
"""

from __future__ import annotations

import importlib
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from medrob_gym.baselines.agent import Agent
from medrob_gym.baselines.residual import ResidualCore, residual_spec

from medrob_gym.envs.task import Task
from medrob_gym.errors import ConfigError, InvalidArgumentError

__all__ = [
    "ALGOS",
    "OFF_POLICY",
    "ON_POLICY",
    "FrameStacker",
    "ObsNormalizer",
    "SB3Agent",
    "SB3Policy",
    "algo_class",
    "frame_stack_of",
    "load_agent",
    "metadata_path",
    "read_metadata",
    "sb3_policy",
]

#: the algorithms (names as in stable-baselines3 / rl_zoo3 ``--algo``) -> ``module:class``; the
#: one table that configs, training and agent files use (classes imported on first use: torch).
#: ``ppo_lstm`` is sb3-contrib's RecurrentPPO (an LSTM policy; rl_zoo3's name for it).
ALGOS: dict[str, str] = {
    "ppo": "stable_baselines3:PPO",
    "sac": "stable_baselines3:SAC",
    "td3": "stable_baselines3:TD3",
    "a2c": "stable_baselines3:A2C",
    "ppo_lstm": "sb3_contrib:RecurrentPPO",
}
ON_POLICY: frozenset[str] = frozenset({"ppo", "a2c", "ppo_lstm"})
OFF_POLICY: frozenset[str] = frozenset({"sac", "td3"})


def algo_class(algo: str) -> Any:
    """The stable-baselines3 class of ``algo`` (a key of :data:`ALGOS`; imports torch)."""
    if algo not in ALGOS:
        raise InvalidArgumentError(
            f"algo: unknown algorithm {algo!r}; choose one of {', '.join(ALGOS)}"
        )
    module, name = ALGOS[algo].split(":")
    return getattr(importlib.import_module(module), name)


@dataclass(frozen=True)
class ObsNormalizer:
    """VecNormalize's observation transform, frozen: ``clip((obs - mean) / sqrt(var + eps))``."""

    mean: np.ndarray
    var: np.ndarray
    clip_obs: float
    epsilon: float

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        out = (np.asarray(obs, dtype=np.float64) - self.mean) / np.sqrt(self.var + self.epsilon)
        return np.clip(out, -self.clip_obs, self.clip_obs).astype(np.float32)

    def as_dict(self) -> dict[str, Any]:
        return {
            "mean": self.mean.tolist(),
            "var": self.var.tolist(),
            "clip_obs": self.clip_obs,
            "epsilon": self.epsilon,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ObsNormalizer:
        return cls(
            np.asarray(d["mean"], dtype=np.float64),
            np.asarray(d["var"], dtype=np.float64),
            float(d["clip_obs"]),
            float(d["epsilon"]),
        )


class FrameStacker:
    """stable-baselines3's ``VecFrameStack`` for one env and flat observations, frozen to a
    callable: the newest ``n_stack`` observations concatenated oldest first, zeros before the
    episode's first one.

    Hand-written because SB3's ``StackedObservations`` works on a batch inside a ``VecEnv``; a
    leaderboard agent sees one observation at a time and is told when an episode starts
    (:meth:`reset`). Tested equal to ``VecFrameStack`` over ``DummyVecEnv`` across episode ends.
    """

    def __init__(self, n_stack: int) -> None:
        self.n_stack = n_stack
        self._stack: np.ndarray | None = None

    def reset(self) -> None:
        """The next observation is an episode's first."""
        self._stack = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32).ravel()
        d = obs.size
        if self._stack is None:
            self._stack = np.zeros(self.n_stack * d, dtype=np.float32)
        else:
            self._stack[:-d] = self._stack[d:]  # drop the oldest (NumPy handles the overlap)
        self._stack[-d:] = obs
        return self._stack.copy()


class SB3Policy:
    """The deterministic policy of an SB3 model as ``obs -> action``, with the observation
    pipeline it was trained with: VecNormalize's transform (``normalizer``), then frame
    stacking (``frame_stack``, rl_zoo3's order). Call :meth:`reset` at every episode start:
    it empties the frame stack and, for a recurrent policy (``ppo_lstm``), the LSTM's hidden
    state, which is otherwise carried from step to step as SB3's ``evaluate_policy`` does."""

    def __init__(
        self, model: Any, normalizer: ObsNormalizer | None, frame_stack: int | None = None
    ) -> None:
        self.model = model
        self.normalizer = normalizer
        self.stacker = None if frame_stack is None else FrameStacker(frame_stack)
        #: a recurrent policy's hidden state (None: a stateless policy, or an episode's start:
        #: SB3's ``predict`` starts from zeros then)
        self.state_: Any = None

    @classmethod
    def from_metadata(cls, model: Any, metadata: dict[str, Any]) -> SB3Policy:
        """The policy of an agent file: its model with the pipeline its metadata records."""
        norm = metadata.get("obs_normalization")
        return cls(model, ObsNormalizer.from_dict(norm) if norm else None, frame_stack_of(metadata))

    def reset(self) -> None:
        if self.stacker is not None:
            self.stacker.reset()
        self.state_ = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self.normalizer is not None:
            obs = self.normalizer(obs)
        if self.stacker is not None:
            obs = self.stacker(obs)
        # the state in, the next state out (RecurrentPPO's LSTM; the others return None)
        action, self.state_ = self.model.predict(obs, state=self.state_, deterministic=True)
        return np.asarray(action)


def sb3_policy(
    model: Any, normalizer: ObsNormalizer | None, frame_stack: int | None = None
) -> SB3Policy:
    """The deterministic policy of an SB3 model as ``obs -> action`` (:class:`SB3Policy`)."""
    return SB3Policy(model, normalizer, frame_stack)


def frame_stack_of(metadata: dict[str, Any]) -> int | None:
    """The frame stacking an agent file was trained with (None: none, as in files written
    before it existed)."""
    n = metadata.get("frame_stack")
    return None if n is None else int(n)


def metadata_path(agent_path: str | Path) -> Path:
    """The JSON sidecar of an agent file: ``ppo-Tracking-v0.zip`` -> ``ppo-Tracking-v0.json``."""
    return Path(agent_path).with_suffix(".json")


def read_metadata(agent_path: str | Path) -> dict[str, Any]:
    """The metadata of an agent file, from its JSON sidecar (nothing is unpickled)."""
    path = metadata_path(agent_path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InvalidArgumentError(
            f"agent: no metadata file {path} beside the agent (written by `medrob train`)"
        ) from exc
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from exc
    if not isinstance(data, dict) or "algo" not in data or "env_id" not in data:
        raise ConfigError(f"{path}: not a medrob agent metadata file (needs 'algo' and 'env_id')")
    return data


def load_agent(path: str | Path, *, device: str = "cpu") -> tuple[Any, dict[str, Any]]:
    """Load an agent file (UNPICKLES: trusted paths only); return ``(model, metadata)``.

    The metadata is the one stored inside the zip (the sidecar is only a readable copy).
    """
    file = Path(path)
    if not file.exists():
        raise InvalidArgumentError(f"agent: {file} does not exist (no such file)")
    if file.suffix != ".zip" or not file.is_file():
        raise InvalidArgumentError(f"agent: {file} is not an agent .zip file")
    if not zipfile.is_zipfile(file):
        raise ConfigError(f"{file}: not a zip file (an agent file is written by `medrob train`)")
    sidecar = read_metadata(file) if metadata_path(file).is_file() else None
    algo = sidecar["algo"] if sidecar else _algo_from_zip(file)
    if algo not in ALGOS:
        raise ConfigError(f"{file}: unknown algorithm {algo!r} in its metadata")
    try:
        model = algo_class(algo).load(file, device=device)
    except (AssertionError, KeyError, ValueError) as exc:  # a zip, but not an SB3 save
        raise ConfigError(f"{file}: not a stable-baselines3 {algo} agent ({exc})") from exc
    metadata = getattr(model, "medrob_metadata", None) or sidecar
    if not metadata:
        raise ConfigError(f"{file}: carries no medrob metadata (was it saved by `medrob train`?)")
    return model, metadata


def _algo_from_zip(file: Path) -> str:
    """The algorithm name stored (as JSON) in the zip's ``data`` (no unpickling)."""
    try:
        with zipfile.ZipFile(file) as zf:
            data = json.loads(zf.read("data"))
    except (KeyError, ValueError) as exc:  # no "data" member, or not JSON
        raise ConfigError(f"{file}: not a stable-baselines3 agent file ({exc})") from exc
    meta = data.get("medrob_metadata") if isinstance(data, dict) else None
    if not isinstance(meta, dict) or "algo" not in meta:
        raise ConfigError(f"{file}: carries no medrob metadata (was it saved by `medrob train`?)")
    return str(meta["algo"])


class SB3Agent(Agent):
    """A trained stable-baselines3 agent file, driven deterministically.

    ``path`` is loaded (unpickled) on the first :meth:`reset`: pass only files you trust.
    Observations are normalised with the statistics stored in the file, exactly as in
    ``medrob evaluate``. A residual agent (trained through
    :class:`~medrob_gym.baselines.residual.ResidualWrapper`) runs its base agent beside the
    policy, as the wrapper did in training; an agent trained through any other ``env_wrapper``
    cannot be replayed without its env and is refused at :meth:`reset`.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._policy: Any = None
        self.metadata_: dict[str, Any] | None = None
        self._residual: ResidualCore | None = None

    def reset(self, task: Task, *, seed: int | None = None) -> None:
        if self._policy is None:
            model, meta = load_agent(self.path)
            self._policy = SB3Policy.from_metadata(model, meta)
            self.metadata_ = meta
        assert self.metadata_ is not None
        env_id = task.env_id
        if env_id != self.metadata_["env_id"]:
            raise InvalidArgumentError(
                f"agent: {self.path.name} was trained on {self.metadata_['env_id']}, not {env_id}"
            )
        wrappers = self.metadata_.get("env_wrapper")
        spec = residual_spec(wrappers)
        if wrappers and spec is None:
            raise InvalidArgumentError(
                f"agent: {self.path.name} was trained through env_wrapper {wrappers}, which "
                "changes what its policy sees; an agent plays the bare env, so it cannot be "
                "replayed here (`medrob evaluate` applies the wrapper)"
            )
        residual = None if spec is None else ResidualCore(task, **spec)
        self._check_spaces(task, residual)
        self._residual = residual
        if self._residual is not None:
            self._residual.reset(seed=seed)
        self._policy.reset()  # a new episode: no frames stacked yet

    def _check_spaces(self, task: Task, residual: ResidualCore | None) -> None:
        """Refuse an env whose observations (or actions) differ in shape from the ones the
        policy was trained on: an env made with other env_kwargs (``axes``, ``history``,
        ``links``, ...) than the training env's."""
        assert self.metadata_ is not None
        model = self._policy.model
        trained_obs = getattr(model, "observation_space", None)
        trained_act = getattr(model, "action_space", None)
        obs_shape = task.observation_space.shape
        act_shape = task.action_space.shape
        if trained_obs is None or trained_obs.shape is None or obs_shape is None:
            return
        # the policy's input: frame_stack copies of the env observation (a residual's with the
        # base action appended); the env observation it was trained on is what is left
        n_stack = frame_stack_of(self.metadata_) or 1
        extra = 0 if residual is None or act_shape is None else int(np.prod(act_shape))
        want = int(np.prod(trained_obs.shape)) // n_stack - extra
        what, got, trained = "observations", obs_shape, (want,)
        if int(np.prod(obs_shape)) == want:
            if trained_act is None or trained_act.shape is None or act_shape is None:
                return
            if tuple(trained_act.shape) == tuple(act_shape):
                return
            what, got, trained = "actions", act_shape, tuple(trained_act.shape)
        env_id = self.metadata_["env_id"]
        kwargs = dict(self.metadata_.get("env_kwargs") or {})
        make = ", ".join([repr(env_id), *(f"{k}={v!r}" for k, v in kwargs.items())])
        raise InvalidArgumentError(
            f"task: {self.path.name} was trained on {env_id} {what} of shape {trained}, but "
            f"this env's are of shape {tuple(got)}: the env was made with other env_kwargs "
            f"than the training env's ({kwargs or 'the defaults'}); make the env with those "
            f"env_kwargs, e.g. gym.make({make}) (the data split may differ)"
        )

    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        if self._policy is None:
            raise RuntimeError("SB3Agent.act called before reset(task)")
        if self._residual is None:
            return np.asarray(self._policy(observation))
        residual = self._policy(self._residual.observe(observation, info))
        return self._residual.action(residual)
