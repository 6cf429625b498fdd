"""Timed steps of a run: :class:`Progress` prints each step and records its time.

Used by :func:`nlfem.app.run.run`, :func:`nlfem.app.problem.set_up` and the
distributed run (:mod:`nlfem.distributed.run`).
"""
from __future__ import annotations

import sys
import time
from contextlib import contextmanager

__all__ = ["Progress"]


class Progress:
    """Timed steps printed to stderr (silent when ``enabled`` is False).

    Use :meth:`step` as a context manager; the elapsed seconds are recorded in
    :attr:`times` under the step's key.
    """

    def __init__(self, enabled: bool = True, stream=None):
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.times: dict[str, float] = {}

    @contextmanager
    def step(self, key: str, text: str):
        """Time a step; print ``text ... 1.23 s`` when enabled."""
        if self.enabled:
            print(f"nlfem: {text} ...", file=self.stream, flush=True)
        t0 = time.perf_counter()
        yield
        dt = time.perf_counter() - t0
        self.times[key] = self.times.get(key, 0.0) + dt
        if self.enabled:
            print(f"nlfem: {text}: {dt:.2f} s", file=self.stream, flush=True)
