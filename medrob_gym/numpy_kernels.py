"""NumPy's SIMD kernels: the ones in use, and the ``medrob`` command's choice of them.

NumPy picks its SIMD kernels per CPU when it is imported. On a CPU with AVX-512 (found on an AMD
EPYC) some results of its AVX-512 kernels differ from the AVX2 ones in the last bits, enough to
flip a choice of the PID pattern search (measured 24 Dec 2026: ``search``'s overshoot moved by
0.4 %, past the CI gate's 1e-6). The leaderboard's expected scores were recorded with the AVX2
kernels, so ``make``, ``.ci/run`` and the ``medrob`` command itself
(:func:`reexec_with_recorded_kernels`) turn the AVX-512 ones off, with NumPy's own switch
``NPY_DISABLE_CPU_FEATURES``. The variable only acts before NumPy is imported, and on a CPU
without AVX-512 it changes nothing.

Library code is not affected: ``import medrob_gym`` in a notebook uses whatever kernels NumPy
chose (``numpy_simd()`` says which); set the variable before starting Python to match the gate.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from collections.abc import Mapping

__all__ = ["NUMPY_KERNELS_OFF", "VARIABLE", "numpy_simd", "reexec_with_recorded_kernels"]

#: NumPy's environment variable that turns kernel groups off (read once, at ``import numpy``)
VARIABLE = "NPY_DISABLE_CPU_FEATURES"

#: NumPy's SIMD kernel groups the recorded scores were computed without: ``make`` and ``.ci/run``
#: export :data:`VARIABLE` with this value, and the ``medrob`` command sets it for itself, so
#: every x86-64 machine with AVX2 runs the same kernels (see the module docstring for why).
NUMPY_KERNELS_OFF = "X86_V4 AVX512_ICL AVX512_SPR"


def numpy_simd() -> str:
    """The NumPy SIMD kernel groups in use beyond its baseline, e.g. ``"X86_V3"`` (AVX2) or
    ``"X86_V3 X86_V4 AVX512_ICL"`` (AVX-512); ``"baseline"`` if none, ``"unknown"`` if NumPy
    does not say (NumPy has no public API for it; ``numpy.show_runtime`` reads the same)."""
    try:
        umath = importlib.import_module("numpy._core._multiarray_umath")
    except ImportError:  # pragma: no cover - another NumPy layout
        return "unknown"
    features = getattr(umath, "__cpu_features__", None)
    dispatch = getattr(umath, "__cpu_dispatch__", None)
    if not isinstance(features, dict) or dispatch is None:  # pragma: no cover
        return "unknown"
    return " ".join(f for f in dispatch if features.get(f)) or "baseline"


def _needs_reexec(environ: Mapping[str, str], in_use: str) -> bool:
    """Whether a process with ``environ`` and the kernels ``in_use`` must start again: only if
    the user left :data:`VARIABLE` unset (any value, the empty one included, is their choice)
    and a group of :data:`NUMPY_KERNELS_OFF` is in use."""
    return VARIABLE not in environ and bool(set(in_use.split()) & set(NUMPY_KERNELS_OFF.split()))


def reexec_with_recorded_kernels() -> None:
    """Start this Python process again with :data:`VARIABLE` set to :data:`NUMPY_KERNELS_OFF`
    when NumPy uses kernels the recorded scores were not computed with; return otherwise.

    The ``medrob`` console script calls it first thing, so ``medrob leaderboard --check`` gives
    the recorded scores on an AVX-512 CPU without the user knowing about NumPy's kernels. The
    process is replaced (``os.execve``; on Windows a child process whose exit status is
    returned), with the same interpreter, flags and arguments (``sys.orig_argv``). Setting the
    variable yourself, to any value (``NPY_DISABLE_CPU_FEATURES= medrob ...`` keeps every
    kernel), turns this off; the started process has the variable, so it never starts again.
    """
    argv = list(sys.orig_argv)
    if not argv or not sys.executable or not _needs_reexec(os.environ, numpy_simd()):
        return
    env = {**os.environ, VARIABLE: NUMPY_KERNELS_OFF}
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    if os.name == "posix":
        os.execve(sys.executable, argv, env)
    sys.exit(subprocess.call([sys.executable, *argv[1:]], env=env))  # pragma: no cover - Windows
