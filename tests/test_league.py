"""The league (amrls.experiments.league), the faults it injects (LearnerSpec.fault) and its equal-budget comparison."""

from __future__ import annotations

import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pytest

from amrls import EnsembleSpec, LearnerSpec
from amrls.experiments import EXPERIMENTS, STUDIES, league, maze, resolve_ids
from amrls.experiments.base import write_outputs
from amrls.exploration import ExplorationSpec
from amrls.runner.maze import run_maze
from amrls.weights import WeightSpec


def test_the_league_is_not_part_of_reproduce_all():
    assert "league" in EXPERIMENTS and "league" not in resolve_ids(["all"])
    assert resolve_ids(["league"]) == ["league"]


def test_every_setting_builds_its_grid_from_the_section_modules():
    # Building conditions runs nothing; each setting has its members and its grid (WQV left out for mixed
    # algorithms), and the dissertation's pair is in the grid.
    for setting in league.SETTINGS.values():
        conditions = STUDIES[league._study_key(setting.id)].conditions()
        members = [label for label in conditions if label.startswith("member ")]
        assert len(members) == len(setting.learners) == 3
        pairs = setting.pairs()
        assert len(conditions) == 3 + len(pairs)
        assert league.pair_label(*setting.dissertation) in conditions
        mixed = len({s.algorithm for s in setting.learners}) > 1
        assert (("wqv", "fixed") in pairs) == (not mixed)
    assert len(league.SETTINGS) == 11


@pytest.fixture(scope="module")
def maze_league(tmp_path_factory):
    """The league's table-5.1 setting and its fault study at 2 runs, through write_outputs."""
    keys = (league._study_key("table-5.1"), league._study_key("table-5.1", "faults"))
    results = {key: STUDIES[key].run(2, 0, None) for key in keys}
    experiment = dataclasses.replace(EXPERIMENTS["league"], studies=keys)
    out = tmp_path_factory.mktemp("league") / "league"
    records, _ = write_outputs(out, experiment, results, 2, 0)
    return results, records, out


def test_the_league_report_has_its_tables(maze_league):
    results, records, out = maze_league
    setting = league.SETTINGS["table-5.1"]
    report = (out / "report.md").read_text()
    for heading in ("## The league", "### table-5.1", "## Ranking", "## AMRLS against searching",
                    "## Fault tolerance", "## Closing note"):
        assert heading in report
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary) == len(records) == 3 + 2 * len(setting.pairs())
    ratios = {(r["row"], r["column"], r["metric"]): r["mean"] for r in summary}
    # A cell's two ratios are one mean over the best and over the worst member's mean.
    means = league.member_means(setting, results[league._study_key("table-5.1")])
    assert ratios["table-5.1 WMV", "hedge", "AMRLS / best member"] * min(means) == pytest.approx(
        ratios["table-5.1 WMV", "hedge", "AMRLS / worst member"] * max(means))
    # Learning: on the maze every ensemble does far better than its worst member (λ = 0.01, the slowest) on
    # average (0.50-0.94 at 20 runs, seed 0).
    worst = [v for (_, _, metric), v in ratios.items() if metric == "AMRLS / worst member"]
    assert np.mean(worst) < 0.97
    rank = league.ranking(results)
    assert len(rank) == len(setting.pairs()) and rank[0][1] <= rank[-1][1]


def test_the_fault_table_measures_a_loss(maze_league):
    results, _, _ = maze_league
    setting = league.SETTINGS["table-5.1"]
    losses = league.fault_losses(setting, results[league._study_key("table-5.1")],
                                 results[league._study_key("table-5.1", "faults")])
    assert set(losses[league.pair_label("wmv", "fixed")]) == set(league.FAULTS)
    # A member that recommends its worst action costs a majority vote with equal weights the most.
    wmv = losses[league.pair_label("wmv", "fixed")]
    assert wmv["argmin"] > 1.2 and wmv["argmin"] > wmv["frozen"]
    assert all(np.isfinite(v) for row in losses.values() for v in row.values())


def test_equal_budget_by_hand():
    # Two members, one AMRLS run of 10 episodes: B = its first 5 episodes = 50 steps; AMRLS is scored on
    # episode 6 (10 // 10 = 1 episode window): 4 steps. Each member gets 25 steps: member 0 (episodes of 5)
    # finishes 5 episodes, its last one has 5 steps, and is scored on its 6th: 5; member 1 (episodes of 12
    # then 3) finishes 2 episodes (12 + 12 = 24), judged on 12: member 0 is kept, the search scores 5.
    setting = dataclasses.replace(league.SETTINGS["table-5.1"], learners=league.SETTINGS["table-5.1"].learners[:2],
                                  labels=("a", "b"))
    amrls = SimpleNamespace(steps=np.array([[10] * 5 + [4] * 5]), run_index=np.arange(1))
    study = {"member a": SimpleNamespace(steps=np.array([[5] * 10])),
             "member b": SimpleNamespace(steps=np.array([[12, 12, 3, 3, 3, 3, 3, 3, 3, 3]])), "X": amrls}
    assert league.equal_budget(setting, study, "X") == (4.0, 5.0)


def test_equal_budget_on_a_success_task():
    setting = dataclasses.replace(league.SETTINGS["table-5.9"])
    budgets = league.BALANCE_BUDGETS
    amrls = SimpleNamespace(success=np.array([True, True, False]), total_steps=np.array([budgets[0], budgets[1], 10]))
    member = SimpleNamespace(success=np.array([True, False, False]), total_steps=np.array([budgets[0] // 3, 0, 0]))
    other = SimpleNamespace(success=np.array([False, True, True]), total_steps=np.array([0, budgets[1], budgets[0]]))
    study = {"member AC(λ)": member, "member Q(λ)": other, "member SARSA(λ)": other, "X": amrls}
    found_a, found_s = league.equal_budget(setting, study, "X")
    assert found_a == pytest.approx([100 / 3, 200 / 3])
    assert found_s == pytest.approx([100 / 3, 200 / 3])  # run 0 by the first member; run 2 within 3e6 / 3


def test_unknown_fault_is_one_clear_error():
    with pytest.raises(ValueError, match="unknown learner fault 'broken'"):
        LearnerSpec("q", fault="broken")
    assert "fault" not in LearnerSpec("q").to_dict()  # a healthy learner is described as before
    assert LearnerSpec("q", fault="argmin").to_dict()["fault"] == "argmin"


def _twins(fault, rule="wqv"):
    """A healthy SARSA(λ) and its faulty twin, fixed equal weights, on the maze; the learned state."""
    learner = maze.sarsa(0.5)
    spec = EnsembleSpec((learner, dataclasses.replace(learner, fault=fault)), rule=rule, weights=WeightSpec("fixed"),
                        exploration=ExplorationSpec("epsilon_greedy", start=0.1))
    return run_maze(spec, maze.maze(), runs=2, episodes=5, seed=1, stream=2, keep_state=True)


@pytest.mark.parametrize("fault", ["argmin", "random"])
def test_a_faulty_member_reports_faulty_values_but_learns_true_ones(fault):
    # Both twins learn from the same executed transitions; if the faulty one's true values were not restored
    # before its TD update, it would bootstrap from the faulty ones and its weights would differ.
    records = _twins(fault)
    W = records.state.W
    assert np.abs(W[:, 0]).sum() > 0 and np.array_equal(W[:, 0], W[:, 1])


def test_an_argmin_twin_cancels_a_q_value_average():
    # Under WQV with equal weights, Q + (−Q) scores every action 0: the ensemble acts at random and needs
    # far more steps than the healthy learner alone.
    alone = run_maze(EnsembleSpec((maze.sarsa(0.5),), rule="wqv", exploration=ExplorationSpec(start=0.1)),
                     maze.maze(), runs=2, episodes=5, seed=1, stream=2)
    assert _twins("argmin").steps[:, -2:].mean() > 3 * alone.steps[:, -2:].mean()


def test_frozen_and_nan_members():
    frozen = _twins("frozen", "wmv").state
    assert (frozen.W[:, 1] == 0).all() and np.abs(frozen.W[:, 0]).sum() > 0
    nan = _twins("nan", "wmv").state
    assert np.isnan(nan.W[:, 1]).all() and np.isfinite(nan.W[:, 0]).all()
