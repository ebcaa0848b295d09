"""The benchmark's summary over processes (``benchmarks/spread.py``)."""

from __future__ import annotations

from amrls.bench import PER_CORE_TARGETS, spread
from amrls.utils.clock import Rates


def test_spread_summarises_the_fastest_repeats_over_processes():
    single, amrls = PER_CORE_TARGETS  # the two per-core lines, targets 10 M and 3 M
    processes = [{single: Rates(rate, rate / 2), amrls: Rates(4e6, 1.0)} for rate in (9.0e6, 10.5e6, 10.0e6)]
    rows = {name: rest for name, *rest in spread(processes)}
    assert rows[single] == [9.0e6, 10.0e6, 10.5e6, 2]  # lowest, median, highest, processes at ≥ 10 M
    assert rows[amrls] == [4e6, 4e6, 4e6, 3]
