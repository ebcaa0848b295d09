"""The league: every aggregation rule × weight method on each chapter-5 setting, against its members.

The dissertation's claim (§3.2, §5.5) is that AMRLS does at least as well as
the learners it aggregates, without being told which one is best. The league
measures it on each ensemble of Chapter 5 (Tables 5.1, 5.3, 5.5, 5.6, 5.8,
5.9, 5.11–5.13 and Figure 5.13): the members alone and their AMRLS under each
(rule, weight method) pair, every condition with the section module's own
learners, exploration, task settings and compiled runner (the conditions are
built from those modules' specs; nothing here runs a step), and reports per
cell the ratio of AMRLS's metric to its best and to its worst member's, on
three lower-is-better metrics (:data:`METRICS`, docs/ensemble-quality.md
"Three metrics"): the learning curve over the whole run — mean steps per
episode (maze, mountain car), mean steps per capture (pursuit), episodes to
success (cart-pole, 1,000 when the run fails) —, the same over the run's last
20 % (the steady stage), and the final greedy policy, evaluated without
learning on a random stream of its own (:mod:`amrls.runner.budget`). No
setting is judged on an early window.

The grid. The weighted rules of §3.4.1 and Wiering & van Hasselt's (WMV, WBC,
WAP, WMP, WQV, and the added WNQV, WBM, WBA; an unweighted rule is its weighted
form with ``fixed`` equal weights, so MV, BC, ... are the ``fixed`` column)
× the weight methods (``fixed``, the dissertation's ``accumulative``,
``hill_climber`` and ``performance`` of §3.4.2, and the added
``reward_credit``, ``hedge``, ``ucb``). The full grid runs on the maze and
mountain-car settings; on the pursuit and cart-pole settings, whose runs are
10–100 times longer, the *core* grid (:data:`CORE_RULES` × :data:`CORE_METHODS`)
keeps the league inside its time budget. A rule that needs homogeneous
learners (WQV) is left out where the members are of different algorithms
(Tables 5.3, 5.9). The ranking of pairs uses the core grid, measured
everywhere.

AMRLS against searching (:func:`equal_budget`): a user who does not know the
best member could instead run each of the m candidates on 1/m of the
environment steps and keep the best. At equal steps, per run r: the budget
B is what AMRLS used in the first half of its episodes; AMRLS is scored on the
next tenth of its episodes (it keeps learning); each candidate gets B/m of its
own steps, is judged on its last tenth-of-a-run window inside that budget, and
the one judged best is scored, like AMRLS, on its episodes right after the
budget (so the choice's luck is not counted as its quality). On the
cart-pole (success tasks) the score is whether a balancing policy was found
within B steps (AMRLS) or within B/m steps by any candidate (search), at fixed
budgets :data:`BALANCE_BUDGETS`. Successive halving (:func:`halving_on_records`,
:mod:`amrls.selection`) at the steps AMRLS used is reported beside it.

Fault tolerance (:func:`fault_conditions`): on :data:`FAULT_SETTINGS`, the
ensemble with one member (:data:`FAULTY_MEMBER`) made faulty
(:class:`~amrls.learners.LearnerSpec` ``fault``: random, argmin, frozen, nan),
under the core grid; the table gives the faulty ensemble's metric over the
healthy one's.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import partial
from typing import Callable

import numpy as np

from amrls import selection
from amrls.aggregation import RULES
from amrls.ensemble import EnsembleSpec
from amrls.experiments import cartpole, maze, mountain_car as mc, pursuit
from amrls.experiments.base import Experiment, Record, RunBatch, Study, format_number
from amrls.exploration import ExplorationSpec
from amrls.learners import LearnerSpec
from amrls.runner.budget import greedy_control
from amrls.runner.control import ControlRecords
from amrls.weights import WeightSpec

RULE_NAMES = ("wmv", "wbc", "wap", "wmp", "wqv", "wnqv", "wbm", "wba")
METHODS = ("fixed", "accumulative", "hill_climber", "performance", "reward_credit", "hedge", "ucb")
CORE_RULES = ("wmv", "wbc", "wmp", "wqv", "wnqv")
CORE_METHODS = ("fixed", "accumulative", "hedge", "ucb")
RETURN_METHODS = ("return_credit", "return_overlap")
"""Weight methods that follow the returns of the episodes a member agreed in, under the core rules."""
LEADER_METHODS = ("esbas", "balancing")
"""Episode-leader methods that follow return: they give one member all the weight for an episode, so
every weighted rule plays that member's greedy vote; measured under WMV only (``ucb``, also a leader method,
keeps its columns of the grid)."""
ALL_METHODS = METHODS + RETURN_METHODS + LEADER_METHODS
OLD_DEFAULT = ("wmv", "accumulative")
FAULTS = ("random", "argmin", "frozen", "nan")
FAULTY_MEMBER = 1  # the middle member of each three-learner ensemble (λ = 0.5 on the maze and Fig. 5.13)
BALANCE_BUDGETS = (1_000_000, 3_000_000)
DEFAULT_RUNS = 20


@dataclass(frozen=True)
class Setting:
    """One chapter-5 ensemble: its members, how a condition of it runs, and its lower-is-better metric.

    ``run(spec, members)`` is the section module's batch of ``spec`` whose learners are the members at
    indices ``members`` (their own feature maps or cooperation modes); ``metrics(records)`` each run's three
    lower-is-better metrics (:data:`METRICS`: the whole run, its last 20 %, the final greedy policy; NaN where
    the setting has no greedy score), described by ``metric`` (the whole run's), ``steady`` and ``greedy``;
    ``floor`` keeps a ratio of two means finite when a mean is 0 (both are raised to it first).
    ``dissertation`` is the (rule, weight method) of the dissertation's table; ``paper`` its published
    (AMRLS, best member) numbers on the table's own metric, ``paper_metric`` that metric.
    """

    id: str
    title: str
    metric: str
    learners: tuple[LearnerSpec, ...]
    labels: tuple[str, ...]
    exploration: ExplorationSpec
    run: Callable[[EnsembleSpec, tuple[int, ...]], RunBatch]
    metrics: Callable[[object], dict[str, np.ndarray]]
    balance: bool
    dissertation: tuple[str, str]
    paper: tuple[float, float]
    paper_metric: str
    full_grid: bool
    steady: str = ""
    greedy: str = ""
    floor: float = 1.0

    def values(self, records) -> np.ndarray:
        """Each run's metric over the whole run."""
        return self.metrics(records)["whole"]

    def ensemble(self, rule: str, method: str, fault: str | None = None) -> EnsembleSpec:
        learners = list(self.learners)
        if fault is not None:
            learners[FAULTY_MEMBER] = dataclasses.replace(learners[FAULTY_MEMBER], fault=fault)
        return EnsembleSpec(tuple(learners), rule=rule, weights=WeightSpec(method), exploration=self.exploration)

    def member(self, k: int) -> EnsembleSpec:
        # A lone learner's greedy vote decides under any rule and weights; named anyway, not left to the defaults.
        return EnsembleSpec((self.learners[k],), rule="wmv", weights=WeightSpec("accumulative"),
                            exploration=self.exploration)

    def pairs(self) -> list[tuple[str, str]]:
        """The (rule, weights) pairs of this setting's grid that its learners allow."""
        rules, methods = (RULE_NAMES, METHODS) if self.full_grid else (CORE_RULES, CORE_METHODS)
        return selection_grid(self.learners, rules, methods, CORE_RULES)


def selection_grid(learners, rules, methods, return_rules) -> list[tuple[str, str]]:
    """``rules`` × ``methods``, then :data:`RETURN_METHODS` under ``return_rules`` and :data:`LEADER_METHODS` under
    WMV: the (rule, weights) pairs of a league's grid, without the rules that need homogeneous learners when
    ``learners`` are of several algorithms."""
    mixed = len({spec.algorithm for spec in learners}) > 1
    grid = ([(rule, method) for rule in rules for method in methods]
            + [(rule, method) for method in RETURN_METHODS for rule in return_rules]
            + [("wmv", method) for method in LEADER_METHODS])
    return [(rule, method) for rule, method in grid if not (mixed and RULES[rule].needs_homogeneous_learners)]


def _only(conditions: dict) -> RunBatch:
    """The one batch of a section module's ``{label: batch}`` helper called with one condition."""
    (batch,) = conditions.values()
    return batch


STEADY_SHARE = 0.2
"""The steady stage: the last 20 % of a run's episodes (§5.5's "also in the steady stage")."""
GREEDY_EPISODES = 10
"""Episodes of the final greedy policy per run, on its own stream, where the start is random (mountain car)."""


def tail_start(n_episodes: int) -> int:
    """The first episode (from 0) of the last :data:`STEADY_SHARE` of a run of ``n_episodes`` (at least one)."""
    return selection.tail_start(n_episodes, STEADY_SHARE)


def mean_tail(values: np.ndarray, n_episodes: np.ndarray | None = None) -> np.ndarray:
    """Each run's mean of ``values`` over the last :data:`STEADY_SHARE` of its (first ``n_episodes[r]``) episodes."""
    counts = np.full(len(values), values.shape[1]) if n_episodes is None else n_episodes
    return np.array([values[r, tail_start(int(n)):int(n)].mean() for r, n in enumerate(counts)])


def _step_metrics(greedy: Callable[[object], np.ndarray] | None):
    """Metrics of a setting whose curve is steps per episode: all episodes, the last 20 %, and ``greedy``."""
    def metrics(rec):
        steps = rec.steps.astype(float)
        return {"whole": steps.mean(axis=1), "steady": mean_tail(steps),
                "greedy": greedy(rec) if greedy else np.full(len(steps), np.nan)}
    return metrics


def _maze_greedy(rec) -> np.ndarray:
    # The runner's greedy path from the start; −1 (it never arrives) counts as its cap, 4 × the maze's cells.
    cap = 4 * maze.maze().n_states
    return np.where(rec.greedy_steps < 0, cap, rec.greedy_steps).astype(float)


def _cartpole_metrics(rec) -> dict[str, np.ndarray]:
    """Episodes to success; the steady stage as 100,000 over the mean steps of the last 20 % of the run's episodes
    (how many such episodes one success is worth: 1 when they all balance); the greedy policy as a failure (1) or
    a success (0) at balancing 100,000 steps from the start."""
    steps = rec.steps.astype(float)
    return {"whole": rec.episodes.astype(float), "steady": cartpole.SUCCESS_STEPS / mean_tail(steps, rec.episodes),
            "greedy": (rec.greedy_steps < cartpole.SUCCESS_STEPS).astype(float)}


@dataclass
class GreedyControlRecords(ControlRecords):
    """:class:`~amrls.runner.control.ControlRecords` with each run's final greedy policy scored on its own stream
    (:func:`amrls.runner.budget.greedy_control`): ``greedy`` its mean return, ``greedy_steps`` its mean steps."""

    greedy: np.ndarray | None = None
    greedy_steps: np.ndarray | None = None


def with_greedy(batch, *, episodes: int, cap: int, runs: int, seed: int, stream: int, first_run: int = 0,
                jobs: int | None = None) -> GreedyControlRecords:
    """A section module's ``partial(run_control, spec, task, maps, ...)`` batch, then its final greedy policy over
    ``episodes`` episodes of at most ``cap`` steps; the training records are the batch's own, unchanged."""
    records = batch(runs=runs, seed=seed, stream=stream, first_run=first_run, jobs=jobs, keep_state=True)
    spec, task, maps = batch.args
    ret, steps = greedy_control(spec, task, maps, records.state, episodes=episodes, episode_cap=cap, seed=seed,
                                stream=stream, first_run=first_run, jobs=jobs)
    fields = {f.name: getattr(records, f.name) for f in dataclasses.fields(ControlRecords) if f.name != "state"}
    return GreedyControlRecords(**fields, greedy=ret, greedy_steps=steps)


def _maze(id_, title, learners, labels, episodes, dissertation, paper, paper_metric) -> Setting:
    return Setting(id_, title, f"mean steps per episode, episodes 1-{episodes}", tuple(learners), labels,
                   maze.EXPLORATION, lambda spec, members: _only(maze.maze_batches({"": spec}, episodes=episodes)),
                   _step_metrics(_maze_greedy), False, dissertation, paper, paper_metric, True,
                   f"mean steps per episode, episodes {tail_start(episodes) + 1}-{episodes}",
                   "steps of the greedy path from the start (never there: 4 × the cells)")


def _pursuit(id_, title, learners, labels, cooperation, paper) -> Setting:
    def run(spec, members):
        modes = tuple(cooperation[k] for k in members)
        return _only(pursuit.pursuit_batches({"": (spec, modes[0] if len(modes) == 1 else modes)}))
    return Setting(id_, title, f"mean steps per capture, episodes 1-{pursuit.EPISODES}", tuple(learners), labels,
                   pursuit.EXPLORATION, run, _step_metrics(None), False, ("wmv", "fixed"), paper,
                   "MV, steps per capture", False,
                   f"mean steps per capture, episodes {tail_start(pursuit.EPISODES) + 1}-{pursuit.EPISODES}",
                   "— (not measured: the predators' greedy team is not evaluated)")


def _cartpole(id_, title, learners, labels, dissertation, paper) -> Setting:
    def run(spec, members):
        return partial(with_greedy, _only(cartpole.cartpole_batches({"": spec})), episodes=1,
                       cap=cartpole.SUCCESS_STEPS)
    return Setting(id_, title, "episodes to success (1,000: the run failed)", tuple(learners), labels,
                   cartpole.EXPLORATION, run, _cartpole_metrics, True, dissertation, paper, "episodes", False,
                   "100,000 / mean steps per episode over the last 20 % of the run's episodes",
                   "share of runs whose greedy policy does not balance 100,000 steps", floor=0.05)


def _mountain_car(id_, title, learners, labels, maps, dissertation, paper) -> Setting:
    def run(spec, members):
        chosen = tuple(maps[k] for k in members)
        given = chosen[0] if len(chosen) == 1 else chosen
        return partial(with_greedy, _only(mc.mountain_car_batches({"": (spec, given)})), episodes=GREEDY_EPISODES,
                       cap=mc.EPISODE_CAP)

    def greedy(rec):
        return rec.greedy_steps
    return Setting(id_, title, f"mean steps per episode, episodes 1-{mc.EPISODES}", tuple(learners), labels,
                   mc.EXPLORATION, run, _step_metrics(greedy), False, dissertation, paper,
                   "steps, episodes 1-20", True,
                   f"mean steps per episode, episodes {tail_start(mc.EPISODES) + 1}-{mc.EPISODES}",
                   f"mean steps of the greedy policy, {GREEDY_EPISODES} episodes from random starts (cap "
                   f"{mc.EPISODE_CAP})")


def _settings() -> dict[str, Setting]:
    out = []
    out.append(_maze("table-5.1", "maze, SARSA(λ = 0.01, 0.5, 0.8)", [maze.sarsa(lam) for lam in maze.LAMBDAS],
                     tuple(f"λ={lam:g}" for lam in maze.LAMBDAS), 100, ("wbc", "accumulative"), (21.9, 25.9),
                     "WBC, steps after convergence"))
    algorithms = {label: spec.learners[0] for label, spec in maze.algorithm_conditions().items() if label != "AMRLS"}
    out.append(_maze("table-5.3", "maze, AC(λ), Q(λ), SARSA(λ) at λ = 0.5", algorithms.values(), tuple(algorithms),
                     300, ("wmv", "accumulative"), (29.4, 39.6), "WMV, steps over the whole period"))
    out.append(_pursuit("table-5.5", "pursuit, Q(λ = 0.1, 0.5, 0.8) sharing policies",
                        [pursuit.q_lambda(lam) for lam in pursuit.LAMBDAS],
                        tuple(f"λ={lam:g}" for lam in pursuit.LAMBDAS), ("policy",) * 3, (23.02, 23.52)))
    out.append(_pursuit("table-5.6", "pursuit, Q(λ = 0.5) under three cooperation strategies",
                        [pursuit.q_lambda()] * 3, tuple(pursuit.STRATEGIES), tuple(pursuit.STRATEGIES.values()),
                        (23.69, 23.29)))
    for family, algorithm in cartpole.FAMILIES.items():
        paper = {"SARSA(λ)": (408, 420), "Q(λ)": (409, 456)}[family]
        out.append(_cartpole(f"table-5.8 {family}", f"cart-pole, {family} with λ = 0.1, 0.5, 0.8",
                             [cartpole.learner(algorithm, lam) for lam in cartpole.LAMBDAS],
                             tuple(f"λ={lam:g}" for lam in cartpole.LAMBDAS), ("wbc", "accumulative"), paper))
    algos = (("AC(λ)", "barto_ac"), ("Q(λ)", "q_lambda"), ("SARSA(λ)", "sarsa_lambda"))
    out.append(_cartpole("table-5.9", "cart-pole, AC(λ) (ASE/ACE), Q(λ), SARSA(λ) at λ = 0.7",
                         [cartpole.learner(a, cartpole.ALGORITHM_LAMBDA) for _, a in algos],
                         tuple(label for label, _ in algos), ("wmv", "accumulative"), (237, 159)))
    maps = tuple(mc.tiles(nt, np_) for nt, np_ in mc.TILINGS)
    papers = {0.01: (539, 211), 0.05: (299, 244), 0.15: (413, 302)}
    for alpha in mc.FEATURIZATION_ALPHAS:
        out.append(_mountain_car(mc.TABLE_IDS[alpha], f"mountain car, tilings (10, 9), (10, 5), (5, 9), α = {alpha:g}",
                                 [mc.sarsa(mc.FEATURIZATION_LAMBDA, alpha)] * 3,
                                 tuple(f"({nt}, {np_})" for nt, np_ in mc.TILINGS), maps, ("wmv", "accumulative"),
                                 papers[alpha]))
    out.append(_mountain_car("figure-5.13", "mountain car, SARSA(λ = 0.3, 0.5, 0.8) at α = 0.01",
                             [mc.sarsa(lam, mc.ENSEMBLE_ALPHA) for lam in mc.ENSEMBLE_LAMBDAS],
                             tuple(f"λ={lam:g}" for lam in mc.ENSEMBLE_LAMBDAS), (mc.tiles(),) * 3,
                             ("wbc", "accumulative"), (343.8, 508.5)))
    return {s.id: s for s in out}


SETTINGS = _settings()
FAULT_SETTINGS = ("table-5.1", "figure-5.13")


def pair_label(rule: str, method: str) -> str:
    return f"{rule.upper()} + {method}"


def member_label(setting: Setting, k: int) -> str:
    return f"member {setting.labels[k]}"


def league_conditions(setting: Setting) -> dict[str, RunBatch]:
    """The members alone, then AMRLS under each (rule, weights) pair of the setting's grid."""
    out = {member_label(setting, k): setting.run(setting.member(k), (k,)) for k in range(len(setting.learners))}
    members = tuple(range(len(setting.learners)))
    for rule, method in setting.pairs():
        out[pair_label(rule, method)] = setting.run(setting.ensemble(rule, method), members)
    return out


def fault_conditions(setting: Setting) -> dict[str, RunBatch]:
    """AMRLS under the core grid with member :data:`FAULTY_MEMBER` faulty, each fault (the healthy ensembles are
    the league study's)."""
    members = tuple(range(len(setting.learners)))
    pairs = [(r, m) for r, m in setting.pairs() if r in CORE_RULES and m in CORE_METHODS]
    return {f"{pair_label(rule, method)} {fault}": setting.run(setting.ensemble(rule, method, fault), members)
            for fault in FAULTS for rule, method in pairs}


def _study_key(setting_id: str, kind: str = "league") -> str:
    return f"{kind}-{setting_id.replace(' ', '-').replace('(', '').replace(')', '').replace('λ', 'lambda')}"


STUDIES = {}
for _setting in SETTINGS.values():
    STUDIES[_study_key(_setting.id)] = Study(_study_key(_setting.id), f"league: {_setting.title}",
                                             lambda s=_setting: league_conditions(s), default_runs=DEFAULT_RUNS)
for _id in FAULT_SETTINGS:
    STUDIES[_study_key(_id, "faults")] = Study(_study_key(_id, "faults"), f"faults: {SETTINGS[_id].title}",
                                               lambda s=SETTINGS[_id]: fault_conditions(s), default_runs=DEFAULT_RUNS)

# --------------------------------------------------------------------------- measurements


METRICS = ("whole", "steady", "greedy")
"""The three lower-is-better metrics of every cell: the learning curve over the whole run, over its last
:data:`STEADY_SHARE` (the steady stage), and the final greedy policy on its own stream."""
METRIC_NAMES = {"whole": "whole run", "steady": "last 20 %", "greedy": "final greedy policy"}


def ratio(a: float, b: float, floor: float) -> float:
    """``a / b`` with both raised to ``floor`` first (a mean of 0, a perfect score, would make it 0 or ∞)."""
    return max(a, floor) / max(b, floor) if math.isfinite(a) and math.isfinite(b) else math.nan


def metric_means(setting, records) -> dict[str, float]:
    """The mean over runs of each of the :data:`METRICS` of ``records`` (NaN: not measured)."""
    values = setting.metrics(records)
    return {name: float(np.mean(values[name])) for name in METRICS}


def member_metric_means(setting, study: dict) -> list[dict[str, float]]:
    return [metric_means(setting, study[member_label(setting, k)]) for k in range(len(setting.labels))]


def cell_ratios(setting, study: dict, labels=None) -> dict[str, dict[str, tuple[float, float, float, float]]]:
    """``{condition: {metric: (mean, AMRLS / best member, AMRLS / worst member, spread)}}`` for the conditions
    ``labels`` (default: the setting's pairs). Best and worst are per metric; the spread is the standard deviation
    over runs of the condition's metric divided by the best member's mean."""
    members = member_metric_means(setting, study)
    labels = [pair_label(*pair) for pair in setting.pairs()] if labels is None else labels
    out = {}
    for label in labels:
        values = setting.metrics(study[label])
        cells = {}
        for name in METRICS:
            column = [m[name] for m in members]
            mean = float(np.mean(values[name]))
            best, worst = min(column), max(column)
            cells[name] = (mean, ratio(mean, best, setting.floor), ratio(mean, worst, setting.floor),
                           float(np.std(values[name])) / max(best, setting.floor))
        out[label] = cells
    return out


def member_means(setting: Setting, study: dict) -> list[float]:
    """Each member's mean metric over the whole run."""
    return [m["whole"] for m in member_metric_means(setting, study)]


def present(results: dict) -> list[Setting]:
    """The settings whose league study is in ``results`` (all of them in ``reproduce league``; a test runs a few)."""
    return [setting for setting in SETTINGS.values() if _study_key(setting.id) in results]


def rank_cells(cells: list[dict[str, dict[str, tuple]]]) -> list[tuple[str, float, float, int, int, float]]:
    """``(condition, geometric mean of AMRLS / best, worst AMRLS / best, cells within 5 % of the best member,
    cells, worst AMRLS / worst member)`` over every setting of ``cells`` (one :func:`cell_ratios` per setting)
    and every measured metric, for the conditions measured on every setting; best first by the geometric mean."""
    ratios: dict[str, list[float]] = {}
    to_worst: dict[str, list[float]] = {}
    counts: dict[str, int] = {}
    for setting_cells in cells:
        for label, metrics in setting_cells.items():
            counts[label] = counts.get(label, 0) + 1
            for _, to_best, worst, _ in metrics.values():
                if math.isfinite(to_best):
                    ratios.setdefault(label, []).append(to_best)
                    to_worst.setdefault(label, []).append(worst)
    rows = [(label, math.exp(np.mean(np.log(r))), max(r), sum(x <= 1.05 for x in r), len(r), max(to_worst[label]))
            for label, r in ratios.items() if counts[label] == len(cells)]
    return sorted(rows, key=lambda row: row[1])


PREREGISTERED_TIE = 0.02
"""Candidates whose worst AMRLS / best member is within this of the smallest are split by the geometric mean."""


def preregistered_choice(rows: list[tuple[str, float, float, int, int, float]]) -> str:
    """The default ensemble by the rule of docs/ensemble-default.md (written before the runs), on :func:`rank_cells`
    rows: among the candidates never worse than the worst member (worst AMRLS / worst member ≤ 1; all of them
    when none is), the smallest worst AMRLS / best member, candidates within :data:`PREREGISTERED_TIE` of it split
    by the geometric mean."""
    eligible = [row for row in rows if row[5] <= 1.0] or list(rows)
    if not eligible:
        raise ValueError("no candidate measured on every setting")
    smallest = min(row[2] for row in eligible)
    return min((row for row in eligible if row[2] <= smallest + PREREGISTERED_TIE), key=lambda row: row[1])[0]


def ranking(results: dict) -> list[tuple[str, float, float, int, int, float]]:
    """:func:`rank_cells` of the dissertation's league: the pairs measured on every setting (the core grid), by the
    geometric mean of AMRLS / best member over the settings and the three metrics."""
    return rank_cells([cell_ratios(s, results[_study_key(s.id)]) for s in present(results)])


def halving_on_records(setting, study: dict, pair: str, **options) -> dict[str, float]:
    """Successive halving (:func:`amrls.selection.successive_halving`, ``options`` its own) over the members'
    recorded learning curves, each run at the budget of the environment steps ``pair``'s AMRLS used in that run;
    the search judges a member by its mean steps per episode in the round. The members learn independently, so
    their solo runs replay the search exactly, until a survivor's record ends before the budget does (counted in
    ``exhausted``: it is then scored on what it ran). ``{"whole", "steady", "exhausted"}``: the search's mean steps
    per episode over all its episodes (in the order run) and over their last 20 %."""
    from amrls.selection import RecordedArm, successive_halving

    amrls = study[pair]
    members = [study[member_label(setting, k)] for k in range(len(setting.labels))]
    whole, steady, exhausted = [], [], 0
    for r in range(len(amrls.run_index)):
        arms = [RecordedArm(rec.steps[r], -rec.steps[r].astype(float)) for rec in members]
        result = successive_halving(arms, int(amrls.steps[r].sum()), **options)
        exhausted += result.exhausted
        whole.append(result.steps.mean())
        steady.append(result.steps[tail_start(len(result.steps)):].mean())
    return {"whole": float(np.mean(whole)), "steady": float(np.mean(steady)), "exhausted": exhausted}


def _window_after(steps: np.ndarray, start: int, width: int) -> float:
    """Mean of ``steps[start:start + width]`` (clipped to what was run; NaN if nothing is left)."""
    part = steps[start:start + width]
    return float(part.mean()) if len(part) else math.nan


def equal_budget(setting: Setting, study: dict, pair: str) -> tuple[float, float] | tuple[list, list]:
    """AMRLS of ``pair`` against "run each of the m members on B/m steps, keep the best" (module docstring).

    Episodic settings: ``(AMRLS's mean score, search's mean score)`` (steps per episode or capture after the
    budget, lower is better). Cart-pole: the shares of runs (%) that found a balancing policy within each budget
    of :data:`BALANCE_BUDGETS`, ``([AMRLS...], [search...])``.
    """
    m = len(setting.learners)
    amrls = study[pair]
    members = [study[member_label(setting, k)] for k in range(m)]
    if setting.balance:
        found_a, found_s = [], []
        for budget in BALANCE_BUDGETS:
            found_a.append(100 * float(np.mean(amrls.success & (amrls.total_steps <= budget))))
            any_member = np.zeros(len(amrls.success), dtype=bool)
            for rec in members:
                any_member |= rec.success & (rec.total_steps <= budget / m)
            found_s.append(100 * float(any_member.mean()))
        return found_a, found_s
    episodes = amrls.steps.shape[1]
    half, width = episodes // 2, max(1, episodes // 10)
    scores_a, scores_s = [], []
    for r in range(len(amrls.run_index)):
        budget = amrls.steps[r, :half].sum()
        scores_a.append(_window_after(amrls.steps[r], half, width))
        judged, after = [], []
        for rec in members:
            done = int(np.searchsorted(np.cumsum(rec.steps[r]), budget / m, side="right"))
            judged.append(rec.steps[r, max(0, done - width):done].mean() if done else math.inf)
            after.append(_window_after(rec.steps[r], done, width))
        scores_s.append(after[int(np.argmin(judged))])
    return float(np.nanmean(scores_a)), float(np.nanmean(scores_s))


def fault_losses(setting: Setting, league: dict, faults: dict) -> dict[str, dict[str, float]]:
    """``{pair: {fault: faulty metric / healthy metric}}`` (1.00: no loss)."""
    out = {}
    for label in faults:
        pair, fault = label.rsplit(" ", 1)
        healthy = setting.values(league[pair]).mean()
        out.setdefault(pair, {})[fault] = float(setting.values(faults[label]).mean() / healthy)
    return out


# --------------------------------------------------------------------------- the report


def summary_records(exp_id: str, setting, study: dict, labels: dict[str, tuple[str, str]]) -> list[Record]:
    """Records of one setting: its members' three metrics (row ``ID members``, column ``member k``, the metric
    named), and for each condition of ``labels`` (``{label: (row, column)}``) and metric AMRLS / best member and
    AMRLS / worst member (the spread: the standard deviation over runs over the best (worst) member's mean)."""
    out = []
    runs = len(study[member_label(setting, 0)].run_index)
    members = member_metric_means(setting, study)
    names = {"whole": setting.metric, "steady": setting.steady, "greedy": setting.greedy}
    for k in range(len(setting.labels)):
        values = setting.metrics(study[member_label(setting, k)])
        for name in METRICS:
            out.append(Record(exp_id, f"{setting.id} members", f"member {k + 1}",
                              f"{METRIC_NAMES[name]}: {names[name]} (members {', '.join(setting.labels)})",
                              members[k][name], float(np.std(values[name])), runs))
    for label, cells in cell_ratios(setting, study, list(labels)).items():
        row, column = labels[label]
        for name in METRICS:
            _, to_best, to_worst, spread = cells[name]
            best = min(m[name] for m in members)
            worst = max(m[name] for m in members)
            out.append(Record(exp_id, row, column, f"{METRIC_NAMES[name]}: AMRLS / best member", float(to_best),
                              float(spread), runs))
            out.append(Record(exp_id, row, column, f"{METRIC_NAMES[name]}: AMRLS / worst member", float(to_worst),
                              float(spread * max(best, setting.floor) / max(worst, setting.floor)), runs))
    return out


def _summarize(results, exp):
    """Records (:func:`summary_records`) of every setting: rows ``ID RULE``, columns the weight methods."""
    out = []
    for setting in present(results):
        labels = {pair_label(rule, method): (f"{setting.id} {rule.upper()}", method)
                  for rule, method in setting.pairs()}
        out += summary_records(exp.id, setting, results[_study_key(setting.id)], labels)
    return out


def format_cell(cells: dict[str, tuple]) -> str:
    """``whole / steady / greedy`` AMRLS / best member (the worst member's in brackets) of one condition."""
    def one(name):
        _, to_best, to_worst, _ = cells[name]
        return "—" if not math.isfinite(to_best) else f"{to_best:.2f} ({to_worst:.2f})"
    return " / ".join(one(name) for name in METRICS)


def ranking_table(rows) -> list[str]:
    """The markdown table of :func:`rank_cells`' rows."""
    return markdown_table(["rank", "condition", "geometric mean AMRLS / best", "worst AMRLS / best", "within 5 %",
                           "worst AMRLS / worst member"],
                          [[str(i + 1), label, f"{g:.3f}", f"{w:.2f}", f"{n} / {cells}", f"{ww:.2f}"]
                           for i, (label, g, w, n, cells, ww) in enumerate(rows)])


def markdown_table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]


METRICS_TEXT = ("Each cell: AMRLS / best member (AMRLS / worst member) on three metrics, whole run / last 20 % / "
                "final greedy policy; every metric is lower-is-better, and best and worst are per metric. Below "
                "1.00: better than the best member.")


def _details(results) -> str:
    lines = ["## The league: AMRLS / best member (AMRLS / worst member) per setting", "",
             METRICS_TEXT + " '·': not in this setting's grid (module docstring).", ""]
    for setting in present(results):
        study = results[_study_key(setting.id)]
        cells = cell_ratios(setting, study)
        members = "; ".join(f"{label} " + " / ".join(format_number(m[name]) for name in METRICS)
                            for label, m in zip(setting.labels, member_metric_means(setting, study)))
        lines += [f"### {setting.id}: {setting.title}", "",
                  f"Metrics: {setting.metric}; {setting.steady}; {setting.greedy}. Members alone (whole / last 20 % "
                  f"/ greedy): {members}. Dissertation's pair: {pair_label(*setting.dissertation)}.", ""]
        rows = []
        for rule in RULE_NAMES:
            row = [rule.upper()]
            for method in ALL_METHODS:
                cell = cells.get(pair_label(rule, method))
                row.append("·" if cell is None else format_cell(cell))
            if any(c != "·" for c in row[1:]):
                rows.append(row)
        lines += markdown_table(["rule"] + list(ALL_METHODS), rows) + [""]
    lines += ["## Ranking of (rule, weights) pairs across settings and metrics", "",
              f"Pairs measured on all {len(present(results))} settings (the core grid), by the geometric mean of AMRLS "
              "/ best member over every setting and metric (the greedy policy is not measured on pursuit); the "
              "worst cell's ratio, the cells within 5 % of the best member, and the worst AMRLS / worst member "
              "beside it.", ""]
    rows = ranking(results)
    lines += ranking_table(rows) + [""]
    if rows:
        lines += [f"The pre-registered rule (docs/ensemble-default.md) on this league: **{preregistered_choice(rows)}**.",
                  ""]
    lines += _budget_section(results) + _fault_section(results) + _closing_section(results)
    return "\n".join(lines)


def _reported_pairs(setting: Setting) -> dict[str, str]:
    from amrls.ensemble import DEFAULT_RULE, DEFAULT_WEIGHTS
    return {"dissertation's": pair_label(*setting.dissertation), "old default": pair_label(*OLD_DEFAULT),
            "new default": pair_label(DEFAULT_RULE, DEFAULT_WEIGHTS)}


def _budget_section(results) -> list[str]:
    lines = ["## AMRLS against searching, at equal environment steps", "",
             "Episodic settings: the budget B is what AMRLS used in the first half of its episodes; AMRLS is scored "
             "on the next tenth of its episodes, the search (each member on B/m of its own steps, the one with the "
             "best last tenth-of-a-run window kept) on the kept member's episodes right after its budget; lower is "
             "better. Cart-pole: % of runs that found a balancing policy within "
             + " / ".join(f"{b:,}" for b in BALANCE_BUDGETS) + " steps (AMRLS) or within that budget / m (search: any "
             "member); higher is better.", ""]
    rows = []
    for setting in present(results):
        study = results[_study_key(setting.id)]
        for who, pair in _reported_pairs(setting).items():
            if pair not in study:
                continue
            a, s = equal_budget(setting, study, pair)
            if setting.balance:
                rows.append([setting.id, f"{pair} ({who})", " / ".join(f"{x:.0f} %" for x in a),
                             " / ".join(f"{x:.0f} %" for x in s), "—"])
            else:
                rows.append([setting.id, f"{pair} ({who})", format_number(a), format_number(s), f"{a / s:.2f}"])
    lines += markdown_table(["setting", "AMRLS", "AMRLS score", "search score", "AMRLS / search"], rows) + [""]
    lines += ["### Successive halving at AMRLS's environment steps", "",
              "Per run, the budget is every step AMRLS used; successive halving (`amrls.selection`, Jamieson & "
              "Talwalkar 2016: half the budget for the search, ⌈log2 3⌉ = 2 rounds, the better half kept each "
              "round by the mean steps per episode of its round's last 20 % of episodes, the survivor alone for "
              "the rest) replays the members' recorded runs (they learn independently). Mean steps per episode "
              "over all its episodes and their last 20 %, beside AMRLS's over its run (lower is better). A "
              "survivor whose record ends before the budget (it needs fewer steps per episode than AMRLS) is "
              "scored on what it ran: 'short' counts those runs. The final greedy policy of the search is not "
              "measured here (it is in the open league). Not on the cart-pole, whose runs stop at success.", ""]
    rows = []
    for setting in present(results):
        if setting.balance:
            continue
        study = results[_study_key(setting.id)]
        for who, pair in _reported_pairs(setting).items():
            if pair not in study:
                continue
            halving = halving_on_records(setting, study, pair)
            mine = metric_means(setting, study[pair])
            rows.append([setting.id, f"{pair} ({who})", format_number(mine["whole"]), format_number(halving["whole"]),
                         f"{mine['whole'] / halving['whole']:.2f}", format_number(mine["steady"]),
                         format_number(halving["steady"]), f"{mine['steady'] / halving['steady']:.2f}",
                         str(halving["exhausted"])])
    return lines + markdown_table(["setting", "AMRLS", "AMRLS whole", "halving whole", "ratio", "AMRLS last 20 %",
                                   "halving last 20 %", "ratio", "short"], rows) + [""]


def _fault_section(results) -> list[str]:
    lines = ["## Fault tolerance", "",
             f"One member ({', '.join(f'{SETTINGS[i].labels[FAULTY_MEMBER]} in {i}' for i in FAULT_SETTINGS)}) "
             "faulty (`LearnerSpec(fault=...)`): `random` reports uniform random values at every step, `argmin` its "
             "values negated (it recommends its worst action, and still learns), `frozen` never learns, `nan` has "
             "NaN weights. Cells: the faulty ensemble's metric over the healthy one's (1.00: no loss).", ""]
    for setting_id in FAULT_SETTINGS:
        setting = SETTINGS[setting_id]
        key = _study_key(setting_id, "faults")
        if key not in results or _study_key(setting_id) not in results:
            continue
        losses = fault_losses(setting, results[_study_key(setting_id)], results[key])
        lines += [f"### {setting_id}: {setting.title}", ""]
        lines += markdown_table(["pair"] + list(FAULTS), [[pair] + [f"{losses[pair][f]:.2f}" for f in FAULTS]
                                                          for pair in losses]) + [""]
    return lines


def closing_rows(results) -> list[list[str]]:
    """Per setting: the best member (whole run), the dissertation's published AMRLS / best member, and ours under
    the dissertation's pair, the old default and the new default (AMRLS / best member, whole / last 20 % / greedy)."""
    rows = []
    for setting in present(results):
        study = results[_study_key(setting.id)]
        means = member_means(setting, study)
        best = int(np.argmin(means))
        cells = cell_ratios(setting, study)
        pairs = _reported_pairs(setting)
        row = [setting.id, f"{setting.labels[best]}: {format_number(means[best])}",
               f"{setting.paper[0] / setting.paper[1]:.2f} ({setting.paper_metric})"]
        for who in ("dissertation's", "old default", "new default"):
            cell = cells.get(pairs[who])
            row.append("—" if cell is None else " / ".join(
                "—" if not math.isfinite(cell[name][1]) else f"{cell[name][1]:.2f}" for name in METRICS))
        rows.append(row)
    return rows


def _closing_section(results) -> list[str]:
    return (["## Closing note: AMRLS / best member per setting (whole run / last 20 % / final greedy policy)", ""]
            + markdown_table(["setting", "best member (ours, whole run)", "dissertation's AMRLS / best (published)",
                              "ours, dissertation's pair", "ours, old default", "ours, new default"],
                             closing_rows(results))
            + [""])


NOTES = ("Every condition runs with its section module's settings (see `amrls/experiments/league.py` for the grid, "
         "the subset on pursuit and cart-pole, and the equal-budget and fault definitions). Rows are settings; "
         "columns are the members alone (their three metrics: whole run, last 20 %, final greedy policy) and each "
         "AMRLS pair (AMRLS / best member and AMRLS / worst member per metric; the std column is the spread over "
         "runs divided by the best (worst) member's mean).")

EXPERIMENTS = [
    Experiment("league", "The league: every rule × weight method on each chapter-5 setting", "§3.2, §3.4, Chapter 5",
               tuple(STUDIES), _summarize, notes=NOTES, details=_details, in_all=False),
]
