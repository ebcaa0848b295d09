"""Dispatch by code that cannot fall through, and a cache that notices an edited rule table.

Every rule, learner and weight method registers its kernels with its table entry
(``amrls.utils.jit.CodeTable``); a spec refuses a code without one when it is
made; the ensemble's kernels compile one explicit branch per code of their
``KernelSet`` (carried by the ``CompiledEnsemble``'s numba type) and their last
branch raises. The type's fingerprint covers the tables, so numba's on-disk
cache compiles afresh after a table is edited (a subprocess with its own
``NUMBA_CACHE_DIR`` edits a copy of the package).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

import amrls
from amrls.aggregation import rules as r
from amrls.aggregation.registry import RULES
from amrls.ensemble import EnsembleSpec
from amrls.ensemble import core
from amrls.learners import ALGORITHMS, LearnerSpec
from amrls.learners import kernels as lk
from amrls.utils.jit import JIT_DISABLED, KernelSet
from amrls.weights import WEIGHT_METHODS, WeightSpec
from amrls.weights.online import WEIGHT_KERNELS

SARSA = LearnerSpec("sarsa_lambda", lam=0.5)


def test_every_registered_code_has_its_kernels():
    for table, registered in ((r.RULE_KERNELS, {i.code for i in RULES.values()}),
                              (lk.LEARNER_KERNELS, {i.code for i in ALGORITHMS.values()}),
                              (WEIGHT_KERNELS, {i.code for i in WEIGHT_METHODS.values()})):
        assert set(table.codes()) == registered, table.what
        for hook in table.tables.values():
            assert set(hook) == registered, table.what  # an explicit entry (None: nothing to do) per code


def test_a_rule_without_a_kernel_is_refused_when_the_spec_is_made(monkeypatch):
    monkeypatch.setitem(RULES, "wxx", dataclasses.replace(RULES["wmv"], code=99))
    with pytest.raises(ValueError, match="aggregation rule 'wxx' has code 99, which has no kernel registered"):
        EnsembleSpec((SARSA,), rule="wxx")


def test_a_learner_or_weight_method_without_a_kernel_is_refused_when_the_spec_is_made(monkeypatch):
    monkeypatch.setitem(WEIGHT_METHODS, "odd", dataclasses.replace(WEIGHT_METHODS["fixed"], code=42))
    with pytest.raises(ValueError, match="weight method 'odd' has code 42, which has no kernel registered"):
        EnsembleSpec((SARSA,), weights=WeightSpec("odd"))
    spec = EnsembleSpec((SARSA,))
    monkeypatch.setitem(ALGORITHMS, "sarsa_lambda", dataclasses.replace(ALGORITHMS["sarsa_lambda"], code=17))
    with pytest.raises(ValueError, match="learner algorithm 'sarsa_lambda' has code 17, which has no kernel"):
        EnsembleSpec(spec.learners)


def test_a_registration_under_a_taken_code_with_other_kernels_is_refused():
    with pytest.raises(ValueError, match="code 2 is registered already"):
        r.RULE_KERNELS.register(r.MAJORITY, kernel=(r.borda_count, "values, weights, m, n, scores"))


def test_the_kernel_set_is_the_base_codes_or_all_and_part_of_the_numba_type():
    base = EnsembleSpec((SARSA,) * 2, rule="wbc").compile().kernels
    assert EnsembleSpec((LearnerSpec("q_lambda", lam=0.5),), rule="mv",
                        weights=WeightSpec("hill_climber")).compile().kernels == base
    assert r.INSTANT_RUNOFF not in base.codes("rule") and lk.R_LEARNING not in base.codes("learner")
    for extra in (EnsembleSpec((SARSA,), rule="wirv"), EnsembleSpec((LearnerSpec("r_learning"),)),
                  EnsembleSpec((SARSA,), weights=WeightSpec("hedge"))):
        full = extra.compile().kernels
        assert full != base and full.codes("rule") == r.RULE_KERNELS.codes()
        if not JIT_DISABLED:
            assert numba.typeof(extra.compile()) != numba.typeof(EnsembleSpec((SARSA,)).compile())


def test_the_fingerprint_covers_the_tables(monkeypatch):
    before = core.kernel_fingerprint()
    core.kernel_fingerprint.cache_clear()
    monkeypatch.setitem(RULES, "bc", dataclasses.replace(RULES["bc"], information="probability"))
    try:
        assert core.kernel_fingerprint() != before
    finally:
        core.kernel_fingerprint.cache_clear()


def _aggregate_with(kernels, rule):
    scores, work = np.zeros(3), np.zeros((3, 3))
    values = np.array([[0.0, 1.0, 2.0], [2.0, 1.0, 0.0], [0.0, 3.0, 1.0]])
    votes = np.array([2, 0, 1])
    r.aggregate_in(kernels, rule, values, values, votes, np.ones(3), 3, 3, np.ones(4, dtype=np.uint64), scores, work)
    return scores


_aggregate_compiled = _aggregate_with if JIT_DISABLED else numba.njit(_aggregate_with)


def test_a_code_outside_the_kernel_set_raises_instead_of_running_another_rule():
    only_majority = KernelSet({"rule": (r.MAJORITY,)}, "test")
    assert list(_aggregate_compiled(only_majority, r.MAJORITY)) == [1.0, 1.0, 1.0]  # no majority: all voted
    with pytest.raises(ValueError, match="aggregation rule code the ensemble's kernels were not compiled for"):
        _aggregate_compiled(only_majority, r.BORDA)


def test_a_kernel_set_naming_an_unregistered_code_does_not_compile():
    with pytest.raises(ValueError, match=r"aggregate_in: no entry for aggregation rule code\(s\) \[99\]"):
        _aggregate_compiled(KernelSet({"rule": (r.MAJORITY, 99)}, "test"), r.MAJORITY)


# -- the on-disk cache after a rule table is edited -------------------------------------------------------

_PROBE = """
import sys
sys.path.insert(0, {tree!r})
import amrls
assert amrls.__file__.startswith({tree!r}), amrls.__file__
from numba import njit
from amrls.aggregation.registry import NEEDS_PROBABILITIES, needs_probabilities_in
from amrls.ensemble import EnsembleSpec
from amrls.learners import LearnerSpec

@njit(cache=True)
def typed(ensemble):  # reads the table through the ensemble's type: its fingerprint covers the table
    return needs_probabilities_in(ensemble.kernels, ensemble.rule)

@njit(cache=True)
def frozen(rule):  # reads the table as a global array, which numba freezes into the cached code
    return NEEDS_PROBABILITIES[rule]

compiled = EnsembleSpec((LearnerSpec("sarsa"),), rule="bc").compile()
answers = typed(compiled), frozen(compiled.rule)
hits = [sum(function.stats.cache_hits.values()) for function in (typed, frozen)]
print(answers[0], hits[0], answers[1], hits[1])
"""


@pytest.mark.skipif(JIT_DISABLED, reason="the on-disk cache exists only compiled")
def test_an_edited_rule_table_is_not_answered_from_the_cache(tmp_path):
    tree = tmp_path / "tree"
    shutil.copytree(Path(amrls.__file__).parent, tree / "amrls", ignore=shutil.ignore_patterns("__pycache__"))
    probe = tmp_path / "probe.py"
    probe.write_text(_PROBE.format(tree=str(tree)))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "AMRLS_QUIET": "1"}
    env.pop("NUMBA_DISABLE_JIT", None)

    def run():
        out = subprocess.run([sys.executable, str(probe)], env=env, capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr[-2000:]
        typed, typed_hits, frozen, frozen_hits = out.stdout.split()
        return typed == "True", int(typed_hits), frozen == "True", int(frozen_hits)

    assert run() == (False, 0, False, 0)  # Borda reads ranks, not probabilities; compiled afresh
    assert run() == (False, 1, False, 1)  # both from the cache
    table = tree / "amrls" / "aggregation" / "registry.py"
    row = '(_r.BORDA, "bc", "borda", "rank", False,'
    assert row in table.read_text()
    table.write_text(table.read_text().replace(row, '(_r.BORDA, "bc", "borda", "probability", False,'))
    # The ensemble's kernel notices: a new fingerprint, no cache entry, compiled afresh with the edited table.
    # The global array's reader is answered from the cache with the table as it was (numba's own rule).
    assert run() == (True, 0, False, 1)

