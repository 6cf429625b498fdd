"""Threads for the JIT kernels: work units, a thread pool with progress, the default count.

The kernels release the GIL (numba ``nogil``), so plain Python threads run them
in parallel; each job is a contiguous range of element groups.
"""
from __future__ import annotations

import os
import threading

__all__ = ["chunks", "run_threads", "run_partitioned", "default_threads"]


def chunks(ne: int, nthreads: int, target: int | None):
    size = target or max(16, min(2048, ne // (8 * nthreads) + 1))
    return [(a, min(ne, a + size)) for a in range(0, ne, size)]


def run_threads(jobs, fn, nthreads, progress, desc):
    """Run ``fn(worker_id, job)`` for all jobs on ``nthreads`` threads (numba releases the GIL)."""
    results = [None] * len(jobs)
    lock = threading.Lock()
    nxt = [0]
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=len(jobs), desc=desc, leave=False)
    errors = []

    def worker(wid):
        while True:
            with lock:
                i = nxt[0]
                nxt[0] += 1
            if i >= len(jobs) or errors:
                return
            try:
                results[i] = fn(wid, jobs[i])
            except BaseException as exc:  # pragma: no cover - re-raised below
                errors.append(exc)
                return
            if bar is not None:
                with lock:
                    bar.update(1)

    threads = [threading.Thread(target=worker, args=(w,)) for w in range(nthreads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if bar is not None:
        bar.close()
    if errors:
        raise errors[0]
    return results


def run_partitioned(jobs_per_worker, fn, progress, desc):
    """Run ``fn(w, job)`` for the jobs of worker ``w`` on thread ``w`` (one thread per list).

    For work whose writes are partitioned by worker (each worker owns its output),
    so the jobs cannot migrate between threads.  Returns the results of all jobs.
    """
    n = len(jobs_per_worker)
    results = [[None] * len(j) for j in jobs_per_worker]
    lock = threading.Lock()
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=sum(len(j) for j in jobs_per_worker), desc=desc, leave=False)
    errors = []

    def worker(w):
        for i, job in enumerate(jobs_per_worker[w]):
            if errors:
                return
            try:
                results[w][i] = fn(w, job)
            except BaseException as exc:  # pragma: no cover - re-raised below
                errors.append(exc)
                return
            if bar is not None:
                with lock:
                    bar.update(1)

    threads = [threading.Thread(target=worker, args=(w,)) for w in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if bar is not None:
        bar.close()
    if errors:
        raise errors[0]
    return [r for rs in results for r in rs]


def default_threads() -> int:
    env = os.environ.get("NLFEM_NUM_THREADS")
    if env:
        return max(1, int(env))
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover
        return max(1, os.cpu_count() or 1)
