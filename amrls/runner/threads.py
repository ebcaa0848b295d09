"""How many threads the compiled ``prange`` loops use."""

from __future__ import annotations

from contextlib import contextmanager

import numba


def resolve_threads(jobs: int | None) -> int:
    """The threads ``jobs`` means: itself, capped at the cores numba has; ``None``, every one of them."""
    available = numba.config.NUMBA_NUM_THREADS
    return max(1, min(jobs or available, available))


@contextmanager
def numba_threads(jobs: int | None):
    """Run the enclosed compiled loops on ``jobs`` threads (default: all cores), then restore the count.

    Results never depend on it: every run carries its own random stream.
    """
    if jobs is not None and jobs < 1:
        raise ValueError(f"jobs must be ≥ 1, got {jobs}")
    previous = numba.get_num_threads()
    numba.set_num_threads(resolve_threads(jobs))
    try:
        yield
    finally:
        numba.set_num_threads(previous)
