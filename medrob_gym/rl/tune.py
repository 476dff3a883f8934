"""Tune an algorithm's hyperparameters on the **train split** with an optuna study.

``medrob tune`` (:mod:`medrob_gym.commands.tune`) samples hyperparameters from the algorithm's
search space (:data:`SPACES`, trimmed from rl-baselines3-zoo's samplers), trains one agent per
trial with :func:`medrob_gym.rl.train.train` — the same code path, config checks and
``split="train"`` injection as ``medrob train`` — and scores it by the training run's own final
evaluation: ``eval_episodes`` episodes seeded ``EVAL_SEED, EVAL_SEED + 1, ...`` of the train
split (episodes the training never reset to). The test split is never touched, so the tuned
block can be committed to ``configs/`` and scored by the leaderboard on ``split="test"``.

The objective is the mean episode return (maximised) or, with ``metric``, the mean of one
``episode_metrics()`` key (minimised, e.g. ``itae`` for PIDTuning, ``rmse_mm`` for Tracking).

A ``metric`` is checked against the env's ``episode_metrics()`` keys before anything is
trained or written. Ctrl-C (KeyboardInterrupt) ends the running trial quietly: it is recorded
as pruned (``interrupted`` in the summary), its ``trial-<n>/`` folder is removed, and
KeyboardInterrupt is raised once the study is stopped; the same command resumes the study
and runs the missing trials as new ones. A trial's reported parameters are the trained ones:
PPO's sampled ``batch_size`` is capped at the rollout's size ``n_steps * n_envs``, and the
summaries show the capped value (``sampled`` in summary.json keeps optuna's draw).

A study lives in one folder::

    study.db          optuna's SQLite storage: resumable, and a second ``medrob tune`` on the
                      same folder adds a parallel worker (a killed trial stays "RUNNING" in
                      the table and is not counted; the resumed study samples a new one)
    trial-<n>/        the training run of trial n (agent, metadata, learning curve)
    summary.json      every trial (state, value, params as trained, wall time), the best trial
    summary.md        and the parameter importances, rewritten atomically after each trial
    best.yml          the best trial's config block, ready to paste into configs/<algo>.yml

Optuna's TPE sampler is seeded with ``seed`` plus the number of trials the study already has
(so a second worker does not repeat the first one's start-up trials), and every trial trains
with ``seed``; a fresh study run by one worker proposes the same sequence of trials again.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml

from medrob_gym._validation import check_choice, check_int
from medrob_gym.errors import ConfigError, InvalidArgumentError
from medrob_gym.io import atomic_write_json, atomic_write_text

__all__ = [
    "SPACES",
    "TuneArgs",
    "TuneResult",
    "env_metric_names",
    "sample_params",
    "trained_params",
    "tune",
]

#: the optuna study's name inside ``study.db``
STUDY_NAME = "medrob-tune"

# A search space is a function of an optuna ``Trial`` returning config-block overrides. The
# ranges follow rl-baselines3-zoo's ``hyperparams_opt.py`` (sample_ppo_params,
# sample_sac_params, ...), trimmed to what fits a 2-core machine; they are written out here
# because rl_zoo3's samplers return SB3 constructor arguments (with objects such as activation
# classes) rather than blocks of our checked YAML format.
_NET_ARCHS = {"small": [64, 64], "medium": [128, 128], "large": [256, 256]}


def _ppo(trial: Any, n_envs: int) -> dict[str, Any]:
    n_steps = trial.suggest_categorical("n_steps", [16, 32, 64, 128, 256])
    batch_size = trial.suggest_categorical("batch_size", [32, 64, 128, 256])
    net = trial.suggest_categorical("net_arch", list(_NET_ARCHS))
    return {
        "n_steps": n_steps,
        # SB3 needs batch_size <= n_steps * n_envs (the rollout buffer's size)
        "batch_size": min(batch_size, n_steps * n_envs),
        "n_epochs": trial.suggest_categorical("n_epochs", [5, 10, 20]),
        "gamma": trial.suggest_categorical("gamma", [0.9, 0.95, 0.98, 0.99]),
        "gae_lambda": trial.suggest_categorical("gae_lambda", [0.8, 0.9, 0.95, 0.98]),
        "learning_rate": trial.suggest_float("learning_rate", 3e-5, 3e-3, log=True),
        "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
        "ent_coef": trial.suggest_float("ent_coef", 1e-8, 1e-2, log=True),
        "policy_kwargs": {"net_arch": _NET_ARCHS[net]},
    }


def _ppo_lstm(trial: Any, n_envs: int) -> dict[str, Any]:
    """PPO's space and the LSTM's width (rl_zoo3's sample_ppo_lstm_params, trimmed)."""
    params = _ppo(trial, n_envs)
    lstm = trial.suggest_categorical("lstm_hidden_size", [16, 32, 64, 128])
    params["policy_kwargs"] = {**params["policy_kwargs"], "lstm_hidden_size": lstm}
    return params


def _a2c(trial: Any, n_envs: int) -> dict[str, Any]:
    net = trial.suggest_categorical("net_arch", list(_NET_ARCHS))
    return {
        "n_steps": trial.suggest_categorical("n_steps", [5, 8, 16, 32, 64]),
        "gamma": trial.suggest_categorical("gamma", [0.9, 0.95, 0.98, 0.99]),
        "gae_lambda": trial.suggest_categorical("gae_lambda", [0.8, 0.9, 0.95, 1.0]),
        "learning_rate": trial.suggest_float("learning_rate", 3e-5, 3e-3, log=True),
        "ent_coef": trial.suggest_float("ent_coef", 1e-8, 1e-2, log=True),
        "policy_kwargs": {"net_arch": _NET_ARCHS[net]},
    }


def _off_policy(trial: Any, n_envs: int) -> dict[str, Any]:
    net = trial.suggest_categorical("net_arch", list(_NET_ARCHS))
    return {
        "gamma": trial.suggest_categorical("gamma", [0.9, 0.95, 0.98, 0.99]),
        "learning_rate": trial.suggest_float("learning_rate", 3e-5, 3e-3, log=True),
        "batch_size": trial.suggest_categorical("batch_size", [64, 128, 256]),
        "tau": trial.suggest_categorical("tau", [0.005, 0.01, 0.02]),
        "learning_starts": trial.suggest_categorical("learning_starts", [1000, 5000, 10000]),
        "policy_kwargs": {"net_arch": _NET_ARCHS[net]},
    }


#: algorithm -> its search space (a function of an optuna Trial and n_envs -> block overrides)
SPACES: dict[str, Callable[[Any, int], dict[str, Any]]] = {
    "ppo": _ppo,
    "ppo_lstm": _ppo_lstm,
    "a2c": _a2c,
    "sac": _off_policy,
    "td3": _off_policy,
}


def sample_params(algo: str, trial: Any, n_envs: int) -> dict[str, Any]:
    """The config-block overrides the search space of ``algo`` proposes for ``trial``."""
    return SPACES[check_choice(algo, "algo", tuple(SPACES))](trial, n_envs)


@dataclass
class TuneArgs:
    """Everything ``medrob tune`` can be told (one field per command-line option)."""

    algo: str = "ppo"
    """the algorithm whose hyperparameters are searched: ppo, ppo_lstm, a2c, sac or td3"""
    env_id: str = "MedRob/PIDTuning-v0"
    """the environment id (trained and evaluated on ``split="train"`` when it has splits)"""
    trials: int = 10
    """complete trials the study should have (a resumed study runs only the missing ones)"""
    timesteps: int = 50_000
    """env steps of each trial's training (usually less than the final budget)"""
    seed: int = 0
    """seeds optuna's TPE sampler and every trial's training"""
    eval_episodes: int = 20
    """train-split evaluation episodes that score a trial"""
    metric: str | None = None
    """minimise the mean of this ``episode_metrics()`` key; None: maximise the mean return"""
    n_envs: int | None = None
    """parallel training envs; None: the config's ``n_envs``"""
    vec_env: str = "auto"
    """``auto``, ``native`` or ``dummy``, as for ``medrob train``"""
    config: Path | None = None
    """the hyperparameter file whose block is the starting point; None: ``configs/<algo>.yml``"""
    out: Path = Path("runs/tune")
    """the study folder (``study.db``, ``trial-<n>/``, ``summary.json``/``.md``, ``best.yml``)"""
    progress_bar: bool = True
    """show optuna's progress bar over the trials"""


@dataclass
class TuneResult:
    """What a study has found so far."""

    folder: Path
    complete: int
    best_value: float | None
    best_params: dict[str, Any]
    best_block: dict[str, Any] | None
    summary: dict[str, Any]


def _objective_of(args: TuneArgs, evaluation: Any) -> float:
    if args.metric is None:
        return float(evaluation.mean_return)
    if args.metric not in evaluation.metrics:
        raise _unknown_metric(args, evaluation.metrics)
    return float(evaluation.metrics[args.metric])


def _unknown_metric(args: TuneArgs, names: Any) -> InvalidArgumentError:
    known = ", ".join(sorted(names)) or "none"
    return InvalidArgumentError(
        f"metric: {args.env_id} has no episode metric {args.metric!r} (it has: {known})"
    )


def env_metric_names(cfg: Any) -> list[str]:
    """The ``episode_metrics()`` keys of the env a study's trials train on (``cfg``: their
    resolved config), read from the env just after a reset: every medrob env reports all its
    keys (NaN) before its first step. Empty for an env without ``episode_metrics``."""
    from medrob_gym.rl.evaluate import EVAL_SEED, make_eval_env

    env = make_eval_env(cfg.env_id, cfg.env_kwargs, cfg.env_wrapper)
    try:
        env.reset(seed=EVAL_SEED)
        episode_metrics = getattr(env.unwrapped, "episode_metrics", None)
        return sorted(episode_metrics()) if callable(episode_metrics) else []
    finally:
        env.close()


def trained_params(sampled: dict[str, Any], block: dict[str, Any]) -> dict[str, Any]:
    """A trial's parameters as trained: optuna's ``sampled`` values, with those the search
    space changed (PPO's batch_size capped at ``n_steps * n_envs``) taken from the trained
    config ``block``. Names such as ``net_arch`` (``policy_kwargs`` in the block) stay."""
    return {k: block.get(k, v) for k, v in sampled.items()}


def _storage(folder: Path) -> str:
    return f"sqlite:///{folder / 'study.db'}"


def _study_attrs(args: TuneArgs) -> dict[str, Any]:
    """What makes two runs the same study (a resumed study must match these)."""
    return {
        "algo": args.algo,
        "env_id": args.env_id,
        "timesteps": args.timesteps,
        "seed": args.seed,
        "eval_episodes": args.eval_episodes,
        "metric": args.metric,
        "n_envs": args.n_envs,
        "config": None if args.config is None else str(args.config),
    }


def _check_args(args: TuneArgs) -> None:
    check_choice(args.algo, "algo", tuple(SPACES))
    check_int(args.trials, "trials", minimum=1)
    check_int(args.timesteps, "timesteps", minimum=1)
    check_int(args.eval_episodes, "eval_episodes", minimum=1)
    if args.n_envs is not None:
        check_int(args.n_envs, "n_envs", minimum=1)


def tune(args: TuneArgs) -> TuneResult:
    """Run (or resume) the study ``args`` describes until it has ``args.trials`` complete trials."""
    import optuna
    from optuna.study import MaxTrialsCallback

    from medrob_gym.rl.train import Args, check_train_seed, resolve_config, train

    _check_args(args)
    base = resolve_config(Args(algo=args.algo, env_id=args.env_id, config=args.config))
    n_envs = base.n_envs if args.n_envs is None else args.n_envs
    # every trial trains with it (TPE's seed, seed + the trials already run, is far smaller
    # than the periodic evaluations' seed + 500000): a bad one before study.db is made
    check_train_seed(args.seed, n_envs)
    # a --metric the env lacks: refused before any training, and before study.db records it
    if args.metric is not None:
        names = env_metric_names(base)
        if args.metric not in names:
            raise _unknown_metric(args, names)
    folder = Path(args.out)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidArgumentError(f"out: cannot create {folder} ({exc.strerror})") from exc
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    direction: Literal["maximize", "minimize"] = "maximize" if args.metric is None else "minimize"
    storage = _storage(folder)
    # the sampler's seed is offset by the trials the study already has, so that a second worker
    # (or a resumed run) does not propose the same random start-up trials again; one worker on
    # a fresh folder draws from ``seed`` itself
    try:
        known = len(optuna.load_study(study_name=STUDY_NAME, storage=storage).trials)
    except KeyError:
        known = 0
    study = optuna.create_study(
        study_name=STUDY_NAME,
        storage=storage,
        sampler=optuna.samplers.TPESampler(seed=args.seed + known),
        direction=direction,
        load_if_exists=True,
    )
    attrs = _study_attrs(args)
    stored = study.user_attrs.get("args")
    if stored is None:
        study.set_user_attr("args", attrs)
    elif stored != attrs:
        diff = ", ".join(
            f"{k}: {stored.get(k)!r} -> {v!r}" for k, v in attrs.items() if stored.get(k) != v
        )
        raise InvalidArgumentError(
            f"out: {folder} holds a study with other settings ({diff}); resume it with the same "
            "options, or give another --out"
        )

    # a block's mapping the sampler replaces (policy_kwargs: the block's log_std_init dropped):
    # told once per study, not per trial, and as the sampler's doing (the user gave no
    # --hyperparams); each note by what it drops, whatever the draw put in its place
    shown: set[tuple[str, tuple[str, ...]]] = set()

    def objective(trial: optuna.Trial) -> float:
        try:
            return run_trial(trial)
        except KeyboardInterrupt:
            # Ctrl-C: raised from the objective, optuna logs "Trial n failed ... because of the
            # following error: KeyboardInterrupt()" and a traceback before the command's one
            # line. End the trial quietly instead: pruned (not complete, so a resumed study
            # runs a new trial in its place), without its partial run folder (trial numbers
            # are never reused); tune() raises KeyboardInterrupt once optimize() has returned
            interrupted.append(trial.number)
            trial.set_user_attr("interrupted", True)
            trial.study.stop()
            shutil.rmtree(folder / f"trial-{trial.number:03d}", ignore_errors=True)
            raise optuna.TrialPruned("interrupted") from None

    def run_trial(trial: optuna.Trial) -> float:
        params = sample_params(args.algo, trial, n_envs)
        trial_args = Args(
            algo=args.algo,
            env_id=args.env_id,
            timesteps=args.timesteps,
            seed=args.seed,
            n_envs=args.n_envs,
            vec_env=args.vec_env,
            config=args.config,
            hyperparams=params,
            out=folder / f"trial-{trial.number:03d}",
            eval_freq=args.timesteps,  # one periodic evaluation: the final one scores
            eval_episodes=args.eval_episodes,
            checkpoint_freq=args.timesteps,
            progress_bar=False,
        )
        for note in resolve_config(trial_args).notes:
            seen = (note.key, tuple(note.dropped))
            if seen not in shown:
                shown.add(seen)
                told = note.message(source="a trial's sampled")
                print(f"{told} (the sampled mapping replaces the block's, as in rl-zoo3)")
        start = time.perf_counter()
        result = train(trial_args, show_notes=False)
        trial.set_user_attr("wall_s", round(time.perf_counter() - start, 1))
        block = dict(result.metadata["config"])
        if result.metadata["env_kwargs"]:  # as trained: with the split train() injected
            block["env_kwargs"] = result.metadata["env_kwargs"]
        trial.set_user_attr("block", block)
        trial.set_user_attr("params", trained_params(trial.params, block))
        trial.set_user_attr("metrics", result.evaluation.metrics)
        trial.set_user_attr("mean_return", result.evaluation.mean_return)
        try:
            value = _objective_of(args, result.evaluation)
        except InvalidArgumentError as exc:  # a metric an episode lacked (checked before, on
            # a reset env): stop the study here and raise after it, as one line (raised from
            # the objective, optuna logged "Trial 0 failed" and a traceback before it)
            refused.append(exc)
            trial.study.stop()
            raise optuna.TrialPruned(str(exc)) from None
        if not math.isfinite(value):
            raise optuna.TrialPruned(f"objective {value} is not finite")
        return value

    def after_trial(study_: optuna.Study, _trial: Any) -> None:
        write_summary(study_, folder, args)

    done = _complete(study)
    refused: list[InvalidArgumentError] = []
    interrupted: list[int] = []
    if done < args.trials:
        study.optimize(
            objective,
            n_trials=args.trials - done,
            # several workers on one folder: stop every one when the study has enough
            callbacks=[
                after_trial,
                MaxTrialsCallback(args.trials, states=(optuna.trial.TrialState.COMPLETE,)),
            ],
            show_progress_bar=args.progress_bar,
            catch=(ConfigError,),
        )
    if interrupted:
        raise KeyboardInterrupt
    if refused:
        raise refused[0]
    summary = write_summary(study, folder, args)
    best = summary["best"]
    return TuneResult(
        folder=folder,
        complete=_complete(study),
        best_value=None if best is None else best["value"],
        best_params={} if best is None else best["params"],
        best_block=None if best is None else best["block"],
        summary=summary,
    )


def _complete(study: Any) -> int:
    import optuna

    return len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)))


def _importances(study: Any) -> dict[str, float]:
    """fANOVA parameter importances (optuna's default evaluator), empty below 3 trials."""
    import optuna

    if _complete(study) < 3:
        return {}
    try:
        imp = optuna.importance.get_param_importances(
            study, evaluator=optuna.importance.FanovaImportanceEvaluator(seed=0)
        )
    except (RuntimeError, ValueError):  # e.g. every trial scored the same
        return {}
    return {k: round(float(v), 4) for k, v in imp.items()}


def write_summary(study: Any, folder: Path, args: TuneArgs) -> dict[str, Any]:
    """Write ``summary.json``, ``summary.md`` and ``best.yml`` (atomically); return the summary."""
    import optuna

    trials = []
    for t in study.get_trials(deepcopy=False):
        trials.append(
            {
                "number": t.number,
                "state": t.state.name,
                "interrupted": bool(t.user_attrs.get("interrupted", False)),
                "value": t.value,
                "params": _params(t),
                "sampled": t.params,
                "wall_s": t.user_attrs.get("wall_s"),
                "mean_return": t.user_attrs.get("mean_return"),
                "metrics": t.user_attrs.get("metrics"),
            }
        )
    complete = [
        t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE
    ]
    best = None
    if complete:
        b = study.best_trial
        best = {
            "number": b.number,
            "value": b.value,
            "params": _params(b),
            "block": b.user_attrs.get("block"),
        }
    summary = {
        "study": _study_attrs(args),
        "objective": "mean return (maximised)"
        if args.metric is None
        else f"mean {args.metric} (minimised)",
        "split": "train split (episodes seeded 1 000 000, 1 000 001, ... of its stream)",
        "updated_utc": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "trials": trials,
        "best": best,
        "importances": _importances(study),
    }
    atomic_write_json(folder / "summary.json", summary)
    atomic_write_text(folder / "summary.md", summary_markdown(summary))
    if best is not None and best["block"] is not None:
        block = {args.env_id: best["block"]}
        text = (
            f"# best trial {best['number']} of the medrob tune study in {folder}\n"
            f"# objective: {summary['objective']} = {best['value']:.6g}\n"
            + yaml.safe_dump(json.loads(json.dumps(block)), sort_keys=False)
        )
        atomic_write_text(folder / "best.yml", text)
    return summary


def _params(trial: Any) -> dict[str, Any]:
    """The parameters ``trial`` trained with (a study written before they were recorded: the
    sampled ones)."""
    return dict(trial.user_attrs.get("params", trial.params))


def summary_markdown(summary: dict[str, Any]) -> str:
    """The study as Markdown: settings, the trials sorted best first, the importances."""
    s = summary["study"]
    lines = [
        f"# Hyperparameter study: {s['algo']} on {s['env_id']}",
        "",
        f"- objective: {summary['objective']} over {s['eval_episodes']} evaluation episodes "
        f"of the {summary['split']}",
        f"- {s['timesteps']:,} training steps per trial, seed {s['seed']} (TPE sampler and "
        "training)",
        "",
    ]
    trials = [t for t in summary["trials"] if t["state"] == "COMPLETE"]
    maximise = s["metric"] is None
    trials.sort(key=lambda t: -t["value"] if maximise else t["value"])
    if trials:
        keys = sorted({k for t in trials for k in t["params"]})
        lines.append("| trial | value | wall s | " + " | ".join(keys) + " |")
        lines.append("|---:|---:|---:|" + "---|" * len(keys))
        for t in trials:
            cells = [_cell(t["params"].get(k)) for k in keys]
            lines.append(
                f"| {t['number']} | {t['value']:.6g} | {t['wall_s']} | " + " | ".join(cells) + " |"
            )
        lines.append("")
    others = [t for t in summary["trials"] if t["state"] != "COMPLETE"]
    if others:
        lines.append(
            "Not complete: "
            + ", ".join(
                f"trial {t['number']} "
                f"({'interrupted' if t.get('interrupted') else t['state'].lower()})"
                for t in others
            )
        )
        lines.append("")
    if summary["importances"]:
        lines.append(
            f"Parameter importances (fANOVA over {len(trials)} trials): "
            + ", ".join(f"{k} {v:.2f}" for k, v in summary["importances"].items())
        )
        lines.append("")
    return "\n".join(lines)


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    return "" if v is None else str(v)
