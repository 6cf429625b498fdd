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
    """Run ``fn(worker_id, job)`` for all jobs on ``nthreads`` threads (numba releases the GIL).

    Jobs are handed out as threads become free, for work whose results do not depend
    on which thread ran them (each job writes only its own result).
    """
    queue = list(range(len(jobs)))
    lock = threading.Lock()

    def next_job(w):
        with lock:
            return queue.pop(0) if queue else None

    return _run(len(jobs), nthreads, next_job, lambda w, i: fn(w, jobs[i]), progress, desc)


def run_partitioned(jobs_per_worker, fn, progress, desc):
    """Run ``fn(w, job)`` for the jobs of worker ``w`` on thread ``w`` (one thread per list).

    For work whose writes are partitioned by worker (each worker owns its output),
    so the jobs cannot migrate between threads; the order of every sum is fixed, so
    the result is the same bit for bit on every run.  Returns the results of all jobs.
    """
    flat = [(w, job) for w, jobs in enumerate(jobs_per_worker) for job in jobs]
    pos = [0] * len(jobs_per_worker)
    start = [sum(len(j) for j in jobs_per_worker[:w]) for w in range(len(jobs_per_worker))]

    def next_job(w):
        if pos[w] >= len(jobs_per_worker[w]):
            return None
        pos[w] += 1
        return start[w] + pos[w] - 1

    return _run(len(flat), len(jobs_per_worker), next_job, lambda w, i: fn(w, flat[i][1]),
                progress, desc)


def _run(njobs, nthreads, next_job, call, progress, desc):
    """The thread pool of :func:`run_threads` and :func:`run_partitioned`.

    The first exception stops the other threads after their current job and is
    re-raised; so is Ctrl-C (KeyboardInterrupt) in the main thread.
    """
    results = [None] * njobs
    stop = threading.Event()
    errors = []
    lock = threading.Lock()
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=njobs, desc=desc, leave=False)

    def worker(w):
        while not stop.is_set():
            i = next_job(w)
            if i is None:
                return
            try:
                results[i] = call(w, i)
            except BaseException as exc:  # pragma: no cover - re-raised below
                errors.append(exc)
                stop.set()
                return
            if bar is not None:
                with lock:
                    bar.update(1)

    threads = [threading.Thread(target=worker, args=(w,), daemon=True) for w in range(nthreads)]
    try:
        for t in threads:
            t.start()
        for t in threads:
            while t.is_alive():
                t.join(0.2)
    except KeyboardInterrupt:
        stop.set()                      # the workers finish their current job and return
        for t in threads:
            t.join()
        raise
    finally:
        if bar is not None:
            bar.close()
    if errors:
        raise errors[0]
    return results


def default_threads() -> int:
    env = os.environ.get("NLFEM_NUM_THREADS")
    if env:
        return max(1, int(env))
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover
        return max(1, os.cpu_count() or 1)
