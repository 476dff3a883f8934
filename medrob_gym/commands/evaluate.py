"""``medrob evaluate``: re-evaluate a trained agent file (and check its stored score)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from medrob_gym.errors import InvalidArgumentError

HELP = "evaluate a trained agent file (.zip from `medrob train`; loading it unpickles: trusted files only)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--agent",
        required=True,
        type=Path,
        metavar="FILE",
        help="agent .zip (from this repository or a path you trust), or the name of a shipped "
        "agent (ppo-Tracking-v1, sac-Correlation-v0, ...: see baselines/trained)",
    )
    parser.add_argument(
        "--env", metavar="ID", help="environment id (default: the one it was trained on)"
    )
    parser.add_argument(
        "--episodes",
        type=int,
        metavar="N",
        help="episodes (default: as many as its stored score used)",
    )
    parser.add_argument(
        "--seed", type=int, metavar="S", help="first episode seed (default: the stored one)"
    )
    parser.add_argument(
        "--rescore",
        action="store_true",
        help="store the new score in the agent file (after an env changed; keeps the old one)",
    )
    parser.add_argument(
        "--video",
        type=Path,
        metavar="FILE",
        help="record the first episode (.gif or .mp4; real time, at most 30 frames per second)",
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from medrob_gym.baselines.rl import resolve_agent_file
    from medrob_gym.io import check_output_paths
    from medrob_gym.rl.evaluate import (
        check_seed,
        check_video_path,
        evaluate_agent,
        rescore_agent,
        same_score,
        write_video,
    )

    agent = resolve_agent_file(args.agent)
    if args.rescore:
        if agent != args.agent:
            raise InvalidArgumentError(
                f"--rescore: rewrites the agent file; give the path of the file to rewrite "
                f"(a copy of {agent}), not the shipped agent's name {args.agent}"
            )
        given = [
            f"--{k}" for k in ("env", "episodes", "seed", "video") if getattr(args, k) is not None
        ]
        if given:
            raise InvalidArgumentError(
                f"--rescore: uses the stored env, episodes and seed; drop {', '.join(given)}"
            )
        check_output_paths({"--agent": args.agent})  # rewritten with the new score
        if not agent.exists():
            raise InvalidArgumentError(_missing_agent(agent))
        result, meta = rescore_agent(args.agent)
        old = meta["evaluation_history"][-1]["mean_return"]
        print(f"{meta.get('name', meta['algo'])} on {result.env_id}: {result.summary()}")
        print(f"stored the new score in {args.agent} (was {old:.4f})")
        return 0

    if not agent.exists():
        raise InvalidArgumentError(_missing_agent(agent))
    if args.episodes is not None and args.episodes < 1:
        raise InvalidArgumentError(f"--episodes: must be >= 1, got {args.episodes}")
    if args.seed is not None:  # episode i is seeded seed + i (checked again with the stored
        n = args.episodes or 1  # number of episodes when --episodes is not given)
        check_seed(args.seed, "--seed", span=n - 1, uses=f"the {n} episodes")
    check_output_paths({"--video": args.video})  # before the episodes, not after them
    if args.video is not None:  # the extension and its writer (an mp4 needs imageio-ffmpeg)
        check_video_path(args.video, "--video")
    frames: list | None = [] if args.video is not None else None
    desc = "evaluate" + (" + video (first episode)" if args.video is not None else "")
    # the total (episodes x steps) is set by the evaluation once it has made the env
    bar = tqdm(
        total=None,
        desc=desc,
        unit="step",
        file=sys.stderr,
        leave=False,
        delay=1.0,  # short runs (and errors) show no bar
        disable=args.no_progress,
    )
    with bar:
        result, meta = evaluate_agent(
            agent,
            env_id=args.env,
            episodes=args.episodes,
            seed=args.seed,
            frames=frames,
            progress=bar,
        )
    print(f"{meta.get('name', meta['algo'])} on {result.env_id}: {result.summary()}")
    stored = meta["evaluation"]
    same_setup = (result.env_id, result.episodes, result.seed) == (
        stored["env_id"],
        stored["episodes"],
        stored["seed"],
    )
    if args.video is not None and frames is not None:
        fps = write_video(args.video, frames, result.env_id)
        print(f"video: {args.video} ({len(frames)} frames at {fps:.3g} fps, real time)")
    if not same_setup:
        return 0
    ok = same_score(result.mean_return, stored["mean_return"])
    print(
        f"stored score {stored['mean_return']:.4f}: {'reproduces' if ok else 'DOES NOT reproduce'}"
    )
    return 0 if ok else 1


def _missing_agent(path: Path) -> str:
    """The error for an ``--agent`` path that does not exist: a shipped agent is named without
    a folder or ``.zip`` (``ppo-Tracking-v1``), so list those (and the one ``path`` may mean)."""
    from medrob_gym._validation import did_you_mean
    from medrob_gym.baselines.rl import shipped_agents

    names = [p.stem for p, _ in shipped_agents()]
    hint = did_you_mean(path.stem, names) if path.suffix in ("", ".zip") else ""
    return (
        f"--agent: {path} does not exist{hint}; give the path of an agent .zip (from `medrob "
        f"train`: runs/<run>/agent.zip), or name a shipped agent, without a folder or .zip: "
        f"{', '.join(names)}"
    )
