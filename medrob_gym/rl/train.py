"""Train a stable-baselines3 agent on a medrob_gym (or any gymnasium) environment.

Read it top to bottom, like a CleanRL script: the :class:`Args`, the hyperparameters from
``configs/<algo>.yml``, the environments, the model, the callbacks (progress bar, TensorBoard,
periodic evaluation, checkpoints), ``learn``, the final evaluation and the saved agent.

The command line is ``medrob train`` (:mod:`medrob_gym.commands.train`); from Python::

    from medrob_gym.rl.train import Args, train
    result = train(Args(algo="ppo", env_id="MedRob/Tracking-v0", timesteps=50_000))
    print(result.agent_path, result.evaluation.summary())

A run writes into ``<out>/<algo>-<env>-s<seed>/`` (``<algo>-residual-...`` for a residual
agent, :mod:`medrob_gym.baselines.residual`)::

    agent.zip, agent.json     the final agent and its metadata (config, seed, versions, score)
    best.zip                  the policy with the best periodic evaluation (atomic writes)
    eval/evaluations.npz      the periodic evaluations (the learning curve), eval/curve.png
    checkpoints/latest.json   the newest complete checkpoint (written last, atomically), and
    checkpoints/step_<n>.zip  its model (+ replay buffer for SAC/TD3, + VecNormalize stats)
    tb/                       TensorBoard logs (``tensorboard --logdir <run>/tb``)

A fresh run (no ``--resume``) refuses a folder holding another run's files (:data:`RUN_FILES`);
everything that can be checked is checked before the folder is made, and a run that fails
before its first checkpoint removes what it wrote. ``--resume`` continues from
``checkpoints/latest.json``: the model, the replay buffer, the normalisation statistics and the
learning curve so far. (It continues the run; it does not
reproduce bit-for-bit what an uninterrupted run would have done, since the environments'
random streams restart.)
"""

from __future__ import annotations

import copy
import dataclasses
import datetime as dt
import importlib
import inspect
import json
import os
import platform
import shlex
import shutil
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import HumanOutputFormat, Logger
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.type_aliases import TrainFrequencyUnit
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import (
    VecEnv,
    VecFrameStack,
    VecMonitor,
    VecNormalize,
    unwrap_vec_normalize,
)

import medrob_gym
from medrob_gym._validation import check_choice, check_int
from medrob_gym.baselines.residual import agent_name, check_residual
from medrob_gym.baselines.sb3 import ALGOS, ObsNormalizer, algo_class, metadata_path, sb3_policy
from medrob_gym.errors import ConfigError, InvalidArgumentError
from medrob_gym.io import atomic_path, atomic_write_bytes, atomic_write_json
from medrob_gym.rl.config import (
    CONFIG_DIR,
    AlgoConfig,
    import_vector_wrappers,
    import_wrappers,
    load_config,
    parse_override,
    vector_wrappable,
)
from medrob_gym.rl.evaluate import (
    EVAL_SEED,
    EvalResult,
    check_env_id,
    check_seed,
    deflate_zip,
    evaluate_policy_fn,
    unknown_env_kwargs,
)
from medrob_gym.rl.vec import GymnasiumVecEnv
from medrob_gym.signals.datasets import DATASETS

__all__ = [
    "VEC_ENVS",
    "Args",
    "TrainResult",
    "folderless_logger",
    "native_vector_env",
    "run_dir",
    "train",
]

#: the values of ``Args.vec_env`` (``--vec-env``)
VEC_ENVS = ("auto", "native", "dummy")


#: the version of the metadata layout stored in agent files
METADATA_FORMAT = 1

#: what a run writes into its folder; a fresh run (no --resume) refuses a folder holding any
#: of them (another run's files: it would mix its curve, best model and logs with them)
RUN_FILES = ("agent.zip", "agent.json", "best.zip", "checkpoints", "eval", "tb", "monitor")

#: the periodic evaluations reset their env with ``seed + PERIODIC_EVAL_OFFSET`` (other
#: episodes than the final evaluation's, seeded EVAL_SEED, EVAL_SEED + 1, ...)
PERIODIC_EVAL_OFFSET = EVAL_SEED // 2


@dataclass
class Args:
    """Everything ``medrob train`` can be told (one field per command-line option)."""

    algo: str = "ppo"
    """the algorithm: ppo, sac, td3 or a2c (stable-baselines3), or ppo_lstm (sb3-contrib's
    RecurrentPPO)"""
    env_id: str = "MedRob/Tracking-v0"
    """the environment id (any registered gymnasium id; ``medrob_gym`` is imported)"""
    timesteps: int | None = None
    """total environment steps; None: the config's ``n_timesteps``"""
    seed: int = 0
    """seeds the model and the training envs (env i gets seed + i)"""
    n_envs: int | None = None
    """parallel training envs; None: the config's ``n_envs``"""
    vec_env: str = "auto"
    """how the training envs run: ``native`` (the id's own vector env, all envs in one call,
    through :class:`~medrob_gym.rl.vec.GymnasiumVecEnv`), ``dummy`` (SB3's DummyVecEnv of
    single envs) or ``auto`` (native when the id has a vector env SB3 can drive)"""
    config: Path | None = None
    """the hyperparameter file; None: ``configs/<algo>.yml`` shipped with medrob_gym"""
    hyperparams: dict[str, Any] = field(default_factory=dict)
    """overrides of single hyperparameters, checked like the file (``--hyperparams k=v``)"""
    out: Path = Path("runs")
    """the parent folder of the run folder ``<algo>-<env>-s<seed>``"""
    export: Path | None = None
    """also copy the agent, its metadata and learning curve to ``<export>/<name>-<env>.*``
    (the name: ``ppo``, or ``ppo-residual`` for a residual agent)"""
    resume: bool = False
    """continue from the run folder's last checkpoint instead of starting afresh"""
    eval_freq: int = 10_000
    """periodic evaluation every this many env steps (summed over the n_envs envs)"""
    eval_episodes: int = 5
    """episodes per periodic evaluation and for the final score"""
    checkpoint_freq: int = 25_000
    """a checkpoint every this many env steps (and always one at the end)"""
    progress_bar: bool = True
    """show a tqdm/rich progress bar"""
    torch_threads: int = 1
    """torch CPU threads (1 is fastest for these small MLPs on a shared machine)"""
    device: str = "cpu"
    """torch device; the small MLPs here train faster on the CPU than on a GPU"""
    verbose: int = 0
    """stable-baselines3 verbosity (0: only the progress bar, 1: training tables)"""

    def __post_init__(self) -> None:
        # a bad seed is a one-line error at once, not numpy's ValueError after the run folder
        # was made (train() checks it again with the config's n_envs)
        check_train_seed(self.seed, 1 if self.n_envs is None else self.n_envs)


def check_train_seed(seed: Any, n_envs: Any = 1, name: str = "seed") -> int:
    """``seed``, checking that every seed a run derives from it is a valid seed (0 ... 2**32 - 1):
    the model's (``seed``), the training envs' (``seed + i``, i < n_envs) and the periodic
    evaluation's (``seed +`` :data:`PERIODIC_EVAL_OFFSET`)."""
    n = n_envs if isinstance(n_envs, int) and n_envs >= 1 else 1
    if n - 1 > PERIODIC_EVAL_OFFSET:
        return check_seed(seed, name, span=n - 1, uses=f"the {n} training envs")
    return check_seed(seed, name, span=PERIODIC_EVAL_OFFSET, uses="the periodic evaluations")


@dataclass
class TrainResult:
    """What a training run produced."""

    run_dir: Path
    agent_path: Path
    timesteps: int
    evaluation: EvalResult
    metadata: dict[str, Any]
    #: the trained model (still attached to its training envs, which are closed)
    model: BaseAlgorithm
    #: the env steps asked for (``Args.timesteps`` or the config's ``n_timesteps``)
    requested_timesteps: int | None = None
    #: what the run did not do as asked, one line each, or None: more steps than asked for
    #: (whole rollouts), nothing to train on ``--resume``, a run that changed no weight
    note: str | None = None


def env_slug(env_id: str) -> str:
    """``MedRob/Tracking-v0`` -> ``Tracking-v0`` (file-name friendly)."""
    return env_id.rsplit("/", 1)[-1]


def run_dir(args: Args, cfg: AlgoConfig | None = None) -> Path:
    """The folder of the run ``args`` describes: ``<out>/<name>-<env>-s<seed>``, the name
    being the algorithm's (``ppo``), or ``ppo-residual`` for a residual agent."""
    cfg = resolve_config(args) if cfg is None else cfg
    name = agent_name(args.algo, cfg.env_wrapper)
    return Path(args.out) / f"{name}-{env_slug(args.env_id)}-s{args.seed}"


# --------------------------------------------------------------------------------------------
# 1. hyperparameters -> stable-baselines3 constructor arguments
# --------------------------------------------------------------------------------------------


def resolve_config(args: Args) -> AlgoConfig:
    """The config block for (algo, env id), with ``args.hyperparams`` applied and checked."""
    check_choice(args.algo, "algo", tuple(ALGOS))
    check_env_id(args.env_id)
    cfg = load_config(args.algo, args.env_id, args.config)
    if args.hyperparams:
        cfg = parse_override(cfg, args.hyperparams)
    _check_env_kwargs(cfg)
    return _train_split(cfg)


#: the bundled or generated datasets (they have a train/test split; a user's folder has none)
_SPLIT_DATASETS = ("synthetic", *DATASETS)


def _train_split(cfg: AlgoConfig) -> AlgoConfig:
    """Training sees ``split="train"`` only (the leaderboard scores ``"test"``).

    A MedRob id without a ``split`` in its ``env_kwargs`` gets ``split="train"`` (not for a
    user's own ``dataset`` folder, which has no split); ``split="test"`` is a ConfigError.
    ``split: null`` stays as given (the original unsplit draws; such an agent has seen draws
    a test split may share, so do not score it on the leaderboard).
    """
    if not cfg.env_id.startswith("MedRob/"):
        return cfg
    kwargs = dict(cfg.env_kwargs)
    if kwargs.get("split", "train") == "test":
        raise ConfigError(
            f"{cfg.path}: {cfg.section}: env_kwargs split 'test' is refused: the leaderboard "
            "scores the test split, so training must not see it; use split: train"
        )
    dataset = kwargs.get("dataset", "synthetic")
    if "split" in kwargs or not (isinstance(dataset, str) and dataset in _SPLIT_DATASETS):
        return cfg
    kwargs["split"] = "train"
    return dataclasses.replace(cfg, env_kwargs=kwargs)


def _check_env_kwargs(cfg: AlgoConfig) -> None:
    """Every ``env_kwargs`` key must be an argument of ``gym.make`` or the env's constructor."""
    unknown = unknown_env_kwargs(cfg.env_id, cfg.env_kwargs)
    if unknown:
        entry = gym.spec(cfg.env_id).entry_point
        assert isinstance(entry, str)
        module, _, name = entry.partition(":")
        params = inspect.signature(getattr(importlib.import_module(module), name)).parameters
        known = ", ".join(k for k in params if k != "self")
        raise ConfigError(
            f"{cfg.path}: {cfg.section}: env_kwargs {unknown} are not arguments of "
            f"{cfg.env_id} ({entry}); it takes: {known}"
        )


def _schedule(value: Any) -> Any:
    """zoo's ``lin_<x>``: linear from x (start) to 0 (end of training)."""
    if isinstance(value, str) and value.startswith("lin_"):
        return LinearSchedule(start=float(value[4:]), end=0.0, end_fraction=1.0)
    return value


def model_kwargs(cfg: AlgoConfig, venv: VecEnv) -> dict[str, Any]:
    """``cfg.algo_kwargs`` as stable-baselines3 wants them (schedules, tuples, noise).

    A deep copy: stable-baselines3 writes into ``policy_kwargs`` (SAC and TD3 add
    ``use_sde``), which must not change the config (nor the settings of its checkpoints)."""
    kwargs = copy.deepcopy(dict(cfg.algo_kwargs))
    for key in ("learning_rate", "clip_range", "clip_range_vf"):
        if key in kwargs:
            kwargs[key] = _schedule(kwargs[key])
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    if cfg.noise_type is not None and cfg.noise_std is not None:
        n = int(np.prod(venv.action_space.shape or (1,)))
        noise_cls = (
            NormalActionNoise if cfg.noise_type == "normal" else OrnsteinUhlenbeckActionNoise
        )
        kwargs["action_noise"] = noise_cls(mean=np.zeros(n), sigma=cfg.noise_std * np.ones(n))
    return kwargs


# --------------------------------------------------------------------------------------------
# 2. environments
# --------------------------------------------------------------------------------------------


def native_vector_env(cfg: AlgoConfig, vec_env: str = "auto") -> bool:
    """Whether to train on the env id's native vector env (``vec_env``: see ``Args.vec_env``).

    It needs a ``vector_entry_point`` that resets finished envs in the same step (SB3's
    convention; Tracking's is made with ``autoreset_mode=SAME_STEP``) and, if the config has an
    ``env_wrapper``, a vector version of each wrapper (``vector_wrapper``: the residual's).
    ``native`` when that is not so is an InvalidArgumentError saying why.
    """
    check_choice(vec_env, "vec_env", VEC_ENVS)
    if vec_env == "dummy":
        return False
    entry = gym.spec(cfg.env_id).vector_entry_point
    why = None
    if entry is None:
        why = "has no native vector env (no vector_entry_point)"
    elif cfg.env_wrapper and not vector_wrappable(cfg.env_wrapper):
        why = "is wrapped per env (the config's env_wrapper) by a wrapper with no vector version"
    elif _same_step_kwargs(cfg.env_id) is None:
        why = "has a native vector env that resets on the next step (SB3 needs the same step)"
    if why is not None and vec_env == "native":
        raise InvalidArgumentError(f"vec_env: {cfg.env_id} {why}; use --vec-env dummy or auto")
    return why is None


def _same_step_kwargs(env_id: str) -> dict[str, Any] | None:
    """The keyword arguments that make the id's native vector env reset in the same step: {}
    when that is its mode, ``autoreset_mode=SAME_STEP`` when it takes that argument (Tracking),
    else None (it cannot)."""
    entry = gym.spec(env_id).vector_entry_point
    creator = gym.envs.registration.load_env_creator(entry) if isinstance(entry, str) else entry
    if creator is None:
        return None
    mode = getattr(creator, "metadata", {}).get("autoreset_mode", AutoresetMode.NEXT_STEP)
    if AutoresetMode(mode) != AutoresetMode.NEXT_STEP:
        return {}
    if "autoreset_mode" in inspect.signature(creator).parameters:
        return {"autoreset_mode": AutoresetMode.SAME_STEP}
    return None


def make_envs(
    cfg: AlgoConfig, n_envs: int, seed: int, monitor_dir: Path | None, *, native: bool = False
) -> VecEnv:
    """``n_envs`` envs seeded seed, seed+1, ...: Monitor-wrapped copies of the env in a
    DummyVecEnv, or (``native``) the id's native vector env through the SB3 adapter
    :class:`~medrob_gym.rl.vec.GymnasiumVecEnv` in a VecMonitor (one call steps all envs;
    the same numbers, tested)."""
    if native:
        vector = gym.make_vec(
            cfg.env_id,
            num_envs=n_envs,
            vectorization_mode="vector_entry_point",
            **cfg.env_kwargs,
            **(_same_step_kwargs(cfg.env_id) or {}),
        )
        wrap = import_vector_wrappers(cfg.env_wrapper)
        if wrap is not None:
            vector = wrap(vector)
        filename = None
        if monitor_dir is not None:
            Path(monitor_dir).mkdir(parents=True, exist_ok=True)
            filename = str(Path(monitor_dir) / "vector")
        venv: VecEnv = VecMonitor(GymnasiumVecEnv(vector), filename=filename)
        venv.seed(seed)
        return venv
    return make_vec_env(
        cfg.env_id,
        n_envs=n_envs,
        seed=seed,
        env_kwargs=cfg.env_kwargs,
        monitor_dir=None if monitor_dir is None else str(monitor_dir),
        wrapper_class=import_wrappers(cfg.env_wrapper),
    )


def normalize_kwargs(cfg: AlgoConfig) -> dict[str, Any]:
    """VecNormalize arguments; like rl_zoo3, the discount is the algorithm's ``gamma``."""
    assert cfg.normalize is not None
    kwargs = dict(cfg.normalize)
    if "gamma" in cfg.algo_kwargs:
        kwargs["gamma"] = cfg.algo_kwargs["gamma"]
    return kwargs


# --------------------------------------------------------------------------------------------
# 3. callbacks: checkpoints that are never half-written, best model, learning curve
# --------------------------------------------------------------------------------------------


class AtomicCheckpoint(BaseCallback):
    """Save model (+ replay buffer, + VecNormalize stats) every ``save_freq`` calls.

    Each file is written to a temporary name and renamed; ``latest.json``, which names the
    files of the newest checkpoint, is written last. A run killed mid-save therefore leaves the
    previous checkpoint as "latest", never a corrupt one. Only the newest ``keep`` are kept.
    """

    def __init__(
        self,
        save_freq: int,
        folder: Path,
        *,
        keep: int = 2,
        settings: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        self.save_freq = max(int(save_freq), 1)
        self.folder = Path(folder)
        self.keep = keep
        #: what the model was built with (:func:`run_settings`), stored with every checkpoint
        self.settings = settings

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            self.save()
        return True

    def save(self) -> Path:
        assert self.model is not None
        steps = self.model.num_timesteps
        entry: dict[str, Any] = {"timesteps": steps, "model": f"step_{steps}.zip"}
        if self.settings is not None:
            entry["settings"] = self.settings
        with atomic_path(self.folder / entry["model"], suffix=".zip") as tmp:
            self.model.save(tmp)
        if hasattr(self.model, "replay_buffer") and self.model.replay_buffer is not None:
            entry["replay_buffer"] = f"step_{steps}_replay_buffer.pkl"
            with atomic_path(self.folder / entry["replay_buffer"], suffix=".pkl") as tmp:
                self.model.save_replay_buffer(tmp)  # type: ignore[attr-defined]
        vecnorm = self.model.get_vec_normalize_env()
        if vecnorm is not None:
            entry["vecnormalize"] = f"step_{steps}_vecnormalize.pkl"
            with atomic_path(self.folder / entry["vecnormalize"]) as tmp:
                vecnorm.save(str(tmp))
        history = read_checkpoints(self.folder)
        history = [h for h in history if h["timesteps"] != steps] + [entry]
        for old in history[: -self.keep]:
            for name in _checkpoint_files(old):
                (self.folder / name).unlink(missing_ok=True)
        atomic_write_json(self.folder / "latest.json", {"checkpoints": history[-self.keep :]})
        return self.folder / entry["model"]


def read_checkpoints(folder: Path) -> list[dict[str, Any]]:
    """The checkpoints listed in ``folder/latest.json``, oldest first ([] if none).

    A file that is not such a list (edited by hand, or not written by ``medrob train``) raises
    a one-line InvalidArgumentError (it is written atomically, so a killed run never leaves
    half of it)."""
    path = Path(folder) / "latest.json"
    if not path.is_file():
        return []
    try:
        history = json.loads(path.read_text(encoding="utf-8"))["checkpoints"]
        if not all(
            isinstance(h["timesteps"], int) and isinstance(h["model"], str) for h in history
        ):
            raise TypeError("an entry without an integer 'timesteps' and a 'model' file name")
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        why = f"{type(exc).__name__}: {exc}" if not isinstance(exc, KeyError) else f"no key {exc}"
        raise InvalidArgumentError(
            f"{path}: not medrob train's list of checkpoints ({' '.join(why.split())}); restore "
            f"it, or remove the run folder {Path(folder).parent} to start the run again"
        ) from None
    return list(history)


class SeededEval(EvalCallback):
    """EvalCallback that runs the *same* episodes at every evaluation.

    The eval env is reseeded before each evaluation, so the learning curve compares the policy
    on identical episodes (breathing patterns, plants) instead of on new random ones each time.
    """

    def __init__(self, eval_env: VecEnv, *, eval_seed: int, **kwargs: Any) -> None:
        super().__init__(eval_env, **kwargs)
        self.eval_seed = eval_seed

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.eval_seed)
        return super()._on_step()


class SaveBest(BaseCallback):
    """Called by EvalCallback on a new best mean return: save the policy atomically."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = Path(path)

    def _on_step(self) -> bool:
        assert self.model is not None
        with atomic_path(self.path, suffix=".zip") as tmp:
            self.model.save(tmp)
        return True


def restore_curve(callback: EvalCallback, npz: Path) -> None:
    """On resume: continue the learning curve (and the best score) of the earlier run."""
    if not npz.is_file():
        return
    with np.load(npz) as data:
        callback.evaluations_timesteps = [int(t) for t in data["timesteps"]]
        callback.evaluations_results = [list(map(float, r)) for r in data["results"]]
        callback.evaluations_length = [list(map(int, n)) for n in data["ep_lengths"]]
    if callback.evaluations_results:
        callback.best_mean_reward = max(float(np.mean(r)) for r in callback.evaluations_results)


def plot_curve(npz: Path, png: Path, title: str) -> None:
    """The learning curve: mean ± std periodic evaluation return against env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with np.load(npz) as data:
        t, results = data["timesteps"], data["results"]
    mean, std = results.mean(axis=1), results.std(axis=1)
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    ax.plot(t, mean, marker="o", ms=3)
    ax.fill_between(t, mean - std, mean + std, alpha=0.25)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"evaluation return (mean ± std, {results.shape[1]} ep.)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(png, suffix=".png") as tmp:
        fig.savefig(tmp)
    plt.close(fig)


# --------------------------------------------------------------------------------------------
# 4. the run
# --------------------------------------------------------------------------------------------


def library_versions() -> dict[str, str]:
    """The versions that matter to reproduce an agent."""
    import importlib.metadata as md

    versions = {"python": platform.python_version(), "medrob_gym": medrob_gym.__version__}
    for dist in ("stable_baselines3", "sb3_contrib", "torch", "gymnasium", "numpy", "mujoco"):
        try:
            versions[dist] = md.version(dist)
        except md.PackageNotFoundError:
            continue
    return versions


def _build_or_resume(
    args: Args, cfg: AlgoConfig, venv: VecEnv, folder: Path, last: dict[str, Any] | None
) -> tuple[BaseAlgorithm, VecEnv]:
    """A new model, or (``last``: the checkpoint to resume) the checkpoint's."""
    ckpt_dir = folder / "checkpoints"
    algo_cls = algo_class(args.algo)
    if last is not None:
        if "vecnormalize" in last:
            venv = VecNormalize.load(str(ckpt_dir / last["vecnormalize"]), venv)
        venv = _maybe_stack(cfg, venv)
        model = algo_cls.load(ckpt_dir / last["model"], env=venv, device=args.device)
        if "replay_buffer" in last:
            model.load_replay_buffer(ckpt_dir / last["replay_buffer"])  # type: ignore[attr-defined]
        print(f"resuming from {ckpt_dir / last['model']} at {model.num_timesteps} steps")
        return model, venv
    return _new_model(args, cfg, venv, verbose=args.verbose, tensorboard_log=str(folder / "tb"))


def _checkpoint_files(entry: dict[str, Any]) -> list[str]:
    return [entry[k] for k in ("model", "replay_buffer", "vecnormalize") if k in entry]


def resumable_checkpoint(ckpt_dir: Path) -> dict[str, Any]:
    """The newest checkpoint listed in ``ckpt_dir/latest.json`` whose files are all there (a
    note when that is not the newest one); InvalidArgumentError if there is none."""
    history = read_checkpoints(ckpt_dir)
    if not history:
        raise InvalidArgumentError(
            f"resume: no checkpoint in {ckpt_dir} (start without --resume first)"
        )
    missing = [
        [f for f in _checkpoint_files(entry) if not (ckpt_dir / f).is_file()] for entry in history
    ]
    whole = [entry for entry, gone in zip(history, missing, strict=True) if not gone]
    if not whole:
        raise InvalidArgumentError(
            f"resume: the files of the checkpoints listed in {ckpt_dir / 'latest.json'} are "
            f"missing (e.g. {missing[-1][0]}); the run cannot be resumed: remove "
            f"{ckpt_dir.parent} and start it again"
        )
    if missing[-1]:
        print(
            f"note: the newest checkpoint ({history[-1]['timesteps']} steps) is missing "
            f"{', '.join(missing[-1])}; resuming from the one at {whole[-1]['timesteps']} steps"
        )
    return whole[-1]


def run_settings(cfg: AlgoConfig, n_envs: int, native: bool) -> dict[str, Any]:
    """What a run's model and envs are built from, as JSON (stored with each checkpoint):
    ``--resume`` refuses a command whose settings differ (the loaded model would keep the
    checkpoint's, while the new agent's metadata would show the command's)."""
    settings = {
        "policy": cfg.policy,
        "algo_kwargs": cfg.algo_kwargs,
        "env_kwargs": cfg.env_kwargs,
        "env_wrapper": cfg.env_wrapper,
        "normalize": cfg.normalize,
        "frame_stack": cfg.frame_stack,
        "noise": [cfg.noise_type, cfg.noise_std],
        "n_envs": n_envs,
        "vec_env": "native" if native else "dummy",
    }
    return dict(json.loads(json.dumps(settings, sort_keys=True, default=str)))


def check_resume_settings(entry: dict[str, Any], settings: dict[str, Any], run: Path) -> None:
    """InvalidArgumentError when checkpoint ``entry`` (of the run folder ``run``) was made with
    other :func:`run_settings` than ``settings`` (checkpoints of older versions store none: not
    checked)."""
    stored = entry.get("settings")
    if not isinstance(stored, dict) or stored == settings:
        return
    diffs = []
    for key in sorted(set(stored) | set(settings)):
        old, new = stored.get(key), settings.get(key)
        if old == new:
            continue
        if isinstance(old, dict) and isinstance(new, dict):
            for k in sorted(set(old) | set(new)):
                if old.get(k) != new.get(k):
                    diffs.append(f"{k}: {old.get(k, '(unset)')!r} -> {new.get(k, '(unset)')!r}")
        else:
            diffs.append(f"{key}: {old!r} -> {new!r}")
    shown = "; ".join(diffs[:4]) + ("; ..." if len(diffs) > 4 else "")
    raise InvalidArgumentError(
        f"resume: the run in {run} was made with other settings than this command's ({shown}); "
        "resume it with its own (the same --n-envs, --vec-env, --config and --hyperparams), or "
        "start a new run (another --out or --seed)"
    )


def _new_model(
    args: Args, cfg: AlgoConfig, venv: VecEnv, **extra: Any
) -> tuple[BaseAlgorithm, VecEnv]:
    """A fresh model on ``venv`` (wrapped in VecNormalize, then VecFrameStack, if the config
    says so)."""
    if cfg.normalize is not None:
        venv = VecNormalize(venv, **normalize_kwargs(cfg))
    venv = _maybe_stack(cfg, venv)
    # a config's `device` key wins over Args.device (passing both would be a TypeError)
    kwargs = {"seed": args.seed, "device": args.device, **model_kwargs(cfg, venv), **extra}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = algo_class(args.algo)(cfg.policy, venv, **kwargs)
    note = _batch_note(model)
    if note is not None:
        print(note)
    for w in caught:
        # SB3's warning for a batch_size past the rollout reads "after every 0 untruncated
        # mini-batches, there will be a truncated mini-batch of size ...": the note says it
        if note is None or not str(w.message).startswith("You have specified a mini-batch"):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
    return model, venv


def _batch_note(model: BaseAlgorithm) -> str | None:
    """What a ``batch_size`` larger than the rollout does (PPO, RecurrentPPO), or None: each
    epoch then trains on one mini-batch, the whole rollout, so the size asked for is never
    used (SB3 only warns, in words that do not say so)."""
    batch = getattr(model, "batch_size", None)
    if not isinstance(model, OnPolicyAlgorithm) or not isinstance(batch, int):
        return None
    size, how = _collect_size(model)
    if size is None or batch <= size:
        return None
    return (
        f"note: batch_size {batch} is larger than the rollout ({how}): {type(model).__name__} "
        f"trains each epoch on one mini-batch of {size} steps, not {batch} (pass "
        f"--hyperparams batch_size={size} to say so, or a larger --n-envs or n_steps for "
        f"mini-batches of {batch})"
    )


def _maybe_stack(cfg: AlgoConfig, venv: VecEnv) -> VecEnv:
    """``VecFrameStack(venv, frame_stack)`` if the config stacks frames (rl_zoo3 stacks after
    normalising, as here); flat observations only (what the agent file's policy can rebuild)."""
    if cfg.frame_stack is None:
        return venv
    _check_stackable(cfg, venv)
    return VecFrameStack(venv, cfg.frame_stack)


def _check_stackable(cfg: AlgoConfig, venv: VecEnv) -> None:
    """A config's ``frame_stack`` needs a flat observation (else a one-line error)."""
    if cfg.frame_stack is None:
        return
    shape = venv.observation_space.shape
    if shape is None or len(shape) != 1:
        raise InvalidArgumentError(
            f"{cfg.path}: {cfg.section}: frame_stack needs a flat (1-D Box) observation; "
            f"{cfg.env_id} has shape {shape} (remove frame_stack)"
        )


def _n_envs(args: Args, cfg: AlgoConfig) -> int:
    return check_int(cfg.n_envs if args.n_envs is None else args.n_envs, "n_envs", minimum=1)


def folderless_logger(verbose: int = 0) -> Logger:
    """An SB3 logger that writes to stdout (``verbose`` > 0) or nowhere, and creates no folder.

    Without one, every ``model.learn()`` of a model that has no ``tensorboard_log`` makes an
    empty ``SB3-<date>`` folder in the system's temporary directory (SB3's ``configure()``
    creates it even when nothing is written there): one per call, hundreds in a benchmark run.
    """
    return Logger(folder=None, output_formats=[HumanOutputFormat(sys.stdout)] if verbose else [])


def build_model(args: Args) -> BaseAlgorithm:
    """The untrained model ``train(args)`` starts from (for tests and notebooks).

    It logs as ``args.verbose`` says, to stdout only (:func:`folderless_logger`); call
    ``model.set_logger(...)`` for TensorBoard or CSV logs.
    """
    cfg = resolve_config(args)
    n_envs = _n_envs(args, cfg)
    check_train_seed(args.seed, n_envs)
    torch.set_num_threads(args.torch_threads)
    native = native_vector_env(cfg, args.vec_env)
    venv = make_envs(cfg, n_envs, args.seed, None, native=native)
    model = _new_model(args, cfg, venv, verbose=args.verbose)[0]
    model.set_logger(folderless_logger(args.verbose))
    return model


def train(args: Args, *, show_notes: bool = True) -> TrainResult:
    """Train, evaluate and save one agent as ``args`` says; return where it went.

    Prints the config's notes first (a ``--hyperparams`` mapping that replaced the block's,
    naming the keys dropped), while the run can still be stopped; ``show_notes=False`` leaves
    them to the caller (``medrob tune`` shows them once per study, from
    ``resolve_config(args).notes``)."""
    # -- config and run folder: everything that can be checked is, before the folder is made
    cfg = resolve_config(args)
    for note in cfg.notes if show_notes else ():
        print(note)
    timesteps = cfg.n_timesteps if args.timesteps is None else args.timesteps
    timesteps = check_int(timesteps, "timesteps", minimum=1)
    n_envs = _n_envs(args, cfg)
    check_train_seed(args.seed, n_envs)  # numpy and gymnasium take 0 ... 2**32 - 1
    for key in ("eval_freq", "eval_episodes", "checkpoint_freq"):
        check_int(getattr(args, key), key, minimum=1)
    native = native_vector_env(cfg, args.vec_env)  # a bad --vec-env
    check_residual(args.env_id, cfg.env_wrapper)  # a bad residual base or scale
    folder = run_dir(args, cfg)
    _check_run_folder(folder, args.resume)  # another run's files; --resume without checkpoint
    settings = run_settings(cfg, n_envs, native)  # stored with every checkpoint
    resume_from = None
    if args.resume:  # the checkpoint's model keeps its settings: a changed one is refused
        resume_from = resumable_checkpoint(folder / "checkpoints")
        check_resume_settings(resume_from, settings, folder)
    if args.export is not None and Path(args.export).exists() and not Path(args.export).is_dir():
        raise InvalidArgumentError(f"export: {args.export} is a file; give a folder")
    eval_seed = args.seed + PERIODIC_EVAL_OFFSET  # periodic evaluations: not the final's seeds
    # the env for the periodic evaluations, made first: it checks the env_kwargs (values too),
    # the wrappers and frame_stack without leaving a run folder behind. It has the same wrapper
    # stack as the training envs (VecNormalize syncs its statistics along it).
    eval_venv: VecEnv = make_envs(cfg, 1, eval_seed, None, native=native)
    try:
        _check_stackable(cfg, eval_venv)
        created = _make_run_folder(folder)
    except BaseException:
        eval_venv.close()
        raise
    try:
        return _train_in_folder(
            args, cfg, folder, timesteps, n_envs, native, eval_venv, settings, resume_from
        )
    except BaseException:
        # a fresh run that failed (or was interrupted) before its first checkpoint cannot be
        # resumed: remove what it wrote, so that the same command can simply be run again
        if not args.resume and not read_checkpoints(folder / "checkpoints"):
            _remove_failed_run(folder, created)
        raise


def _check_run_folder(folder: Path, resume: bool) -> None:
    """A fresh run needs a run folder without another run's files (:data:`RUN_FILES`): a
    finished run, an interrupted one (with or without checkpoints); ``resume`` needs a
    checkpoint. Else a one-line InvalidArgumentError saying what to do; nothing is deleted."""
    ckpt_dir = folder / "checkpoints"
    history = read_checkpoints(ckpt_dir)
    found = [n for n in RUN_FILES if os.path.lexists(folder / n)]
    if resume:
        if history:
            return
        if found:
            raise InvalidArgumentError(
                f"resume: no checkpoint in {ckpt_dir}: the run in {folder} stopped before its "
                f"first checkpoint (it holds {', '.join(found)}) and cannot be resumed; remove "
                "the folder and start without --resume, or pass another --out / --seed"
            )
        raise InvalidArgumentError(
            f"resume: no checkpoint in {ckpt_dir} (start without --resume first)"
        )
    if (folder / "agent.zip").exists():
        raise InvalidArgumentError(
            f"out: {folder} already holds a finished run; pass --resume to continue it, or "
            "another --out / --seed"
        )
    if history:
        raise InvalidArgumentError(
            f"out: {folder} holds an unfinished run (last checkpoint at "
            f"{history[-1]['timesteps']} steps, no agent.zip); pass --resume to continue it, "
            "or remove the folder / pass another --out or --seed"
        )
    if found:
        raise InvalidArgumentError(
            f"out: {folder} holds files of an earlier run that stopped before its first "
            f"checkpoint ({', '.join(found)}), which cannot be resumed; remove the folder, or "
            "pass another --out or --seed"
        )


def _make_run_folder(folder: Path) -> list[Path]:
    """Create ``folder`` (and its missing parents); return the folders created, outermost first."""
    created: list[Path] = []
    p = folder
    while not os.path.lexists(p) and p.parent != p:
        created.append(p)
        p = p.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidArgumentError(f"out: cannot create {folder} ({exc.strerror})") from exc
    return created[::-1]


def _remove_failed_run(folder: Path, created: list[Path]) -> None:
    """Undo a fresh run that stopped before its first checkpoint: remove its files
    (:data:`RUN_FILES`; :func:`_check_run_folder` made sure none was there before), then the
    folders this call created, innermost first, as far as they are empty (a user's file in
    one keeps it and its parents)."""
    for name in RUN_FILES:
        path = folder / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        elif os.path.lexists(path):
            path.unlink(missing_ok=True)
    for path in reversed(created):
        try:
            path.rmdir()
        except OSError:  # not empty (another process wrote there) or gone: keep the rest
            break


def _collect_size(model: BaseAlgorithm) -> tuple[int | None, str]:
    """The env steps ``model`` collects between two updates (None: whole episodes) and how
    that size comes about, for the notes."""
    n_envs = model.n_envs
    if isinstance(model, OnPolicyAlgorithm):
        total = n_envs * model.n_steps
        return total, f"n_envs × n_steps = {n_envs} × {model.n_steps} = {total} steps"
    freq = getattr(model, "train_freq", None)
    if freq is not None and freq.unit == TrainFrequencyUnit.STEP:
        total = n_envs * freq.frequency
        return total, f"n_envs × train_freq = {n_envs} × {freq.frequency} = {total} steps"
    if freq is not None:
        return None, f"{freq.frequency} episode(s) in each of the n_envs = {n_envs} envs"
    return n_envs, f"a step of each of the n_envs = {n_envs} envs"


def _rollout_note(model: BaseAlgorithm, requested: int) -> str | None:
    """Why a run trained more than ``requested`` steps (SB3 collects whole rollouts), or None."""
    trained = int(model.num_timesteps)
    if trained <= requested:
        return None
    return (
        f"note: trained {trained} steps, not the {requested} asked for: {type(model).__name__} "
        f"collects whole rollouts of {_collect_size(model)[1]} (ask for a multiple of it)"
    )


def _idle_note(model: BaseAlgorithm, total: int) -> str | None:
    """Why ``model.learn`` up to ``total`` steps (from ``model.num_timesteps``) would change no
    weight, or None.

    Stable-baselines3 sets the learning rate before each update from the steps done *after*
    the rollout (``1 - steps / total``), so with a schedule that ends at 0 (``lin_<x>``) the
    update of the last rollout uses a rate of 0; a run whose first update is its last one
    learns nothing. Off-policy agents do not update before ``learning_starts`` steps.
    """
    size, how = _collect_size(model)
    start = int(model.num_timesteps)
    if size is None or total <= start:
        return None
    last = start + -(-(total - start) // size) * size  # SB3 stops after the rollout past total
    first = start + size
    learning_starts = getattr(model, "learning_starts", None)
    if learning_starts is not None and first <= learning_starts:  # off-policy: updates after it
        first = start + ((learning_starts - start) // size + 1) * size
    if first > last:
        return (
            f"note: this run made no update: {type(model).__name__} learns only after "
            f"learning_starts = {learning_starts} steps, and it ends at {last}; ask for more "
            "--timesteps"
        )
    rate = float(model.lr_schedule(1.0 - first / total))
    if rate == 0.0:
        return (
            f"note: this run learned nothing: its only update, after the rollout of {how}, "
            "comes at the end of the learning-rate schedule, which is 0 there "
            "(stable-baselines3 sets the rate from the steps done before each update); ask for "
            "more --timesteps (several rollouts), or a constant learning_rate"
        )
    return None


def _train_in_folder(
    args: Args,
    cfg: AlgoConfig,
    folder: Path,
    timesteps: int,
    n_envs: int,
    native: bool,
    eval_venv: VecEnv,
    settings: dict[str, Any],
    resume_from: dict[str, Any] | None = None,
) -> TrainResult:
    """The run, once :func:`train` has checked its arguments and made its folder."""
    name = agent_name(args.algo, cfg.env_wrapper)  # ppo, or ppo-residual
    eval_seed = args.seed + PERIODIC_EVAL_OFFSET
    torch.set_num_threads(args.torch_threads)

    # -- environments (training; the periodic evaluation's is made by train())
    venv = make_envs(cfg, n_envs, args.seed, folder / "monitor", native=native)
    model, venv = _build_or_resume(args, cfg, venv, folder, resume_from)
    vecnorm = unwrap_vec_normalize(venv)
    if vecnorm is not None:
        eval_venv = VecNormalize(eval_venv, training=False, norm_reward=False)
    eval_venv = _maybe_stack(cfg, eval_venv)

    # -- callbacks: periodic evaluation (+ best model), checkpoints
    eval_cb = SeededEval(
        eval_venv,
        eval_seed=eval_seed,
        n_eval_episodes=args.eval_episodes,
        eval_freq=max(args.eval_freq // n_envs, 1),
        log_path=str(folder / "eval"),
        deterministic=True,
        callback_on_new_best=SaveBest(folder / "best.zip"),
        verbose=0,
    )
    if args.resume:
        restore_curve(eval_cb, folder / "eval" / "evaluations.npz")
    checkpoint = AtomicCheckpoint(
        max(args.checkpoint_freq // n_envs, 1),
        folder / "checkpoints",
        settings=settings,
    )

    # -- learn
    remaining = timesteps - model.num_timesteps
    notes = [_idle_note(model, timesteps)]
    if remaining <= 0:  # --resume of a run that has its --timesteps already
        notes.append(
            f"note: nothing to train: the run is at {model.num_timesteps} steps and --timesteps "
            f"is the total ({timesteps}); pass a larger --timesteps to train more"
        )
    else:
        model.learn(
            remaining,
            callback=CallbackList([eval_cb, checkpoint]),
            tb_log_name=args.algo,
            reset_num_timesteps=not args.resume,
            progress_bar=args.progress_bar,
        )
        notes.append(_rollout_note(model, timesteps))
    note = "\n".join(n for n in notes if n is not None) or None
    checkpoint.init_callback(model)
    checkpoint.save()

    # -- final evaluation on fixed seeds, then the agent file with its metadata
    normalizer = None
    if vecnorm is not None:
        rms: Any = vecnorm.obs_rms  # a RunningMeanStd (a dict only for Dict observation spaces)
        normalizer = ObsNormalizer(
            np.asarray(rms.mean, dtype=np.float64),
            np.asarray(rms.var, dtype=np.float64),
            float(vecnorm.clip_obs),
            float(vecnorm.epsilon),
        )
    evaluation = evaluate_policy_fn(
        sb3_policy(model, normalizer, cfg.frame_stack),
        args.env_id,
        episodes=args.eval_episodes,
        seed=EVAL_SEED,
        env_kwargs=cfg.env_kwargs,
        env_wrapper=cfg.env_wrapper,
    )
    metadata = {
        "format": METADATA_FORMAT,
        "algo": args.algo,
        "name": name,
        "env_id": args.env_id,
        "seed": args.seed,
        "timesteps": int(model.num_timesteps),
        "n_envs": n_envs,
        "vec_env": "native" if native else "dummy",
        "config_file": _shown_path(cfg.path),
        "config_section": cfg.section,
        "config": cfg.raw,
        "hyperparams_overrides": dict(args.hyperparams),
        "env_kwargs": cfg.env_kwargs,
        "env_wrapper": cfg.env_wrapper,
        "obs_normalization": None if normalizer is None else normalizer.as_dict(),
        "frame_stack": cfg.frame_stack,
        "evaluation": evaluation.as_dict(),
        "library_versions": library_versions(),
        "command": shlex.join(sys.argv),
        "created_utc": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    model.medrob_metadata = metadata  # type: ignore[attr-defined]  # saved in the zip's data
    agent_path = folder / "agent.zip"
    with atomic_path(agent_path, suffix=".zip") as tmp:
        model.save(tmp)
        deflate_zip(tmp)
    atomic_write_json(metadata_path(agent_path), metadata)
    npz = folder / "eval" / "evaluations.npz"
    if npz.is_file():
        plot_curve(npz, folder / "eval" / "curve.png", f"{args.algo.upper()} on {args.env_id}")
    if args.export is not None:
        export_agent(folder, Path(args.export) / f"{name}-{env_slug(args.env_id)}")
    venv.close()
    eval_venv.close()
    return TrainResult(
        folder,
        agent_path,
        int(model.num_timesteps),
        evaluation,
        metadata,
        model,
        requested_timesteps=timesteps,
        note=note,
    )


def _shown_path(path: str) -> str:
    """``configs/ppo.yml`` for a shipped config (not this machine's absolute path)."""
    file = Path(path).resolve()
    if file.parent == CONFIG_DIR.resolve():
        return f"configs/{file.name}"
    return str(path)


def export_agent(folder: Path, stem: Path) -> None:
    """Copy ``agent.zip``, ``agent.json`` and ``eval/curve.png`` of a run to ``stem.*``."""
    for src, suffix in (("agent.zip", ".zip"), ("agent.json", ".json"), ("eval/curve.png", ".png")):
        if (folder / src).is_file():
            atomic_write_bytes(stem.with_suffix(suffix), (folder / src).read_bytes())
