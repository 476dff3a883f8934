"""``medrob bench``: speed figures, each beside an anchor measured in the same run."""

from __future__ import annotations

import argparse
import importlib
import platform
from pathlib import Path

from medrob_gym.bench import Bench
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.io import atomic_write_json, atomic_write_text, check_output_paths

HELP = "run the benchmarks (each figure beside an anchor measured in the same run)"

#: benchmark modules under medrob_gym.bench, in the order they run
BENCH_MODULES: tuple[str, ...] = ("models", "tracking", "predictors", "teleop", "pid", "rl")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--only",
        nargs="+",
        metavar="NAME",
        choices=BENCH_MODULES,
        help=f"run only these benchmark groups ({', '.join(BENCH_MODULES)})",
    )
    parser.add_argument("--quick", action="store_true", help="fewer, shorter rounds (a smoke run)")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/bench"),
        help="folder for bench.json and bench.md (default: results/bench)",
    )


def run(args: argparse.Namespace) -> int:
    check_output_paths({"--out": args.out}, folders=("--out",))  # before the benchmarks
    bench = Bench(quick=args.quick)
    names = args.only or BENCH_MODULES
    for name in names:
        try:
            mod = importlib.import_module(f"medrob_gym.bench.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"medrob_gym.bench.{name}":
                raise InvalidArgumentError(f"--only: no benchmark module {name!r}") from exc
            raise
        print(f"== {name}", flush=True)
        mod.run(bench)
    meta = {"python": platform.python_version(), "machine": platform.machine(), "quick": args.quick}
    atomic_write_json(
        args.out / "bench.json", {"meta": meta, "figures": [f.as_dict() for f in bench.figures]}
    )
    atomic_write_text(args.out / "bench.md", bench.markdown())
    print()
    print(bench.markdown())
    print(f"wrote {args.out / 'bench.json'} and {args.out / 'bench.md'}")
    return 0
