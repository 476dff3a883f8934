"""``medrob leaderboard``: every agent on every environment, one table, guarded by CI.

``--data`` takes the profile's built-in dataset names (``--data extmarker``: only those rows)
or folders of your own traces (instead of the built-in datasets), not both (a folder named
like a built-in dataset, ``./extmarker``, is a dataset ``extmarker (folder)``). ``--out``,
``--readme`` and the ``--check`` file of ``--update-expected`` are checked before the run
(:func:`medrob_gym.io.check_output_paths`); ``--update-expected`` never writes into an
installed package (site-packages): without FILE it rewrites the shipped expected.json of a
source checkout only.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from medrob_gym.errors import ConfigError, InvalidArgumentError

if TYPE_CHECKING:
    from medrob_gym.leaderboard.grid import Profile

HELP = "run the leaderboard (env x agent x dataset x seed), write tables, JSON and plots"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--profile",
        default="quick",
        metavar="quick|full",
        help="quick: 10 test episodes (seeds 0-9) per synthetic/randomised env (make "
        "leaderboard, CI); full: 50 (seeds 0-49); both play every test recording whole, once "
        "(default: quick)",
    )
    parser.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local: worker processes on this machine; ray: Ray tasks (default: local)",
    )
    parser.add_argument(
        "--address",
        metavar="RAY_ADDRESS",
        help="Ray cluster to run on (e.g. ray://head:10001 or auto); default: a local Ray",
    )
    parser.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        default=Path("results/leaderboard"),
        help="folder for leaderboard.md/.json, index.html, plots/, replays/ and cache/; the "
        "plots and replays of an earlier run there that this run did not write are deleted "
        "(default: results/leaderboard)",
    )
    parser.add_argument(
        "--data",
        nargs="+",
        metavar="DIR",
        help="built-in dataset names (synthetic, extmarker: only these), or folders of your own "
        "trace files: the tracking envs run on these instead of the built-in datasets (one "
        "dataset per folder, named after it; write ./extmarker for a folder of that name: its "
        "rows are then 'extmarker (folder)', apart from the built-in extmarker)",
    )
    parser.add_argument("--envs", nargs="+", metavar="ID", help="only these env ids")
    parser.add_argument("--agents", nargs="+", metavar="NAME", help="only these agents")
    parser.add_argument(
        "--import",
        dest="imports",
        nargs="+",
        default=[],
        metavar="MODULE",
        help="import these modules first (your own agents, registered with "
        "medrob_gym.baselines.registry.register_agent)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=2,
        metavar="N",
        help="parallel cells (local: at most 2; default 2)",
    )
    parser.add_argument(
        "--no-cache", action="store_true", help="recompute every cell (the cache is not read)"
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument(
        "--html",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="write index.html, the leaderboard as a self-contained web page (default: on)",
    )
    parser.add_argument(
        "--check",
        type=Path,
        nargs="?",
        const=_shipped_expected(),
        metavar="FILE",
        help="compare with this expected.json (the CI gate; without FILE: the expected scores "
        "shipped with the package); exit 1 with a diff on a regression",
    )
    parser.add_argument(
        "--update-expected",
        action="store_true",
        help="write this run's rows into the --check FILE (for an intended change; with "
        "--agents, their tables' ranks are recomputed with the file's other rows). Without FILE "
        "only in a source checkout: an installed package's file is refused",
    )
    parser.add_argument(
        "--readme",
        type=Path,
        metavar="FILE",
        help="also render the table between <!-- leaderboard:begin/end --> in FILE",
    )
    parser.add_argument(
        "--cell-timeout",
        type=float,
        default=1800.0,
        metavar="S",
        help="fail if no cell finishes for S seconds (default 1800)",
    )


def _shipped_expected() -> Path:
    from importlib import resources

    return Path(str(resources.files("medrob_gym.leaderboard").joinpath("expected.json")))


def _load_json(path: Path) -> dict:  # type: ignore[type-arg]
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InvalidArgumentError(f"--check: cannot read {path}: {exc.strerror}") from exc
    except ValueError as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from exc
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: expected a JSON object")
    return doc


def _profile_and_data(args: argparse.Namespace) -> tuple[str | Profile, list[str] | None]:
    """The profile to run and the --data folders: built-in dataset names in --data restrict
    the profile's datasets to them; folders replace the built-in datasets (build_cells)."""
    from medrob_gym.leaderboard.grid import PROFILES, import_plugins

    if not args.data:
        return args.profile, None
    import_plugins(args.imports)  # a plugin may add the profile
    if args.profile not in PROFILES:
        return args.profile, args.data  # run_leaderboard reports the unknown profile
    profile = PROFILES[args.profile]
    builtin = {d for plan in profile.envs for d in plan.datasets}
    names = [d for d in args.data if d in builtin]
    if not names:
        return profile, args.data
    folders = [d for d in args.data if d not in builtin]
    if folders:
        raise InvalidArgumentError(
            f"--data: give built-in dataset names ({', '.join(sorted(builtin))}) or folders of "
            f"your traces, not both (got {names[0]!r} and {folders[0]!r}); write "
            f"./{names[0]} for a folder called {names[0]!r}"
        )
    plans = []
    for plan in profile.envs:
        if plan.datasets:
            kept = tuple(d for d in plan.datasets if d in names)
            if not kept:
                raise InvalidArgumentError(
                    f"--data: profile {profile.name!r} runs {plan.env_id} on "
                    f"{', '.join(plan.datasets)} only, none of {', '.join(names)}"
                )
            plan = dataclasses.replace(plan, datasets=kept)
        plans.append(plan)
    return dataclasses.replace(profile, envs=tuple(plans)), None


def run(args: argparse.Namespace) -> int:
    from medrob_gym.io import atomic_write_text, check_output_paths
    from medrob_gym.leaderboard import run_leaderboard
    from medrob_gym.leaderboard.gate import (
        check,
        dumps_expected,
        load_expected,
        make_expected,
        partial_tables,
        sanity_failures,
    )
    from medrob_gym.leaderboard.grid import resolve_env_ids
    from medrob_gym.leaderboard.report import check_readme, update_readme

    if args.update_expected and args.check is None:
        raise InvalidArgumentError("--update-expected: give the file with --check FILE")
    if args.update_expected:
        _check_not_installed(args.check)
    written_check = args.check if args.update_expected else None
    check_output_paths(
        {"--out": args.out, "--readme": args.readme, "--check": written_check},
        folders=("--out",),
    )
    profile, data = _profile_and_data(args)
    if args.readme is not None:
        check_readme(args.readme)  # before the run, not after it
    if args.check is not None and not args.update_expected:
        load_expected(args.check)  # likewise, strict (--update-expected may create the file)
    lb = run_leaderboard(
        profile,
        out=args.out,
        backend=args.backend,
        address=args.address,
        workers=args.workers,
        envs=args.envs,
        agents=args.agents,
        data=data,
        imports=args.imports,
        cache=not args.no_cache,
        plots=not args.no_plots,
        html=args.html,
        timeout_s=args.cell_timeout,
    )
    doc = lb.document
    status = 0
    for cell, error in lb.errors.items():
        label = cell.label()
        if "\n" in error.strip():  # a traceback (an agent that raised)
            print(f"medrob leaderboard: cell failed: {label}\n{error}", file=sys.stderr)
        else:  # one line (a refused action, an invalid result), naming the cell
            line = error if error.startswith(label) else f"{label}: {error}"
            print(f"medrob leaderboard: cell failed: {line}", file=sys.stderr)
        status = 1
    if lb.errors:
        print(
            f"medrob leaderboard: {len(lb.errors)} of {len(lb.cells)} cells failed; "
            "their rows are missing",
            file=sys.stderr,
        )
    if args.readme is not None:
        update_readme(args.readme, doc["profile"], doc["rows"])
        print(f"updated the leaderboard table in {args.readme}")
    print(f"leaderboard table: {lb.files['md']}  (data: {lb.files['json']})")
    if "html" in lb.files:
        print(f"leaderboard page: {lb.files['html']}  (open it in a browser; works offline)")

    if args.check is not None:
        from medrob_gym.leaderboard import PROFILES

        envs = set(resolve_env_ids(PROFILES[args.profile], args.envs))
        wanted = set(args.agents or [])

        def scope(env: str, agent: str) -> bool:
            return env in envs and (not wanted or agent in wanted)

        if args.update_expected:
            broken = sanity_failures(doc["rows"], _sanity_of(args.check), scope)
            if broken or lb.errors:
                for line in broken:
                    print(f"  FAIL  {line}", file=sys.stderr)
                print(
                    f"medrob leaderboard: not updating {args.check} (failed cells or broken "
                    "sanity orders; fix them, or edit the 'sanity' list in the file)",
                    file=sys.stderr,
                )
                return 1
            previous = _load_json(args.check) if args.check.is_file() else None
            profile_envs = [p.env_id for p in PROFILES[args.profile].envs]
            new = make_expected(doc, previous, scope, profile_envs)
            atomic_write_text(args.check, dumps_expected(new))
            print(f"wrote {args.check} ({len(doc['rows'])} rows from this run)")
            if previous is not None and previous.get("profile") == doc["profile"]:
                for env, ds in partial_tables(doc["rows"], previous.get("rows", []), scope):
                    print(
                        f"  note  {env}{f' [{ds}]' if ds else ''}: run in part (--agents): the "
                        "ranks of its rows were recomputed with the file's rows of the other agents"
                    )
            return status
        result = check(doc, load_expected(args.check), scope, source=str(args.check))
        print(result.report())
        if not result.ok:
            status = 1
    return status


def _check_not_installed(path: Path) -> None:
    """Refuse to let --update-expected write into an installed package (site-packages): the
    shipped expected.json (``--check`` without FILE) is only writable in a source checkout."""
    from medrob_gym.io import check_output_path

    target = path.expanduser().resolve()
    shipped = target == _shipped_expected().expanduser().resolve()
    inside = any(part in ("site-packages", "dist-packages") for part in target.parts)
    checkout = len(target.parents) > 2 and (target.parents[2] / "pyproject.toml").is_file()
    fix = (
        "write your own file instead: --check FILE --update-expected (and check with --check FILE)"
    )
    if inside or (shipped and not checkout):
        what = (
            "the expected scores shipped with the installed package"
            if shipped
            else "a file inside an installed package"
        )
        where = "in site-packages" if inside else "not in a source checkout"
        raise InvalidArgumentError(f"--update-expected: {target} is {what} ({where}); {fix}")
    if shipped:
        try:
            check_output_path(target, "--check")
        except InvalidArgumentError as exc:
            raise InvalidArgumentError(
                f"--update-expected: cannot write the shipped expected scores {target} "
                f"({exc}); {fix}"
            ) from None


def _sanity_of(path: Path) -> list[dict[str, str]]:
    from medrob_gym.leaderboard.gate import DEFAULT_SANITY

    if path.is_file():
        sanity: list[dict[str, str]] = _load_json(path).get("sanity", DEFAULT_SANITY)
        return sanity
    return DEFAULT_SANITY
