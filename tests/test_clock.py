"""Timing helpers: the thread CPU clock used by the runners and the benchmarks' rates over repeats."""

from __future__ import annotations

import itertools

import pytest

from amrls.utils.clock import measure_rates, thread_cpu_time


def test_thread_cpu_time_advances_with_work():
    start = thread_cpu_time()
    total = sum(i * i for i in range(200_000))
    assert total > 0 and thread_cpu_time() > start


def test_measure_rates_reports_the_fastest_and_the_median_repeat():
    # A fake clock: the three repeats take 4 s, 1 s and 2 s for 100 steps each.
    ticks = itertools.chain.from_iterable((t, t + d) for t, d in ((0.0, 4.0), (10.0, 1.0), (20.0, 2.0)))
    rates = measure_rates(lambda: 100, repeats=3, timer=lambda: next(ticks))
    assert rates.best == 100.0 and rates.median == 50.0


def test_measure_rates_needs_a_repeat():
    with pytest.raises(ValueError, match="repeats must be ≥ 1"):
        measure_rates(lambda: 1, repeats=0)

