"""Where the combinations run: a local process pool, or a Dask distributed cluster.

Both call the same pure `run_combo(combo, out)`, which writes into `out/<combo folder>` and
returns the row, so the results do not depend on the executor (timings aside). With Dask the
workers write the folders themselves: `out` must be a path every worker sees (a shared file
system; on one machine, any folder; `twin matrix` makes it absolute).

Neither waits for ever nor dies with a worker: a worker killed by a signal fails its row only;
Ctrl-C kills the local pool's workers at once (they ignore SIGINT themselves); a Dask cluster
with no worker for `worker_timeout` seconds ends the run with a message.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from ..parallel import ONE_THREAD

if TYPE_CHECKING:
    from .combos import Combo

    OnRow = Callable[[Combo, dict[str, Any]], None]

# Every `twin` command's parser takes the --executor choices from here: run_combo, and the
# rest of twin.matrix with it, is imported where the combinations run.
EXECUTORS = ("local", "dask")
# Seconds a Dask run waits with no worker before it gives up (--worker-timeout).
WORKER_TIMEOUT = 60.0
CRASHED = "worker process died (a crash in native code?); rerun to retry"


def crashed_row(combo: Combo) -> dict[str, Any]:
    """The row of a combination whose worker died: not recorded as done, so a rerun retries."""
    return {**combo.ident, "status": "failed", "reason": CRASHED}


def default_jobs() -> int:
    return os.cpu_count() or 1


# prctl option from linux/prctl.h: the signal a process gets when its parent ends.
PR_SET_PDEATHSIG = 1


def _worker_init(parent: int) -> None:
    """Send a worker's stdout (native libraries print banners there) to stderr: the parent's
    stdout carries only the table. Leave Ctrl-C to the parent, which ends the workers itself
    (the terminal sends SIGINT to the whole process group). And end the worker with its parent
    (pid `parent`): a pool worker whose parent was killed (SIGTERM from a job scheduler, say)
    would otherwise wait for work for ever, holding its memory."""
    os.dup2(2, 1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform == "linux":
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:  # it ended before the signal was asked for
        os._exit(1)


def run_local(combos: Sequence[Combo], out: str, on_row: OnRow, jobs: int | None = None) -> None:
    """Run in a pool of `jobs` spawned processes (one with jobs 1: never in this process,
    whose death in a plugin's native code would lose the table).

    A worker that dies breaks the whole pool; the unfinished ones are then rerun one at a time,
    so the combination that kills its worker is found and only it is lost.
    """
    queue, workers = list(combos), jobs or default_jobs()
    context = multiprocessing.get_context("spawn")  # fork would copy PyBullet and thread state
    saved = {name: os.environ.get(name) for name in ONE_THREAD}
    os.environ.update(ONE_THREAD)  # read by the spawned workers as they import numpy
    try:
        _pool_rounds(queue, workers, out, on_row, context)
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _pool_rounds(queue: list[Combo], workers: int, out: str, on_row: OnRow, context) -> None:
    from .run_one import run_combo

    while queue:
        broken: list[Combo] = []
        pool = ProcessPoolExecutor(min(workers, len(queue)), mp_context=context,
                                   initializer=_worker_init, initargs=(os.getpid(),))
        try:
            futures = {pool.submit(run_combo, combo, out): combo for combo in queue}
            for future in as_completed(futures):
                try:
                    on_row(futures[future], future.result())
                except BrokenProcessPool:
                    broken.append(futures[future])
        except BaseException:  # Ctrl-C: the rows running now are dropped, not waited for
            _kill_pool(pool)
            raise
        pool.shutdown()
        order = {id(c): i for i, c in enumerate(queue)}
        queue = sorted(broken, key=lambda c: order[id(c)])
        if queue and workers == 1:  # one at a time: the first unfinished one killed its worker
            on_row(queue[0], crashed_row(queue[0]))
            queue = queue[1:]
        workers = 1


def _kill_pool(pool: ProcessPoolExecutor) -> None:
    """End a pool at once: its workers killed, its queued work cancelled. The executor has no
    public way to stop running calls; a killed worker leaves its folder without done.json, so a
    rerun redoes it."""
    processes = list((pool._processes or {}).values())
    for process in processes:
        process.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.join()


# How often a Dask run looks for finished rows and for workers, s.
POLL = 0.2


def run_dask(combos: Sequence[Combo], out: str, on_row: OnRow, scheduler: str,
             worker_timeout: float) -> None:
    """Run on the Dask cluster whose scheduler listens at `scheduler` (e.g. tcp://host:8786).

    A cluster with no worker for `worker_timeout` seconds (none ever joined, or the last one
    died) ends the run with an InputError: the scheduler would keep the work waiting for ever.
    """
    try:
        from distributed import Client, KilledWorker, as_completed
    except ImportError:
        raise InputError("--executor dask needs dask.distributed: pip install .[dask]",
                         stage="matrix") from None
    from .run_one import run_combo

    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {exc}",
                         stage="matrix") from None
    with client:
        futures = client.map(run_combo, list(combos), [out] * len(combos), pure=False)
        by_key = {f.key: c for f, c in zip(futures, combos, strict=True)}
        finished = as_completed(futures)
        alone_since: float | None = None
        try:
            while not finished.is_empty():
                for future in finished.next_batch(block=False):
                    combo = by_key[future.key]
                    try:
                        on_row(combo, future.result())
                    except KilledWorker:
                        on_row(combo, crashed_row(combo))
                if client.nthreads():
                    alone_since = None
                elif alone_since is None:
                    alone_since = time.monotonic()
                elif time.monotonic() - alone_since > worker_timeout:
                    raise InputError(f"the Dask scheduler at {scheduler} has had no worker for "
                                     f"{worker_timeout:g} s (none joined, or the last died); "
                                     "start workers (dask worker "
                                     f"{scheduler}) and run the same command again",
                                     stage="matrix")
                time.sleep(POLL)
        finally:
            client.cancel(futures)


def check_executor(executor: str, jobs: int | None, scheduler: str | None) -> None:
    """Refuse bad executor options before anything is written."""
    if executor not in EXECUTORS:
        raise InputError(f"unknown executor '{executor}' (choose {', '.join(EXECUTORS)})",
                         stage="matrix")
    if jobs is not None and jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {jobs}", stage="matrix")
    if executor == "dask" and not scheduler:
        raise InputError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)",
                         stage="matrix")


def run_combos(combos: Sequence[Combo], out: str, on_row: OnRow, executor: str = "local",
               jobs: int | None = None, scheduler: str | None = None,
               worker_timeout: float = WORKER_TIMEOUT) -> None:
    from .sampling import samplers_first

    check_executor(executor, jobs, scheduler)
    if not combos:
        return
    combos = samplers_first(combos)
    if executor == "dask":
        run_dask(combos, out, on_row, str(scheduler), worker_timeout)
    else:
        run_local(combos, out, on_row, jobs)
