"""Where a sweep's independent jobs run: in this process, on a pool of processes, or on Dask.

:func:`map_jobs` calls ``fn(*args)`` for every job and hands each result to ``on_done`` as
it arrives, whatever the backend:

* ``scheduler=None, workers=1`` -- serially, in this process;
* ``scheduler=None, workers=n`` -- ``n`` spawned processes (one search thread each);
* ``scheduler="dask"`` -- a local Dask cluster of ``workers`` single-threaded processes;
* ``scheduler="tcp://host:port"`` -- the Dask cluster at that address. Jobs write their
  results into the run folder, so it must be on a filesystem every worker sees.

A job's result depends only on its arguments (each job seeds itself), so every backend
gives the same results; with a time budget per decision, the search still depends on the
machine's load, which only a trial cap removes.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Iterable, Sequence

from ..errors import InvalidConfigError

__all__ = ["map_jobs", "check_scheduler"]


def _one_thread() -> None:
    os.environ["RAYON_NUM_THREADS"] = "1"


def check_scheduler(scheduler: str | None) -> str | None:
    """``None``, ``"dask"`` or a Dask scheduler address (``tcp://``, ``tls://``, ...)."""
    if scheduler is None or scheduler == "dask":
        return scheduler
    if not isinstance(scheduler, str) or "://" not in scheduler:
        raise InvalidConfigError(f"scheduler: expected None, 'dask' or a Dask scheduler address "
                                 f"such as 'tcp://host:8786', got {scheduler!r}")
    return scheduler


def map_jobs(fn: Callable[..., Any], jobs: Sequence[tuple], *, workers: int = 1,
             scheduler: str | None = None, on_done: Callable[[Any], None] | None = None) -> None:
    """Run ``fn(*job)`` for every job (module docs); ``on_done(result)`` per finished job.
    An exception in a job cancels the rest and is raised here."""
    scheduler = check_scheduler(scheduler)
    jobs = list(jobs)
    done = on_done or (lambda _r: None)
    if not jobs:
        return
    if scheduler is not None:
        _dask(fn, jobs, workers, scheduler, done)
    elif workers <= 1 or len(jobs) == 1:
        for job in jobs:
            done(fn(*job))
    else:
        _processes(fn, jobs, workers, done)


def _processes(fn, jobs: Iterable[tuple], workers: int, done) -> None:
    import concurrent.futures as cf
    import multiprocessing as mp

    with cf.ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"),
                                initializer=_one_thread) as pool:
        futures = [pool.submit(fn, *job) for job in jobs]
        try:
            for f in cf.as_completed(futures):
                done(f.result())
        except BaseException:
            for f in futures:
                f.cancel()
            raise


def _dask(fn, jobs: list[tuple], workers: int, scheduler: str, done) -> None:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:  # pragma: no cover - an optional dependency
        raise InvalidConfigError("scheduler: Dask sweeps need the 'distributed' package "
                                 "(pip install 'dask[distributed]')") from None
    cluster = None
    if scheduler == "dask":
        cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=40)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError) as exc:
            raise InvalidConfigError(f"scheduler: cannot reach {scheduler!r} ({exc})") from None
    try:
        client.run(_one_thread)
        futures = [client.submit(fn, *job, pure=False) for job in jobs]
        try:
            for f in as_completed(futures):
                done(f.result())
        except BaseException:
            client.cancel(futures)
            raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
