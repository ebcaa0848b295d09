"""§5.2, the pursuit domain: Tables 5.4–5.6 and Figure 5.6, with the random baseline of §5.2.2.

Two predators and a randomly moving prey on a 10x10 grid (§5.2.1,
:mod:`amrls.envs.pursuit`); each predator is driven by its own AMRLS ensemble
(:mod:`amrls.runner.pursuit`).

Settings the dissertation leaves open, chosen once and kept fixed across every
compared condition (single learners and AMRLS alike):

* domain: the defaults of :mod:`amrls.envs.pursuit` — visual depth d = 2 (one
  of Tan's depths; 26 relative states), Eq. (5.1) relative coding (the only
  coding the text reports), a capture only when a predator moves onto the
  prey, +1 to a capturing predator and −0.1 to every other move; a predator
  that does not locate the prey moves at random (§5.2.2, "If a prey is outside
  a predator's visual field, the predator will move randomly");
* learner: Watkins Q(λ) (the learner of Table 5.5) with accumulating traces,
  Q initialised to 0. λ = 0.5 for every learner of Tables 5.4 and 5.6 and
  Figure 5.6: the middle value of Table 5.5, and the λ at which §5.1.2
  compares algorithms. α = 0.1, the textbook step size, because the domain is
  stochastic (random prey, random start, random moves while blind) — unlike
  the deterministic maze, where α = 0.5 was needed; γ = 0.95 as in the maze;
* exploration: ε-greedy on the aggregated scores, ε = 0.1·0.995^episode (below
  0.01 after episode 460, below 0.001 after episode 920), decayed as §2.1.6
  asks, so that the last episodes measure the learned policies;
* 3,000 episodes per run ("a run consists of many episodes until the
  algorithms converge", §5.2.1), set by the slowest single learner: with 26
  states the learners level off within about 500 episodes, sharing sensation
  (362 states) keeps improving until about episode 1,750; an episode is cut
  at 10,000 steps (never reached after the first episodes);
* aggregation: MV and BC as the tables name them (unweighted; the on-line
  weights, accumulative, do not enter them); a single learner is run with the
  row's rule, as in the maze, so the MV and BC rows are two independent
  replications of it;
* Table 5.5 learners share policies: §3.4.6 says knowledge sharing "is adopted
  in the cases of aggregation based on different values of a learning
  parameter ..., such as the pursuit domain problem (Section 5.2)" (and its
  λ = 0.1 and 0.5 numbers, 23.5, are those of sharing policies in Tables 5.4
  and 5.6);
* Table 5.6 ("three cooperation strategies ... are combined by the MV and BC
  aggregation techniques"): each predator's ensemble has three Q(λ = 0.5)
  learners, one independent (own view, own value function), one sharing
  policies (own view, one value function for both predators) and one sharing
  sensation (the located prey, own value function); the predator moves at
  random only when none of them locates the prey.

Metrics (per condition, 50 runs):

* *steps after convergence*: a run's mean steps per capture over its last
  1,000 episodes (2,001–3,000); mean and population standard deviation over
  runs;
* *steps over the whole run*: a run's mean over all 3,000 episodes. The text
  does not say which average its tables report; the numbers of Table 5.4 fit a
  whole-run average better (its sharing-policies entry is the smallest although
  the text says sharing sensation "needs fewer steps to capture a prey after
  convergence"), so every table carries both, each beside the published number;
* the random baseline: all predators and the prey move at random; mean steps
  per capture over all episodes of a run, then over runs.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Callable

import numpy as np

from amrls.ensemble import EnsembleSpec
from amrls.experiments.plotting import learning_curves
from amrls.experiments.base import Experiment, Record, RunBatch, Study, mean_std
from amrls.learners import LearnerSpec
from amrls.exploration import ExplorationSpec
from amrls.runner.pursuit import PursuitRecords, run_pursuit, run_random_pursuit
from amrls.weights import WeightSpec

ALPHA = 0.1
GAMMA = 0.95
LAMBDA = 0.5
LAMBDAS = (0.1, 0.5, 0.8)
EXPLORATION = ExplorationSpec("epsilon_greedy", start=0.1, end=0.0, rate=0.995, schedule="exponential")
WEIGHTS = WeightSpec("accumulative")
EPISODES = 3000
AFTER = 1000  # "after convergence": the last AFTER episodes of a run
RULES = ("MV", "BC")

RANDOM = "Random"
NO_COOPERATION = "No Cooperation"
SENSATION = "Sharing Sensation"
POLICIES = "Sharing Policies"
POLICY = "Sharing Policy"  # Table 5.6's spelling
STRATEGIES = {NO_COOPERATION: "independent", POLICY: "policy", SENSATION: "sensation"}


def q_lambda(lam: float = LAMBDA) -> LearnerSpec:
    return LearnerSpec("q_lambda", alpha=ALPHA, gamma=GAMMA, lam=lam)


def ensemble(learners, rule: str) -> EnsembleSpec:
    return EnsembleSpec(tuple(learners), rule=rule.lower(), weights=WEIGHTS, exploration=EXPLORATION)


def cooperation_conditions() -> dict[str, tuple[EnsembleSpec | None, str | tuple[str, ...] | None]]:
    """Table 5.4 / Figure 5.6: random predators and one Q(λ=0.5) learner per predator under each cooperation."""
    single = ensemble([q_lambda()], "MV")
    return {RANDOM: (None, None), NO_COOPERATION: (single, "independent"), SENSATION: (single, "sensation"),
            POLICIES: (single, "policy")}


def lambda_conditions(rule: str) -> dict[str, tuple[EnsembleSpec, str]]:
    """Table 5.5: Q(λ), λ = 0.1, 0.5, 0.8, sharing policies, and their AMRLS with ``rule``."""
    conditions = {"AMRLS": (ensemble([q_lambda(lam) for lam in LAMBDAS], rule), "policy")}
    for lam in LAMBDAS:
        conditions[f"λ={lam:g}"] = (ensemble([q_lambda(lam)], rule), "policy")
    return conditions


def strategy_conditions(rule: str) -> dict[str, tuple[EnsembleSpec, str | tuple[str, ...]]]:
    """Table 5.6: one Q(λ=0.5) learner per cooperation strategy, and AMRLS of the three with ``rule``."""
    modes = tuple(STRATEGIES.values())
    conditions = {"AMRLS": (ensemble([q_lambda() for _ in modes], rule), modes)}
    for label, mode in STRATEGIES.items():
        conditions[label] = (ensemble([q_lambda()], rule), mode)
    return conditions


def pursuit_batches(conditions: dict[str, tuple[EnsembleSpec | None, str | tuple[str, ...] | None]]
                    ) -> dict[str, RunBatch]:
    """Each (ensemble, cooperation) as a batch of runs of :data:`EPISODES` episodes; no ensemble: random predators."""
    return {label: partial(run_random_pursuit, episodes=EPISODES) if spec is None
            else partial(run_pursuit, spec, cooperation=cooperation, episodes=EPISODES)
            for label, (spec, cooperation) in conditions.items()}


def _by_rule(conditions: Callable[[str], dict]) -> dict:
    """Tables 5.5 and 5.6: ``conditions(rule)`` for MV, then for BC, labelled ``"MV AMRLS"``, ``"BC λ=0.1"``, ..."""
    return {f"{rule} {label}": c for rule in RULES for label, c in conditions(rule).items()}


STUDIES = {
    "pursuit-cooperation": Study("pursuit-cooperation", "random predators; Q(λ=0.5) with no cooperation, sharing "
                                 f"sensation, sharing policies; {EPISODES} episodes",
                                 lambda: pursuit_batches(cooperation_conditions())),
    "pursuit-lambda": Study("pursuit-lambda", "Q(λ), λ = 0.1/0.5/0.8, sharing policies, and AMRLS with MV and BC; "
                            f"{EPISODES} episodes", lambda: pursuit_batches(_by_rule(lambda_conditions))),
    "pursuit-strategies": Study("pursuit-strategies", "Q(λ=0.5) under each cooperation strategy and AMRLS of the three "
                                f"with MV and BC; {EPISODES} episodes",
                                lambda: pursuit_batches(_by_rule(strategy_conditions))),
}

# The dissertation's numbers (§5.2.2): steps per capture.
PAPER_RANDOM = 101.06
PAPER_5_4 = {SENSATION: 27.93, POLICIES: 23.78, NO_COOPERATION: 29.86, RANDOM: PAPER_RANDOM}
PAPER_5_5 = {"MV": {"AMRLS": 23.02, "λ=0.1": 23.52, "λ=0.5": 23.57, "λ=0.8": 70.99},
             "BC": {"AMRLS": 23.87, "λ=0.1": 23.53, "λ=0.5": 23.67, "λ=0.8": 72.44}}
PAPER_5_6 = {"MV": {"AMRLS": 23.69, NO_COOPERATION: 29.76, POLICY: 23.29, SENSATION: 27.59},
             "BC": {"AMRLS": 22.31, NO_COOPERATION: 29.65, POLICY: 23.43, SENSATION: 27.33}}

AFTER_METRIC = f"steps per capture after convergence (mean of episodes {EPISODES - AFTER + 1}-{EPISODES})"
WHOLE_METRIC = f"steps per capture over the whole run (mean of episodes 1-{EPISODES})"


def _episode_window(steps: np.ndarray, last: int | None) -> np.ndarray:
    return steps[:, -last:].mean(axis=1) if last else steps.mean(axis=1)


def _cell_records(exp, rec: PursuitRecords, row: str, column: str, paper: float | None, *, row_suffix=True):
    """Both averages of one condition: after convergence and over the whole run."""
    out = []
    for name, metric, last in (("after convergence", AFTER_METRIC, AFTER), ("whole run", WHOLE_METRIC, None)):
        mean, std = mean_std(_episode_window(rec.steps, last))
        out.append(Record(exp.id, f"{row} ({name})" if row_suffix else name, column, metric, mean, std,
                          len(rec.run_index), paper))
    return out


def _summarize_5_4(results, exp):
    study = results["pursuit-cooperation"]
    out = []
    for column, paper in PAPER_5_4.items():
        out += _cell_records(exp, study[column], "steps", column, paper, row_suffix=False)
    return out


def _summarize_rule_table(study, paper_table, exp):
    out = []
    for rule, columns in paper_table.items():
        for column, paper in columns.items():
            out += _cell_records(exp, study[f"{rule} {column}"], rule, column, paper)
    return out


def _summarize_5_5(results, exp):
    return _summarize_rule_table(results["pursuit-lambda"], PAPER_5_5, exp)


def _summarize_5_6(results, exp):
    return _summarize_rule_table(results["pursuit-strategies"], PAPER_5_6, exp)


FIGURE_WINDOWS = [(1, 10), (11, 100), (101, 500), (501, EPISODES - AFTER), (EPISODES - AFTER + 1, EPISODES)]


def _summarize_5_6_figure(results, exp):
    out = []
    for condition, rec in results["pursuit-cooperation"].items():
        for lo, hi in FIGURE_WINDOWS:
            mean, std = mean_std(rec.steps[:, lo - 1:hi].mean(axis=1))
            out.append(Record(exp.id, condition, f"episodes {lo}-{hi}", "mean steps per capture", mean, std,
                              len(rec.run_index), PAPER_RANDOM if condition == RANDOM else None))
    return out


YLABEL = "steps per capture"
COLOURS = {RANDOM: "0.45", NO_COOPERATION: "tab:blue", SENSATION: "tab:green", POLICIES: "tab:red"}


def _figures_5_6(results, out_dir: Path):
    study = results["pursuit-cooperation"]
    curves = {k: v.steps for k, v in study.items()}
    learners = {k: v for k, v in curves.items() if k != RANDOM}
    return [
        learning_curves(out_dir / "figure-5.6a.png", curves, window=10, episodes=(1, 500), log=True, hline=PAPER_RANDOM,
                        hline_label="published random baseline (101.06)", ylabel=YLABEL, colours=COLOURS,
                        title="Fig. 5.6(a): random predators vs. Q(λ=0.5) learners, episodes 1-500"),
        learning_curves(out_dir / "figure-5.6b.png", learners, window=50, episodes=(100, EPISODES), ylabel=YLABEL,
                        colours=COLOURS, title=f"Fig. 5.6(b): the learners, episodes 100-{EPISODES}"),
    ]


SETTINGS_NOTE = (
    "Settings (fixed for every compared condition): 10x10 grid, two predators, visual depth 2, Eq. (5.1) relative "
    "coding, capture only by a predator's move, +1 / −0.1 rewards, a predator that does not locate the prey moves "
    f"at random; Watkins Q(λ) with α = {ALPHA}, γ = {GAMMA}, accumulating traces, λ = {LAMBDA} unless the table "
    f"varies it; ε = 0.1·0.995^episode on the aggregated scores; {EPISODES} episodes per run. "
    f"*After convergence* is a run's mean steps per capture over its last {AFTER} episodes, *whole run* its mean "
    "over all episodes; each cell is the mean and (population) standard deviation over runs, and each is set "
    "beside the published number, since the text does not say which average it reports. "
    "See `amrls/experiments/pursuit.py` for why these settings.")

WHY_5_4 = (
    "The random baseline matches (our rules give about 102 steps against the published 101.06). With our settings the "
    "independent and the sensation-sharing learners need fewer steps than the published ones, the policy-sharing "
    "learner more, and sharing policies does not lower the steps after convergence: it observes the same 26 states "
    "as an independent learner, so with a shared value function it learns faster (its early episodes are shorter) "
    "but levels off where the independent learner does. Sharing sensation converges more "
    "slowly and then needs the fewest steps, as the text says (\"the sharing sensation method needs fewer steps to "
    "capture a prey after convergence\"). The published Table 5.4 ranks sharing policies first, which fits an "
    "average over the whole learning period (where fast convergence pays) better than an after-convergence one; "
    "the dissertation gives neither its α, γ, ε, λ, visual depth nor the length of a run, so only the ordering is "
    "comparable.")

WHY_5_5 = (
    "AMRLS of the three λ values needs about as many steps as its better members (λ = 0.1 and 0.5; with BC up to a "
    "step more) and clearly fewer than λ = 0.8, the pattern of the published table, but the spread between the learners is far smaller: our λ = 0.8 learner "
    "needs only about two steps more than λ = 0.1, where the published one needs three times as many (71 steps). "
    "With our α = 0.1 the traces are stable at every λ. The dissertation does not give its α; in a side check "
    "(12 runs, 1,500 episodes, not part of this experiment) α = 0.8 with accumulating traces made λ = 0.8 need about "
    "41 steps against 29 for λ = 0.1, so a large step size is one way to the published collapse. Sharing one trace "
    "list between the two predators, instead of a trace list per predator, does not produce it (checked the same "
    "way). Our AMRLS and λ = 0.1, 0.5 learners need 25-26 steps, the published ones 23-24; the visual depth, γ and ε the text "
    "leaves open all move them.")

WHY_5_6 = (
    "AMRLS of the three cooperation strategies needs fewer steps than the independent learner and the "
    "policy-sharing learner, with MV and with BC, but more than the sensation-sharing learner alone; the published "
    "AMRLS beats sharing sensation and comes close to (MV) or beats (BC) sharing policies. Two things probably explain "
    "this. First, in our runs sharing sensation is the best single strategy after convergence (see table-5.4), "
    "so there is no better member for AMRLS to follow; in the published table sharing sensation is the worst "
    "cooperative strategy. Second (a likely cause, not tested separately), two of the three members see only their own "
    "predator's window. When only the partner sees the prey, those two are in the \"not seen\" state, and "
    "their votes (MV) or rankings (BC) come from values learned without information about the prey. They can "
    "outvote the informed member. The dissertation does not say how it combined strategies that see different "
    "states; ours is documented in `amrls/experiments/pursuit.py`.")

EXPERIMENTS = [
    Experiment("table-5.4", "Average steps per capture by cooperation strategy (and the random baseline)",
               "§5.2.2, Table 5.4", ("pursuit-cooperation",), _summarize_5_4, notes=SETTINGS_NOTE,
               comparison=WHY_5_4),
    Experiment("table-5.5", "AMRLS of Q(λ), λ = 0.1, 0.5, 0.8, against each single learner (MV, BC)",
               "§5.2.2, Table 5.5", ("pursuit-lambda",), _summarize_5_5,
               notes=SETTINGS_NOTE + " Every learner here shares policies (§3.4.6).", comparison=WHY_5_5),
    Experiment("table-5.6", "AMRLS of the three cooperation strategies against each strategy (MV, BC)",
               "§5.2.2, Table 5.6", ("pursuit-strategies",), _summarize_5_6,
               notes=SETTINGS_NOTE + " AMRLS: three Q(λ=0.5) learners per predator, one independent, one sharing "
               "policies, one sharing sensation.", comparison=WHY_5_6),
    Experiment("figure-5.6", "Learning curves: random predators vs. learners with and without cooperation",
               "§5.2.2, Figure 5.6", ("pursuit-cooperation",), _summarize_5_6_figure, _figures_5_6,
               notes=SETTINGS_NOTE, comparison=WHY_5_4),
]
