"""``medrob train``: train a stable-baselines3 agent with the hyperparameters of configs/<algo>.yml."""

from __future__ import annotations

import argparse
from pathlib import Path

from medrob_gym.baselines.sb3 import ALGOS
from medrob_gym.errors import InvalidArgumentError

HELP = "train an RL agent (stable-baselines3; hyperparameters from configs/<algo>.yml)"


def _key_value(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), value.strip()


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--algo", required=True, choices=ALGOS, help="the algorithm")
    parser.add_argument(
        "--env", required=True, metavar="ID", help="environment id, e.g. MedRob/Tracking-v0"
    )
    parser.add_argument(
        "--timesteps",
        type=int,
        metavar="N",
        help="total env steps of the run, also with --resume (default: the config's n_timesteps)",
    )
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default: 0)")
    parser.add_argument(
        "--n-envs",
        type=int,
        metavar="N",
        help="parallel training envs (default: the config's n_envs)",
    )
    parser.add_argument(
        "--vec-env",
        choices=("auto", "native", "dummy"),
        default="auto",
        help="how the training envs run: native (the env's own vector env, all envs in one "
        "call), dummy (SB3 DummyVecEnv of single envs) or auto (native when the env has one "
        "SB3 can drive; default)",
    )
    parser.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        help="hyperparameter YAML in rl-baselines3-zoo format (default: configs/<algo>.yml)",
    )
    parser.add_argument(
        "--hyperparams",
        nargs="+",
        type=_key_value,
        default=[],
        metavar="KEY=VALUE",
        help="override single hyperparameters, e.g. n_steps=64 learning_rate=1.0e-4",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("runs"),
        metavar="DIR",
        help="parent folder of the run (default: runs)",
    )
    parser.add_argument(
        "--export",
        type=Path,
        metavar="DIR",
        help="also copy the agent (+ .json metadata, .png learning curve) to DIR/<algo>-<env>.*",
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue the run from its last checkpoint"
    )
    parser.add_argument(
        "--eval-freq",
        type=int,
        default=10_000,
        metavar="N",
        help="evaluate every N env steps (default: 10000)",
    )
    parser.add_argument(
        "--eval-episodes",
        type=int,
        default=5,
        metavar="N",
        help="episodes per evaluation (default: 5)",
    )
    parser.add_argument(
        "--checkpoint-freq",
        type=int,
        default=25_000,
        metavar="N",
        help="checkpoint every N env steps (default: 25000)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--verbose", type=int, default=0, choices=(0, 1, 2), help="SB3 verbosity")


def run(args: argparse.Namespace) -> int:
    from medrob_gym.io import check_output_paths
    from medrob_gym.rl.train import Args, check_train_seed, train

    for name in ("timesteps", "n_envs", "eval_freq", "eval_episodes", "checkpoint_freq"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise InvalidArgumentError(f"--{name.replace('_', '-')}: must be >= 1, got {value}")
    # train() checks it again with the config's n_envs, before it creates anything
    check_train_seed(args.seed, args.n_envs or 1, "--seed")
    # before the training, not after it (--export is written last)
    check_output_paths({"--out": args.out, "--export": args.export}, folders=("--out", "--export"))
    result = train(
        Args(
            algo=args.algo,
            env_id=args.env,
            timesteps=args.timesteps,
            seed=args.seed,
            n_envs=args.n_envs,
            vec_env=args.vec_env,
            config=args.config,
            hyperparams=dict(args.hyperparams),
            out=args.out,
            export=args.export,
            resume=args.resume,
            eval_freq=args.eval_freq,
            eval_episodes=args.eval_episodes,
            checkpoint_freq=args.checkpoint_freq,
            progress_bar=not args.no_progress,
            verbose=args.verbose,
        )
    )
    print(f"trained {result.timesteps} steps; agent: {result.agent_path}")
    if result.note is not None:  # whole rollouts, nothing left to train, no update
        print(result.note)
    print(f"evaluation: {result.evaluation.summary()}")
    print(f"TensorBoard: tensorboard --logdir {result.run_dir / 'tb'}")
    return 0
