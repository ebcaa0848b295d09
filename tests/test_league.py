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
from amrls.runner.control import run_maze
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
    # Three metrics for each member and, as AMRLS / best and AMRLS / worst member, for each pair.
    assert len(summary) == len(records) == 3 * 3 + 2 * 3 * len(setting.pairs())
    ratios = {(r["row"], r["column"], r["metric"]): r["mean"] for r in summary}
    # A cell's two ratios are one mean over the best and over the worst member's mean.
    means = league.member_means(setting, results[league._study_key("table-5.1")])
    assert ratios["table-5.1 WMV", "hedge", "whole run: AMRLS / best member"] * min(means) == pytest.approx(
        ratios["table-5.1 WMV", "hedge", "whole run: AMRLS / worst member"] * max(means))
    # Learning: on the maze every ensemble does far better than its worst member (λ = 0.01, the slowest) on
    # average over the whole run (0.50-0.94 at 20 runs, seed 0).
    worst = [v for (_, _, metric), v in ratios.items() if metric == "whole run: AMRLS / worst member"]
    assert np.mean(worst) < 0.97
    rank = league.ranking(results)
    assert len(rank) == len(setting.pairs()) and rank[0][1] <= rank[-1][1]
    assert all(cells == 3 for *_, cells, _ in rank)  # one setting × three metrics
    assert "### Successive halving" in report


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


# --------------------------------------------------------------------------- three metrics, searches, the open league


def test_three_metrics_by_hand():
    # An open-league setting of cost = 1 − return. Two runs of 5 and 4 episodes (returns 0/1, padded with 0s):
    # whole = mean cost of the episodes run, steady = of the last 20 % (at least one episode: the last one),
    # greedy = 1 − the greedy policy's mean return.
    from amrls.experiments import league_open as lo

    task = lo.OpenTask("t", "t", "tabular", "FrozenLake-v1", bound=1.0, floor=0.05)
    setting = lo.OpenSetting("t x", "t", task, (LearnerSpec("q"),) * 2, ("a", "b"))
    rec = SimpleNamespace(returns=np.array([[0, 0, 1, 1, 1, 0.], [0, 1, 0, 1, 0, 0]]), episodes=np.array([5, 4]),
                          greedy=np.array([0.75, 0.5]))
    metrics = setting.metrics(rec)
    assert metrics["whole"] == pytest.approx([2 / 5, 2 / 4])
    assert metrics["steady"] == pytest.approx([0.0, 0.0])  # round(0.2 · 5) = 1 episode: the 5th; 4 → 1: the 4th
    assert metrics["greedy"] == pytest.approx([0.25, 0.5])
    # Ratios per metric against the best and the worst member of that metric; a 0 is raised to the floor.
    worse = SimpleNamespace(returns=np.array([[0, 0, 0, 0, 0, 0.]] * 2), episodes=np.array([5, 5]),
                            greedy=np.array([0.0, 0.0]))
    study = {"member a": rec, "member b": worse, "X": rec}
    cells = league.cell_ratios(setting, study, ["X"])["X"]
    assert cells["whole"][1:3] == pytest.approx((1.0, 0.45 / 1.0))
    assert cells["steady"][1:3] == pytest.approx((1.0, 0.05 / 1.0))
    assert cells["greedy"][1:3] == pytest.approx((1.0, 0.375 / 1.0))
    # The ranking pools every setting's metrics: a geometric mean over 3 cells, the worst, the cells within 5 %.
    (row,) = league.rank_cells([{"X": cells}])
    assert row[1:5] == (pytest.approx(1.0), pytest.approx(1.0), 3, 3)
    assert row[5] == pytest.approx(0.45)


def test_the_dissertation_league_has_no_early_window():
    # Every setting reads its whole run (the mountain car's metric was episodes 1-20) and its last 20 %.
    rec = SimpleNamespace(steps=np.arange(1, 101)[None, :].repeat(2, axis=0), greedy_steps=np.array([7.0, 9.0]),
                          episodes=np.array([100, 100]))
    values = league.SETTINGS["figure-5.13"].metrics(rec)
    assert values["whole"] == pytest.approx([50.5, 50.5])
    assert values["steady"] == pytest.approx([90.5, 90.5])  # episodes 81-100
    assert values["greedy"] == pytest.approx([7.0, 9.0])
    assert "1-100" in league.SETTINGS["figure-5.13"].metric


def test_successive_halving_schedule_and_budget_by_hand():
    from amrls.selection import RecordedArm, halving_schedule, successive_halving

    # 3 arms, B = 1200, half for the search: ⌈log2 3⌉ = 2 rounds of 300 steps, 3 × 100 then 2 × 150.
    assert halving_schedule(3, 1200) == [(3, 100), (2, 150)]
    assert halving_schedule(4, 8000) == [(4, 500), (2, 1000)]
    assert halving_schedule(3, 900, search_share=1.0, eta=3) == [(3, 300)]  # each on B/m, one round
    assert halving_schedule(1, 100) == []
    # Episodes of 10 steps; arm 1 returns the most, arm 2 the least.
    arms = [RecordedArm([10] * 200, [r] * 200) for r in (1.0, 3.0, 0.0)]
    result = successive_halving(arms, 1200)
    assert [(r.arms, r.steps, r.kept) for r in result.rounds] == [((0, 1, 2), 100, (0, 1)), ((0, 1), 150, (1,))]
    assert result.survivor == 1 and result.search_steps == 300 + 300
    # The survivor learns alone for the rest: 100 + 150 + 600 steps; in all exactly the budget.
    assert list(result.steps_used) == [250, 850, 100] and result.total_steps == 1200
    assert len(result.steps) == 120 and list(result.arm[:30]) == [0] * 10 + [1] * 10 + [2] * 10
    # An episode is never cut: a request of 15 steps from episodes of 10 runs 2 episodes.
    assert RecordedArm([10] * 5, [0.0] * 5).advance(15)[0].tolist() == [10, 10]


def test_successive_halving_keeps_the_member_that_learns():
    # Two live members on CliffWalking: Q-learning (α = 0.5), and its twin that acts on its values negated (the
    # argmin fault: it recommends its worst action, into the cliff, −100 a step). The search keeps the learner in
    # every run, at the budget's steps (plus at most an episode, 1,000 steps, per advance).
    from amrls.experiments import league_open as lo

    task = dataclasses.replace(lo.TASKS["cliff"], budget=4000, max_episodes=4000, greedy_episodes=1)
    learner = LearnerSpec("q", alpha=0.5, gamma=0.99)
    specs = tuple(EnsembleSpec((spec,), rule="wmv", weights=WeightSpec("accumulative"), exploration=lo.EXPLORATION)
                  for spec in (dataclasses.replace(learner, fault="argmin"), learner))
    records = lo.search(specs, task, (None, None), (("eta", 2), ("search_share", 0.5)), runs=3, seed=0, stream=5)
    assert list(records.survivor) == [1, 1, 1]
    assert (records.total_steps >= task.budget).all() and (records.total_steps <= task.budget + 3 * 1000).all()
    assert (records.search_steps >= 2000).all()  # one round of two arms at 1,000 steps each, whole episodes


def test_tabular_model_agrees_with_gymnasium_step_for_step():
    import gymnasium as gym

    from amrls.runner.budget import TabularMDP

    mdp = TabularMDP.from_gymnasium("CliffWalking-v1", cap=1000)
    env = gym.make("CliffWalking-v1")
    s, _ = env.reset(seed=0)
    assert mdp.start_cum[s] == 1.0 and (s == 0 or mdp.start_cum[s - 1] == 0.0)
    rng = np.random.default_rng(1)
    for _ in range(300):
        a = int(rng.integers(4))
        s2, r, terminated, _, _ = env.step(a)
        assert mdp.n_out[s, a] == 1 and (mdp.nxt[s, a, 0], mdp.rew[s, a, 0], mdp.done[s, a, 0]) == (s2, r, terminated)
        s = s2 if not terminated else env.reset()[0]
    slippery = TabularMDP.from_gymnasium("FrozenLake-v1")
    assert slippery.cap == 100 and np.allclose(slippery.cum[0, 0, :slippery.n_out[0, 0]], [1 / 3, 2 / 3, 1])
    with pytest.raises(ValueError, match="no time limit; give cap"):
        TabularMDP.from_gymnasium("CliffWalking-v1")


def test_the_greedy_evaluation_leaves_the_trained_state_as_it_was():
    from amrls.experiments import league_open as lo
    from amrls.runner.budget import greedy_tabular, run_tabular

    spec = lo.SETTINGS["frozenlake4 lambda"].ensemble("wnqv", "hedge")
    mdp = lo._model(lo.TASKS["frozenlake4"])
    rec = run_tabular(spec, mdp, runs=2, budget=2000, max_episodes=2000, seed=0, stream=3, keep_state=True)
    before = [np.array(field) for field in rec.state]
    first = greedy_tabular(spec, mdp, rec.state, episodes=50, seed=0, stream=3)
    assert all(np.array_equal(a, b) for a, b in zip(before, rec.state))
    assert np.array_equal(first, greedy_tabular(spec, mdp, rec.state, episodes=50, seed=0, stream=3))


@pytest.mark.parametrize("rule", ["wbc", "wmv"])
def test_a_lone_members_own_greedy_policy_is_the_ensembles(rule):
    # A one-member ensemble's member 0, sliced out of the trained state, is the ensemble: the same greedy
    # returns to the last bit, on the same evaluation stream.
    from amrls.experiments import league_open as lo
    from amrls.runner.budget import greedy_tabular, member_view, run_tabular

    setting = lo.SETTINGS["frozenlake4 lambda"]
    spec = setting.ensemble(rule, "accumulative", (0,))
    mdp = lo._model(setting.task)
    rec = run_tabular(spec, mdp, runs=3, budget=3000, max_episodes=3000, seed=0, stream=5, keep_state=True)
    ensemble = greedy_tabular(spec, mdp, rec.state, episodes=setting.task.greedy_episodes, seed=0, stream=5)
    assert np.array_equal(lo.member_greedy(setting, spec, rec.state, seed=0, stream=5)[:, 0], ensemble)
    assert ensemble.max() > 0  # it learned something to agree on
    one, alone = member_view(spec, rec.state, 0)
    assert np.array_equal(greedy_tabular(one, mdp, alone, episodes=200, seed=1, stream=5),
                          greedy_tabular(spec, mdp, rec.state, episodes=200, seed=1, stream=5))


def test_member_view_is_the_members_slice_of_a_trained_ensemble():
    from amrls.experiments import league_open as lo
    from amrls.runner.budget import member_view, run_tabular

    setting = lo.SETTINGS["frozenlake4 lambda"]
    spec = setting.ensemble("wbc", "accumulative")
    rec = run_tabular(spec, lo._model(setting.task), runs=2, budget=2000, max_episodes=2000, seed=0, stream=7,
                      keep_state=True)
    for k in range(3):
        one, alone = member_view(spec, rec.state, k)
        assert one.learners == (spec.learners[k],) and one.m == 1
        assert np.array_equal(alone.W[:, 0], rec.state.W[:, k]) and np.array_equal(alone.pos[:, 0], rec.state.pos[:, k])
        assert np.array_equal(alone.weights, np.ones((2, 1)))
    assert not np.array_equal(rec.state.W[:, 0], rec.state.W[:, 2])  # the members learned different tables
    greedy = lo.member_greedy(setting, spec, rec.state, seed=0, stream=7)
    assert greedy.shape == (2, 3) and np.isfinite(greedy).all()
    with pytest.raises(ValueError, match="member 3 is not one of the ensemble's 3 learners"):
        member_view(spec, rec.state, 3)


def test_the_open_league_at_two_runs(tmp_path, monkeypatch):
    # Three settings (tabular compiled, tile-coded compiled, Gymnasium's own step) on tiny budgets, through the
    # experiment's summary and report.
    from amrls.experiments import league_open as lo
    from amrls.experiments.base import run_conditions

    assert len(lo.TASKS) >= 8 and len(lo.SETTINGS) == 2 * len(lo.TASKS) + 1
    chosen = {"frozenlake4 lambda": 600, "cartpole-v1 features": 600, "blackjack algorithms": 100}
    results, settings = {}, []
    for sid, budget in chosen.items():
        setting = lo.SETTINGS[sid]
        task = dataclasses.replace(setting.task, budget=budget, max_episodes=budget, greedy_episodes=3)
        setting = dataclasses.replace(setting, task=task)
        settings.append(setting)
        results[lo.study_key(sid)] = run_conditions(lo.study_key(sid), lo.open_conditions(setting), runs=2, seed=0,
                                                    jobs=1)
    monkeypatch.setattr(lo, "SETTINGS", {s.id: s for s in settings})  # the report reads the shortened settings
    experiment = dataclasses.replace(EXPERIMENTS["league-open"], studies=tuple(results))
    records, _ = write_outputs(tmp_path / "league-open", experiment, results, 2, 0)
    per_setting = [3 * 3 + 2 * 3 * (len(s.pairs()) + len(lo.SEARCHES)) for s in settings]
    assert len(records) == sum(per_setting)
    assert {r.runs for r in records} == {2}
    report = (tmp_path / "league-open" / "report.md").read_text()
    for heading in ("### frozenlake4 lambda", "### cartpole-v1 features", "## Ranking across",
                    "## AMRLS against searching at equal environment steps", "successive halving"):
        assert heading in report
    for key, study in results.items():
        for label, rec in study.items():
            assert (rec.total_steps >= 100).all() and np.isfinite(rec.greedy).all(), (key, label)


def test_the_preregistered_choice_is_the_smallest_worst_case_split_by_the_geometric_mean():
    from amrls.experiments.league import preregistered_choice

    rows = [  # (condition, geometric mean / best, worst / best, within 5 %, cells, worst / worst member)
        ("A", 0.95, 1.30, 3, 6, 0.90),   # best on average, worst case too large
        ("B", 1.02, 1.10, 2, 6, 0.95),
        ("C", 1.01, 1.115, 2, 6, 0.97),  # within 0.02 of B's worst case, better on average: chosen
        ("D", 0.90, 1.05, 5, 6, 1.20),   # worse than the worst member somewhere: out
    ]
    assert preregistered_choice(rows) == "C"
    assert preregistered_choice([row for row in rows if row[0] != "C"]) == "B"
    assert preregistered_choice([rows[3]]) == "D"  # none eligible: all are candidates


def test_the_readmes_open_league_figures_are_the_committed_pages():
    """The README's answer to "Does the ensemble use its best learner?" quotes docs/league-runs/open-league-seed0.md
    (written by benchmarks/league_runs.py from the league's records), at the README's rounding."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    readme = root.joinpath("README.md").read_text()
    page = root.joinpath("docs", "league-runs", "open-league-seed0.md").read_text()
    section = readme[readme.index("## Does the ensemble use its best learner?"):readme.index("## Test beds")]
    table = {row.split("|")[1].strip(): [c.strip() for c in row.split("|")[2:-1]]
             for row in page[page.index("### The default"):].split("\n\n")[1].splitlines()[2:]}
    whole, steady, greedy = (float(table[m][0]) for m in ("whole", "steady", "greedy"))
    numbers = [float(x) for x in re.findall(r"(\d+\.\d+) ×", section)]
    assert numbers == [round(whole, 2), float(table["whole"][1].split()[0]), round(steady, 2), round(greedy, 2),
                       round(float(table["greedy"][1].split()[0]), 1)]
    won = re.search(r"new default vs successive halving \d+ of \d+ cells, (\d+) of (\d+) settings", page)
    assert f"on {won[1]} of {won[2]} settings" in section
