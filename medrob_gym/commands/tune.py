"""``medrob tune``: an optuna study of an algorithm's hyperparameters on the train split."""

from __future__ import annotations

import argparse
from pathlib import Path

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.rl.tune import SPACES  # light: optuna and torch are imported by tune() only

HELP = "tune an RL algorithm's hyperparameters on the train split (optuna study, resumable)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--algo", required=True, choices=tuple(SPACES), help="the algorithm")
    parser.add_argument(
        "--env", required=True, metavar="ID", help="environment id, e.g. MedRob/PIDTuning-v0"
    )
    parser.add_argument(
        "--trials", type=int, default=10, metavar="N", help="complete trials wanted (default: 10)"
    )
    parser.add_argument(
        "--timesteps",
        type=int,
        default=50_000,
        metavar="N",
        help="training env steps per trial (default: 50000)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, metavar="S", help="sampler and training seed (default: 0)"
    )
    parser.add_argument(
        "--eval-episodes",
        type=int,
        default=20,
        metavar="N",
        help="train-split episodes that score a trial (default: 20)",
    )
    parser.add_argument(
        "--metric",
        metavar="NAME",
        help="minimise this episode metric (e.g. itae, rmse_mm); default: maximise the return",
    )
    parser.add_argument(
        "--n-envs", type=int, metavar="N", help="parallel training envs (default: the config's)"
    )
    parser.add_argument(
        "--vec-env",
        choices=("auto", "native", "dummy"),
        default="auto",
        help="how the training envs run, as for medrob train (default: auto)",
    )
    parser.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        help="hyperparameter YAML whose block is the starting point (default: configs/<algo>.yml)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("runs/tune"),
        metavar="DIR",
        help="the study folder; an existing study there is resumed (default: runs/tune)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from medrob_gym.io import check_output_paths
    from medrob_gym.rl.train import check_train_seed
    from medrob_gym.rl.tune import TuneArgs, tune

    for name in ("trials", "timesteps", "eval_episodes", "n_envs"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise InvalidArgumentError(f"--{name.replace('_', '-')}: must be >= 1, got {value}")
    check_train_seed(args.seed, args.n_envs or 1, "--seed")  # every trial trains with it
    check_output_paths({"--out": args.out}, folders=("--out",))
    try:
        import optuna  # noqa: F401
    except ModuleNotFoundError:
        raise InvalidArgumentError(
            "medrob tune needs optuna: pip install 'medrob_gym[tune]' (or pip install optuna)"
        ) from None
    result = tune(
        TuneArgs(
            algo=args.algo,
            env_id=args.env,
            trials=args.trials,
            timesteps=args.timesteps,
            seed=args.seed,
            eval_episodes=args.eval_episodes,
            metric=args.metric,
            n_envs=args.n_envs,
            vec_env=args.vec_env,
            config=args.config,
            out=args.out,
            progress_bar=not args.no_progress,
        )
    )
    print(f"{result.complete} complete trials in {result.folder}")
    if result.best_value is not None:
        print(f"best: {result.best_value:.6g} with {result.best_params}")
        print(
            f"its config block: {result.folder / 'best.yml'}; table: {result.folder / 'summary.md'}"
        )
    return 0
