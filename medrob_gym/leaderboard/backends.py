"""Where the cells run: ``local`` (processes on this machine) or ``ray`` (Ray tasks).

Both backends run the same function (:func:`medrob_gym.leaderboard.runner.run_cell_safe`) on
the same cells, and every cell is seeded, so they return the same numbers; only the agent's
timings differ. :func:`run_cells` is the entry point: it skips the cells already in the cache,
stores each result as soon as it arrives (so an interrupted run loses at most the cells in
flight) and shows a progress bar over the cells.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from tqdm.auto import tqdm

from medrob_gym._validation import check_int, check_positive
from medrob_gym.errors import InvalidArgumentError, MedRobError
from medrob_gym.leaderboard.cache import CellCache, cell_key, code_fingerprint
from medrob_gym.leaderboard.grid import Cell
from medrob_gym.leaderboard.runner import init_worker, run_cell_safe

__all__ = ["BACKENDS", "MAX_LOCAL_WORKERS", "run_cells"]

BACKENDS: tuple[str, ...] = ("local", "ray")
#: the local backend never starts more worker processes than this
MAX_LOCAL_WORKERS = 2

Results = Iterator[tuple[Cell, dict[str, Any]]]


def _pool_worker() -> None:
    # Ctrl-C goes to the whole process group: the parent handles it and stops the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    init_worker()


def _local(cells: Sequence[Cell], workers: int, timeout_s: float) -> Results:
    if workers == 1:  # in this process: no start-up cost, easiest to debug
        for cell in cells:
            yield cell, run_cell_safe(cell)
        return
    # spawn: fresh interpreters (no forked torch/MuJoCo state), the same on every platform
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_pool_worker)
    futures = {pool.submit(run_cell_safe, cell): cell for cell in cells}
    finished = False
    try:
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=timeout_s, return_when=FIRST_COMPLETED)
            if not done:
                raise TimeoutError(f"no cell finished within {timeout_s:g} s")
            for fut in sorted(done, key=lambda f: cells.index(futures[f])):
                yield futures[fut], fut.result()
        finished = True
    finally:
        if not finished:  # Ctrl-C, timeout, error: stop the cells in flight now
            # (the executor has no public way to stop running calls; its process table does)
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
        pool.shutdown(wait=finished, cancel_futures=True)


def _ray(cells: Sequence[Cell], workers: int, address: str | None, timeout_s: float) -> Results:
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - ray is in the dev extras
        raise InvalidArgumentError(
            "--backend ray: Ray is not installed; pip install 'medrob_gym[ray]'"
        ) from exc
    started = not ray.is_initialized()
    if started:
        ray.init(
            address=address,
            num_cpus=None if address else workers,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
    remote = ray.remote(num_cpus=1, max_retries=0)(run_cell_safe)
    refs: dict[Any, Cell] = {remote.remote(cell): cell for cell in cells}
    try:
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1, timeout=timeout_s)
            if not done:
                raise TimeoutError(f"no Ray task finished within {timeout_s:g} s")
            for ref in done:
                yield refs.pop(ref), ray.get(ref)
    finally:
        for ref in refs:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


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

    ``timeout_s`` bounds the wait for the *next* cell to finish (a hung agent fails the run
    instead of hanging it).
    """
    if backend not in BACKENDS:
        raise InvalidArgumentError(f"--backend: must be one of {', '.join(BACKENDS)}")
    check_int(workers, "--workers", minimum=1)
    check_positive(timeout_s, "--cell-timeout")
    if backend == "local":
        workers = min(workers, MAX_LOCAL_WORKERS, os.cpu_count() or 1)
    cache = cache or CellCache(None)
    results: dict[Cell, dict[str, Any]] = {}
    for cell in cells:
        hit = cache.get(cell)
        if hit is not None:
            results[cell] = hit
    todo = [c for c in cells if c not in results]
    errors: dict[Cell, str] = {}
    stream: Results
    if not todo:  # everything cached: start no worker, no Ray
        stream = iter(())
    elif backend == "local":
        stream = _local(todo, min(workers, len(todo)), timeout_s)
    else:
        stream = _ray(todo, workers, address, timeout_s)
    # on a cluster (``address``), check that the nodes run this code (a local Ray or the
    # local backend run this very tree, which may be edited while the run is going on)
    fingerprint = code_fingerprint()
    with tqdm(
        total=len(cells), initial=len(results), unit="cell", disable=not progress or None
    ) as bar:
        for cell, result in stream:
            bar.update(1)
            bar.set_postfix_str(f"{cell.env_id.split('/')[-1]} {cell.agent}", refresh=False)
            if result.get("user_error"):  # the same mistake would fail every cell: stop now
                raise MedRobError(f"{cell.label()}: {result['error']}")
            if "error" in result:
                errors[cell] = result["error"]
                continue
            if address is not None and result.get("code") != fingerprint:
                raise RuntimeError(
                    f"{cell.label()}: the worker runs different medrob_gym code "
                    f"({result.get('code')} != {fingerprint}); install the same version everywhere"
                )
            cache.put(cell, result)
            results[cell] = result
    cache.prune(keep={cell_key(c) for c in cells})
    return results, errors
