"""Where the cells run: ``local`` (processes on this machine) or ``ray`` (Ray tasks).

Both backends run the same function (:func:`medrob_gym.leaderboard.runner.run_cell_safe`) on
the same cells, and every cell is seeded, so they return the same numbers; only the agent's
timings differ. :func:`run_cells` is the entry point: it skips the cells already in the cache,
stores each result as soon as it arrives (so an interrupted run loses at most the cells in
flight) and shows a progress bar over the cells.

A run leaves no process behind, whatever ends it:

- Ctrl-C or SIGTERM: the cells in flight are stopped, the workers (or the local Ray) shut down;
- SIGKILL of the run (or a crash): each local worker process exits when its parent dies, by
  the kernel's parent-death signal (Linux ``prctl(PR_SET_PDEATHSIG)``) and, as a fallback on
  every platform, by a thread that watches the parent's pid; the multiprocessing resource
  tracker then exits as its last client is gone. A local Ray started by the run is watched by a
  small reaper process that kills what the run started once the run is gone (Linux).

``--cell-timeout`` bounds the wait for the next cell with any number of workers: with one
worker the cells run in this process and a ``SIGALRM`` timer interrupts a cell that runs too
long (a worker process where no timer can be set: off the main thread, or on Windows).
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Generator, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from types import FrameType
from typing import Any

from tqdm.auto import tqdm

from medrob_gym._validation import check_int, check_positive
from medrob_gym.errors import InvalidArgumentError, MedRobError
from medrob_gym.leaderboard.cache import CellCache, cell_key, check_result, code_fingerprint
from medrob_gym.leaderboard.grid import Cell
from medrob_gym.leaderboard.runner import init_worker, run_cell_safe

__all__ = ["BACKENDS", "MAX_LOCAL_WORKERS", "CellTimeoutError", "run_cells"]

BACKENDS: tuple[str, ...] = ("local", "ray")
#: the local backend never starts more worker processes than this
MAX_LOCAL_WORKERS = 2
#: how often a worker checks that its parent is alive, in s
PARENT_CHECK_S = 0.5
#: how often the reaper looks for new processes under the run, in s (a scan takes ~1 ms)
REAPER_SCAN_S = 0.2

Results = Generator[tuple[Cell, dict[str, Any]], None, None]


class CellTimeoutError(MedRobError, TimeoutError):
    """No cell finished within ``--cell-timeout`` seconds (a hung agent or env)."""


def _timeout_error(timeout_s: float, running: Sequence[Cell]) -> CellTimeoutError:
    labels = "; ".join(c.label() for c in running) or "?"  # running or queued
    return CellTimeoutError(
        f"--cell-timeout: no cell finished within {timeout_s:g} s (in flight: {labels}); "
        "give a larger --cell-timeout, or fix the agent or env that hangs"
    )


# --------------------------------------------------------------------------------------------
# no orphans: workers die with their parent; SIGTERM ends a run like Ctrl-C
# --------------------------------------------------------------------------------------------

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(PARENT_CHECK_S)
    os._exit(1)  # the parent is gone: nobody will read this worker's results


def _die_with_parent(parent_pid: int) -> None:
    """Make this process exit as soon as ``parent_pid`` (its parent) dies, by any signal.

    Linux: the kernel sends SIGKILL on the parent's death (``PR_SET_PDEATHSIG``, set with
    ctypes: the standard library has no binding). Everywhere: a daemon thread polls
    ``os.getppid()``, which changes when the parent dies and the process is re-parented.
    """
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):  # no libc: the thread still works
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # it died before the death signal was armed
        os._exit(1)
    threading.Thread(
        target=_watch_parent, args=(parent_pid,), name="medrob-parent-watch", daemon=True
    ).start()


def _pool_worker(parent_pid: int) -> None:
    # Ctrl-C goes to the whole process group: the parent handles it and stops the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent_pid)
    init_worker()


def _on_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def _sigterm_exits() -> Iterator[None]:
    """While running: SIGTERM raises SystemExit(143), so the cleanups run (as for Ctrl-C).

    Only on the main thread (the only one that can set a handler).
    """
    if not _on_main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


# --------------------------------------------------------------------------------------------
# local: in this process (one worker) or a pool of spawned processes
# --------------------------------------------------------------------------------------------


class _Alarm(BaseException):
    """SIGALRM during a cell. Not an Exception: ``run_cell_safe`` must not catch it."""


def _can_alarm() -> bool:
    """A SIGALRM timer is ours to use (main thread, POSIX, nobody else's handler or timer)."""
    return (
        hasattr(signal, "setitimer")
        and _on_main_thread()
        and signal.getsignal(signal.SIGALRM) in (signal.SIG_DFL, None)
        and signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
    )


def _inline(cells: Sequence[Cell], timeout_s: float) -> Results:
    """Each cell in this process, interrupted by a SIGALRM timer after ``timeout_s``."""
    armed = False

    def on_alarm(signum: int, frame: FrameType | None) -> None:
        if armed:
            raise _Alarm

    previous = signal.signal(signal.SIGALRM, on_alarm)
    try:
        for cell in cells:
            armed = True
            signal.setitimer(signal.ITIMER_REAL, timeout_s)
            try:
                result = run_cell_safe(cell)
                armed = False
            except _Alarm:
                raise _timeout_error(timeout_s, [cell]) from None
            finally:
                armed = False
                signal.setitimer(signal.ITIMER_REAL, 0.0)
            yield cell, result
    finally:
        signal.signal(signal.SIGALRM, previous)


def _pool(cells: Sequence[Cell], workers: int, timeout_s: float) -> Results:
    # spawn: fresh interpreters (no forked torch/MuJoCo state), the same on every platform
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_pool_worker, initargs=(os.getpid(),)
    )
    futures: dict[Future[dict[str, Any]], Cell] = {
        pool.submit(run_cell_safe, cell): cell for cell in cells
    }
    finished = False
    try:
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=timeout_s, return_when=FIRST_COMPLETED)
            if not done:
                running = sorted((futures[f] for f in pending if f.running()), key=cells.index)
                raise _timeout_error(timeout_s, running)
            for fut in sorted(done, key=lambda f: cells.index(futures[f])):
                yield futures[fut], fut.result()
        finished = True
    finally:
        if not finished:  # Ctrl-C, SIGTERM, timeout, error: stop the cells in flight now
            # (the executor has no public way to stop running calls; its process table does)
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
        pool.shutdown(wait=finished, cancel_futures=True)


def _local(cells: Sequence[Cell], workers: int, timeout_s: float) -> Results:
    if workers == 1 and _can_alarm():  # in this process: no start-up cost, easiest to debug
        return _inline(cells, timeout_s)
    return _pool(cells, workers, timeout_s)


# --------------------------------------------------------------------------------------------
# ray
# --------------------------------------------------------------------------------------------


def _proc_stat(pid: int) -> tuple[int, str] | None:
    """(parent pid, start time) of a living process from /proc; None if gone or a zombie."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()  # the name may hold spaces and parentheses
    if fields[0] in ("Z", "X"):  # dead, not yet reaped by its parent
        return None
    return int(fields[1]), fields[19]


def _descendants(roots: set[int]) -> dict[int, str]:
    """pid -> start time of every living descendant of ``roots`` (Linux /proc)."""
    children: dict[int, list[tuple[int, str]]] = {}
    for entry in os.scandir("/proc"):
        if entry.name.isdigit():
            stat = _proc_stat(int(entry.name))
            if stat is not None:
                children.setdefault(stat[0], []).append((int(entry.name), stat[1]))
    found: dict[int, str] = {}
    todo = list(roots)
    while todo:
        for pid, start in children.get(todo.pop(), []):
            if pid not in found:
                found[pid] = start
                todo.append(pid)
    return found


def reaper_main(parent_pid: int) -> None:
    """The reaper process (Linux): when ``parent_pid`` dies, kill what it started meanwhile.

    It reads its stdin, a pipe from the parent: end of file while the parent lives is a normal
    end (exit quietly); end of file because the parent died (SIGKILL included) makes it SIGKILL
    every process that appeared under the parent since the reaper started (and their
    children), checked by start time so that a reused pid is never hit. Hand-written: Ray's own
    agents outlive a killed driver by a minute or more, and no library does this.
    """
    me = os.getpid()
    parent = _proc_stat(parent_pid)
    if parent is None:
        return
    before = set(_descendants({parent_pid}))
    seen: dict[int, str] = {}
    while True:
        readable, _, _ = select.select([sys.stdin], [], [], REAPER_SCAN_S)
        if readable and not os.read(sys.stdin.fileno(), 4096):
            break
        now = _descendants({parent_pid})
        seen.update({p: s for p, s in now.items() if p not in before and p != me})
    alive = _proc_stat(parent_pid)
    if alive is not None and alive[1] == parent[1]:
        return  # a normal end: the run shut down what it started
    seen.update({p: s for p, s in _descendants(set(seen)).items() if p != me})
    for pid, start in seen.items():
        stat = _proc_stat(pid)
        if stat is not None and stat[1] == start:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


@contextlib.contextmanager
def _reaper() -> Iterator[None]:
    """Run :func:`reaper_main` for this process while the block runs (Linux; else nothing)."""
    if not Path("/proc/self/stat").is_file():
        yield
        return
    code = f"from medrob_gym.leaderboard.backends import reaper_main; reaper_main({os.getpid()})"
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        stdin=subprocess.PIPE,
        start_new_session=True,  # a signal to this run's process group must not stop it
    )
    try:
        yield
    finally:
        assert proc.stdin is not None
        proc.stdin.close()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:  # pragma: no cover - it exits at once
            proc.kill()


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """A one-line error for a cluster address nobody listens on (ray.init would hang)."""
    if address in ("auto", "local"):
        return
    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if not sep and address.startswith("ray://"):
        host, port = target, "10001"  # the Ray client's default port
    if not host or not port.isdigit():
        raise InvalidArgumentError(
            f"--address: {address!r} is not host:port, ray://host[:port] or auto"
        )
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise InvalidArgumentError(
            f"--address: cannot reach a Ray cluster at {address} ({exc.strerror or exc}); "
            "start one (`ray start --head`) or check the host and port"
        ) from None


def _ray(cells: Sequence[Cell], workers: int, address: str | None, timeout_s: float) -> Results:
    try:
        import ray
        from ray.exceptions import GetTimeoutError, RayError
    except ImportError as exc:  # pragma: no cover - ray is in the dev extras
        raise InvalidArgumentError(
            "--backend ray: Ray is not installed; pip install 'medrob_gym[ray]'"
        ) from exc
    started = not ray.is_initialized()
    address = address or os.environ.get("RAY_ADDRESS") or None
    with contextlib.ExitStack() as stack:
        if started:
            if address is not None:
                _check_reachable(address)
            else:  # a local Ray: its processes are ours to clean up if this run is killed
                stack.enter_context(_reaper())
            try:
                ray.init(
                    address=address,
                    num_cpus=None if address else workers,
                    include_dashboard=False,
                    log_to_driver=False,
                    configure_logging=False,
                )
            except (ConnectionError, ValueError, RuntimeError, GetTimeoutError) as exc:
                first = (str(exc).strip() or type(exc).__name__).splitlines()[0]
                raise InvalidArgumentError(
                    f"--address: cannot connect to Ray at {address or 'a new local Ray'}: {first}"
                ) from None
            stack.callback(ray.shutdown)
        stack.enter_context(_sigterm_exits())  # after ray.init: it installs its own handler
        remote = ray.remote(num_cpus=1, max_retries=0)(run_cell_safe)
        refs: dict[Any, Cell] = {remote.remote(cell): cell for cell in cells}
        try:
            while refs:
                done, _ = ray.wait(list(refs), num_returns=1, timeout=timeout_s)
                if not done:
                    raise _timeout_error(timeout_s, [])
                for ref in done:
                    cell = refs.pop(ref)
                    try:
                        result = ray.get(ref)
                    except RayError as exc:  # the worker died (OOM, killed): a failed cell
                        result = {"cell": cell.as_dict(), "error": f"Ray task failed: {exc}"}
                    yield cell, result
        finally:
            for ref in refs:
                ray.cancel(ref, force=True)


# --------------------------------------------------------------------------------------------
# the entry point
# --------------------------------------------------------------------------------------------


def _nothing() -> Results:
    yield from ()


def run_cells(
    cells: Sequence[Cell],
    *,
    backend: str = "local",
    workers: int = MAX_LOCAL_WORKERS,
    address: str | None = None,
    cache: CellCache | None = None,
    timeout_s: float = 1800.0,
    progress: bool = True,
) -> tuple[dict[Cell, dict[str, Any]], dict[Cell, str]]:
    """Run (or load from ``cache``) every cell; return (results, errors) keyed by cell.

    ``timeout_s`` bounds the wait for the *next* cell to finish (a hung agent fails the run with
    :class:`CellTimeoutError` instead of hanging it). A result that is not of the documented
    shape (a NaN return, a missing field) is a failed cell, never cached.
    """
    if backend not in BACKENDS:
        raise InvalidArgumentError(f"--backend: must be one of {', '.join(BACKENDS)}")
    check_int(workers, "--workers", minimum=1)
    check_positive(timeout_s, "--cell-timeout")
    if backend == "local":
        workers = min(workers, MAX_LOCAL_WORKERS, os.cpu_count() or 1)
    cache = cache or CellCache(None)
    with cache.session():
        results: dict[Cell, dict[str, Any]] = {}
        for cell in cells:
            hit = cache.get(cell)
            if hit is not None:
                results[cell] = hit
        todo = [c for c in cells if c not in results]
        errors: dict[Cell, str] = {}
        stream: Results
        if not todo:  # everything cached: start no worker, no Ray
            stream = _nothing()
        elif backend == "local":
            stream = _local(todo, min(workers, len(todo)), timeout_s)
        else:
            stream = _ray(todo, workers, address, timeout_s)
        # on a cluster (``address``), check that the nodes run this code (a local Ray or the
        # local backend run this very tree, which may be edited while the run is going on)
        fingerprint = code_fingerprint()
        with (
            _sigterm_exits(),
            contextlib.closing(stream),  # stop the workers at once if the loop raises
            tqdm(
                total=len(cells), initial=len(results), unit="cell", disable=not progress or None
            ) as bar,
        ):
            for cell, result in stream:
                bar.update(1)
                bar.set_postfix_str(f"{cell.env_id.split('/')[-1]} {cell.agent}", refresh=False)
                if result.get("user_error"):  # the same mistake would fail every cell: stop now
                    raise MedRobError(f"{cell.label()}: {result['error']}")
                if "error" in result:
                    errors[cell] = result["error"]
                    continue
                problem = check_result(result, cell)
                if problem is not None:
                    errors[cell] = f"{cell.label()}: invalid result ({problem})"
                    continue
                if address is not None and result.get("code") != fingerprint:
                    raise RuntimeError(
                        f"{cell.label()}: the worker runs different medrob_gym code "
                        f"({result.get('code')} != {fingerprint}); install the same version "
                        "everywhere"
                    )
                cache.put(cell, result)
                results[cell] = result
        cache.prune(keep={cell_key(c) for c in cells})
    return results, errors
