"""The ``medrob`` command runs NumPy's recorded SIMD kernels (``medrob_gym.numpy_kernels``).

On a CPU with AVX-512 the console script starts itself again with ``NPY_DISABLE_CPU_FEATURES``
set, so ``medrob leaderboard --check`` reproduces the recorded scores without the user setting
anything; a value the user set (the empty one included) is kept.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from medrob_gym import cli
from medrob_gym.leaderboard import report
from medrob_gym.numpy_kernels import NUMPY_KERNELS_OFF, VARIABLE, _needs_reexec, numpy_simd

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

AVX512 = "X86_V3 X86_V4 AVX512_ICL"

#: prints the kernels in use and the arguments, then runs the console script's entry point with
#: them: a process that starts again prints a second line pair (from the same code)
PROBE = """
import sys
from medrob_gym.numpy_kernels import numpy_simd
print(numpy_simd(), "|", " ".join(sys.argv[1:]), flush=True)
from medrob_gym import cli
cli.main = lambda: print("main", " ".join(sys.argv[1:])) or 0
sys.exit(cli.console())
"""


def _python(env_value: str | None, *args: str) -> list[str]:
    """The output lines of ``python *args`` with :data:`VARIABLE` unset (None) or set."""
    env = {k: v for k, v in os.environ.items() if k != VARIABLE}
    if env_value is not None:
        env[VARIABLE] = env_value
    out = subprocess.run(
        [sys.executable, *args], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


def _run(env_value: str | None) -> list[str]:
    return _python(env_value, "-c", PROBE, "leaderboard", "--check", "--out", "a b")


def _kernels(env_value: str | None = None) -> str:
    """The kernels NumPy picks on this CPU (None: with nothing turned off)."""
    code = "from medrob_gym.numpy_kernels import numpy_simd; print(numpy_simd())"
    (line,) = _python(env_value, "-c", code)
    return line.strip()


@pytest.mark.parametrize(
    ("environ", "in_use", "expected"),
    [
        ({}, AVX512, True),
        ({}, "X86_V3 X86_V4", True),  # any one group of NUMPY_KERNELS_OFF
        ({}, "X86_V3", False),  # AVX2: already the recorded kernels
        ({}, "baseline", False),
        ({}, "unknown", False),  # NumPy does not say: nothing to gain, no loop
        ({VARIABLE: ""}, AVX512, False),  # the user's choice: all kernels
        ({VARIABLE: "AVX512_ICL"}, AVX512, False),  # the user's choice
        ({VARIABLE: NUMPY_KERNELS_OFF}, "X86_V3 X86_V4", False),  # already started again
    ],
)
def test_a_process_starts_again_only_when_the_variable_is_unset_and_avx512_is_in_use(
    environ: dict[str, str], in_use: str, expected: bool
) -> None:
    """Catches a re-exec that ignores the user's value (or loops) and one that misses a group."""
    assert _needs_reexec(environ, in_use) is expected


def test_the_console_script_runs_the_recorded_kernels_with_the_same_arguments() -> None:
    """With the variable unset, the process that runs ``main`` has exactly the kernels of a run
    with ``NUMPY_KERNELS_OFF`` (``X86_V3`` on an AVX-512 CPU) and the same arguments; on an
    AVX-512 CPU it is a second process (two probe lines), elsewhere the first one."""
    free = _kernels()
    lines = _run(None)
    off = NUMPY_KERNELS_OFF.split()
    pinned = " ".join(g for g in free.split() if g not in off) or "baseline"
    args = "leaderboard --check --out a b"
    expected = [f"{free} | {args}"]
    if free != pinned:
        expected.append(f"{pinned} | {args}")
    assert lines == [*expected, f"main {args}"]
    if "X86_V4" in free.split():
        assert lines[1].startswith("X86_V3 |")


@pytest.mark.parametrize("value", ["", "AVX512_ICL"])
def test_a_value_the_user_set_is_kept(value: str) -> None:
    """``NPY_DISABLE_CPU_FEATURES=`` keeps every kernel: one process, NumPy's own choice."""
    args = "leaderboard --check --out a b"
    assert _run(value) == [f"{_kernels(value)} | {args}", f"main {args}"]


def test_main_called_from_python_leaves_the_process_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    """Only the console script starts again: ``cli.main([...])`` in a notebook or a test must not
    replace the running interpreter."""

    def forbidden(*_: object) -> None:
        raise AssertionError("main() started the process again")

    monkeypatch.delenv(VARIABLE, raising=False)
    monkeypatch.setattr("medrob_gym.numpy_kernels.os.execve", forbidden)
    monkeypatch.setattr("medrob_gym.numpy_kernels.numpy_simd", lambda: AVX512)
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0


def test_both_ways_to_start_the_command_go_through_console() -> None:
    """The ``medrob`` script and ``python -m medrob_gym`` both call :func:`cli.console` (catches
    an entry point left at ``main``, which would skip the kernels)."""
    root = Path(__file__).parents[1]
    project = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))
    assert project["project"]["scripts"] == {"medrob": "medrob_gym.cli:console"}
    main_py = (root / "medrob_gym" / "__main__.py").read_text(encoding="utf-8")
    assert "sys.exit(console())" in main_py


def test_the_leaderboard_records_the_same_kernels_it_reports() -> None:
    """report re-exports the one definition (a second copy could drift)."""
    assert report.NUMPY_KERNELS_OFF is NUMPY_KERNELS_OFF
    assert report.numpy_simd is numpy_simd
    assert report.versions()["numpy_simd"] == numpy_simd()
