"""The ``medrob`` command line.

Each subcommand lives in its own module ``medrob_gym.commands.<name>`` with

- ``HELP``: a one-line summary,
- ``configure(parser: argparse.ArgumentParser) -> None``: adds its arguments,
- ``run(args: argparse.Namespace) -> int``: does the work and returns the exit status.

Modules are imported lazily, so ``medrob --help`` stays fast and one broken optional dependency
does not take every subcommand down. A :class:`~medrob_gym.errors.MedRobError` (a user's
mistake) and a usage mistake caught by argparse are printed as one line
``medrob <command>: error: ...`` with exit status 2. Output read by a program that quits early
(``medrob predict ... | head``) ends the command quietly with exit status 141
(:func:`~medrob_gym.io.closed_stdout`).

The console script (:func:`console`, also ``python -m medrob_gym``) first makes NumPy use the
SIMD kernels the leaderboard's expected scores were recorded with: on a CPU with AVX-512 it
starts itself again with ``NPY_DISABLE_CPU_FEATURES`` set
(:func:`~medrob_gym.numpy_kernels.reexec_with_recorded_kernels`; set the variable yourself to
choose otherwise). :func:`main` called from Python leaves the running process as it is.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

from medrob_gym.errors import MedRobError
from medrob_gym.io import closed_stdout
from medrob_gym.numpy_kernels import reexec_with_recorded_kernels

#: subcommand name -> module under medrob_gym.commands
COMMANDS: dict[str, str] = {
    "predict": "predict",
    "train": "train",
    "tune": "tune",
    "evaluate": "evaluate",
    "leaderboard": "leaderboard",
    "bench": "bench",
}


def _load(name: str):  # type: ignore[no-untyped-def]
    return importlib.import_module(f"medrob_gym.commands.{COMMANDS[name]}")


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one line (and a pointer to --help), like a MedRobError."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    """Return the full parser (imports every subcommand module)."""
    parser = _Parser(
        prog="medrob",
        description="medrob_gym: medical-robotics Gymnasium environments, baselines, leaderboard.",
    )
    from medrob_gym import __version__

    parser.add_argument("--version", action="version", version=f"medrob_gym {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            mod = _load(name)
        except ModuleNotFoundError as exc:
            if exc.name != f"medrob_gym.commands.{COMMANDS[name]}":
                raise
            continue
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.configure(p)
        p.set_defaults(_run=mod.run)
    return parser


def console() -> int:
    """Entry point of the ``medrob`` console script and of ``python -m medrob_gym``: the
    recorded NumPy kernels (see the module docstring), then :func:`main` on ``sys.argv``."""
    reexec_with_recorded_kernels()
    return main()


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``medrob`` command line on ``argv`` (default ``sys.argv[1:]``); return the exit
    status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except BrokenPipeError:
        return closed_stdout()
    except MedRobError as exc:
        print(f"medrob {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"medrob {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(console())
