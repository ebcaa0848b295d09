"""§5.4, the mountain car: Tables 5.10–5.13 and Figures 5.12–5.13.

Every compared learner — single SARSA(λ) learners and the AMRLS ensembles
alike — uses the same settings; where the dissertation is silent they were
chosen from the text and from the *single-learner* numbers it publishes
(Tables 5.10–5.13), never from how AMRLS fares:

* **Task** (§5.4.1, Eq. 5.4): ``amrls.envs.mountain_car``; reward −1 per step,
  0 on the step that reaches x = 0.5, which ends the episode. γ = 1 (an
  undiscounted minimum-time task, as Sutton & Barto).
* **Start state**: x ~ U[−0.6, −0.4), v = 0 (Sutton & Barto's and
  Gymnasium's; the dissertation gives none). The published step counts are in
  fact impossible from these starts: the time-optimal controller needs ≈ 97
  steps on average from them (binned breadth-first search of Eq. 5.4), yet
  Table 5.11's (10, 5) row (first-20 mean 211, first-100 mean 102) implies
  ≈ 75 steps per episode over episodes 21–100, Table 5.12's ≈ 66. Starts
  spread over the whole state space (optimum ≈ 50 steps) fit: with
  ``run_control(..., random_start=True)`` (x ~ U[−1.2, 0.5),
  v ~ U[−0.07, 0.07)), 10 runs under seed 0 and each condition's own stream,
  the single learners of Table 5.11 give success / first-20 / first-100 of
  93 / 463 / 183 for (10, 9) (published 95 / 508 / 172), 98 / 264 / 107 for
  (10, 5) (98 / 211 / 102) and 90 / 629 / 255 for (5, 9) (89 / 716 / 249), and
  λ = 0.3, α = 0.1 of Table 5.10 needs 237 steps (245). The reproduced tables
  keep the standard start; the probe is not part of their outputs.
* **Features** (§3.4.9): tile coding ``FeatureMap.tiles`` over
  [−1.2, 0.5] × [−0.07, 0.07] with (N_t, N_p) = (10, 9) unless stated — N_t
  tilings, each an N_p × N_p grid displaced by t/N_t of a tile (our tile
  coder has N_t·(N_p+1)² features where Eq. 3.13 counts N_t·N_p²; the
  dissertation's offsets are random, ours uniform).
* **α is per weight**, not divided by N_t. Sutton & Barto's mountain-car
  code (MountainCar.cpp, α = 0.5) updates each weight by α/N_t, so their α is
  the step on a state's value. Per weight, the dissertation's
  α ∈ {0.01 … 0.15} is a step of α·N_t = 0.1 … 1.5 on the value; read as
  α/N_t it would be 0.01 … 0.15, ten times slower: we measured first-20 means
  of 430–1,000 steps over Table 5.10's grid that way (against the published
  245–830), most at the cap. Table 5.13 settles it: at α = 0.15 the N_t = 5
  learner is the only one that keeps learning (89 % success against 42 % and
  35 %), which is what happens when the step on a state's value is α·N_t
  (0.75 against 1.5); with α/N_t every tiling would move it by the same α.
* **Traces: accumulating** (Eq. 3.4 is the dissertation's SARSA(λ), "if the
  accumulating scheme is adopted"; the maze experiments use them too). With
  replacing traces — Sutton & Barto's choice — no learner of Table 5.10
  degrades at large α·λ (λ = 0.95, α = 0.15 needs ≈ 270 steps), whereas the
  dissertation reports 771 and 830 steps there and the collapse of
  Table 5.13; accumulating traces reproduce that pattern (too strongly: they
  already fail at λ = 0.95, α = 0.05). Because this departs from Sutton &
  Barto, every study is also run with replacing traces, reported as
  separate "replacing traces" rows (a sensitivity check, not a second try).
  Traces below 1e-4 are dropped.
* **Exploration**: greedy (ε = 0) with ties broken at random. The
  dissertation gives no ε; with Q = 0 and −1 rewards the values are
  optimistic and exploration is systematic — Sutton & Barto's setting for
  this task.
* **Episode cap: 1,000 steps.** Eq. (5.4) has no time limit, but success in
  Tables 5.11–5.13 needs one. Their numbers pin it down: a row with success
  rate p over 100 episodes and mean steps S satisfies S ≈ p·s + (1−p)·C for
  successful episodes of s steps and capped ones of C; Table 5.13's
  (10, 9) (p = 0.42, S = 705) and (10, 5) (p = 0.35, S = 754) rows give
  C ≈ 1,000 for s ≈ 300 and ≈ 1,150 for s ≈ 50; we take the round 1,000, and
  no Table 5.10 entry exceeds it. (Check, single learners only: with it our
  success rates at α = 0.01 and 0.05 are within 1–2 points of the published
  ones.) A capped episode is truncated (the learners still bootstrap) and
  counts its 1,000 steps.
* **Success** (Tables 5.11–5.13): an episode reaches the goal within the
  cap; a run's success rate is the share of its first 100 episodes that do.
* **Ensembles**: §5.4 does not name the aggregation rule. Our primary
  choices follow the dissertation's own precedents on the cart-pole (§5.3):
  aggregation of λ values used **WBC** (Table 5.8, Figs. 5.8–5.9), so
  Figure 5.13 uses WBC; aggregation of heterogeneous learners used **WMV**
  (Table 5.9) and §3.4.5 counts different featurizations as heterogeneous
  (Q-values may not be combined), so Tables 5.11–5.13 use WMV. The other
  rule is reported beside it (and, for the homogeneous λ ensemble of
  Fig. 5.13, the weighted Q-value rule WQV of §3.4.4 too); the paper's one
  AMRLS number is set beside each. Weights: accumulative (§3.4.2), as the
  maze experiments. Every learner learns from the ensemble's action.
* **Episodes**: 100 per run (Tables 5.11–5.13 cover the first 100; Table 5.10
  the first 20). **Runs**: 50 for Table 5.10 / Fig. 5.12, 30 for Fig. 5.13
  (§5.4.2: "the average value is based on 30 runs") and Tables 5.11–5.13.

Spreads are the standard deviation across runs. The dissertation's ± in
Tables 5.11–5.13 is not defined; "207 ± 199" (Table 5.13) cannot be a
standard error of 30 runs of values ≤ 1,000, so we read it as a standard
deviation too.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np

from amrls.ensemble import EnsembleSpec
from amrls.experiments.base import Experiment, Record, RunBatch, Study, mean_std
from amrls.experiments.plotting import learning_curves
from amrls.features.maps import FeatureMap
from amrls.learners import LearnerSpec
from amrls.exploration import ExplorationSpec
from amrls.runner.control import ControlRecords, run_control
from amrls.weights import WeightSpec

LOW, HIGH = (-1.2, -0.07), (0.5, 0.07)  # bound1 × bound2 of Eq. (5.4)
GAMMA = 1.0
EPISODE_CAP = 1000
EPISODES = 100
TRACES = "accumulating"
SENSITIVITY_TRACES = "replacing"
TRACE_KINDS = (TRACES, SENSITIVITY_TRACES)
EXPLORATION = ExplorationSpec("epsilon_greedy", start=0.0)
WEIGHTS = WeightSpec("accumulative")

ALPHAS = (0.01, 0.05, 0.1, 0.15)  # Table 5.10
LAMBDAS = (0.3, 0.5, 0.8, 0.95)
ENSEMBLE_LAMBDAS = (0.3, 0.5, 0.8)  # Fig. 5.13, at α = 0.01
ENSEMBLE_ALPHA = 0.01
LAMBDA_RULES = ("wbc", "wmv", "wqv")  # the first is the primary choice
TILINGS = ((10, 9), (10, 5), (5, 9))  # (N_t, N_p), Tables 5.11-5.13
FEATURIZATION_LAMBDA = 0.8
FEATURIZATION_ALPHAS = (0.01, 0.05, 0.15)
FEATURIZATION_RULES = ("wmv", "wbc")  # the first is the primary choice


def tiles(n_tilings: int = 10, n_partitions: int = 9) -> FeatureMap:
    """§3.4.9 tile coding of (x, v) with ``N_t`` tilings of ``N_p`` partitions per variable."""
    return FeatureMap.tiles(LOW, HIGH, n_partitions, n_tilings)


def sarsa(lam: float, alpha: float, traces: str = TRACES) -> LearnerSpec:
    """SARSA(λ) with α per weight (see the module docstring)."""
    return LearnerSpec("sarsa_lambda", alpha=alpha, gamma=GAMMA, lam=lam, traces=traces)


def ensemble(learners, rule: str = "wmv") -> EnsembleSpec:
    return EnsembleSpec(tuple(learners), rule=rule, weights=WEIGHTS, exploration=EXPLORATION)


# --------------------------------------------------------------------------- conditions


def _grid_label(traces: str, lam: float, alpha: float) -> str:
    return f"{traces} λ={lam:g} α={alpha:g}"


def alpha_lambda_conditions() -> dict[str, tuple[EnsembleSpec, FeatureMap]]:
    """Table 5.10 / Fig. 5.12: SARSA(λ) for every (λ, α), (N_t, N_p) = (10, 9), both trace kinds."""
    return {_grid_label(traces, lam, alpha): (ensemble([sarsa(lam, alpha, traces)]), tiles())
            for traces in TRACE_KINDS for lam in LAMBDAS for alpha in ALPHAS}


def _lambda_label(traces: str, who: str) -> str:
    return f"{traces} {who}"


def lambda_conditions() -> dict[str, tuple[EnsembleSpec, FeatureMap]]:
    """Fig. 5.13: AMRLS of SARSA(λ = 0.3, 0.5, 0.8) at α = 0.01 under each rule, and each single learner."""
    conditions = {}
    for traces in TRACE_KINDS:
        learners = [sarsa(lam, ENSEMBLE_ALPHA, traces) for lam in ENSEMBLE_LAMBDAS]
        for rule in LAMBDA_RULES:
            conditions[_lambda_label(traces, f"AMRLS ({rule.upper()})")] = (ensemble(learners, rule), tiles())
        for lam, spec in zip(ENSEMBLE_LAMBDAS, learners):
            conditions[_lambda_label(traces, f"λ={lam:g}")] = (ensemble([spec]), tiles())
    return conditions


def _tiling_name(n_tilings: int, n_partitions: int) -> str:
    return f"(N_t, N_p) = ({n_tilings}, {n_partitions})"


def _featurization_label(traces: str, alpha: float, who: str) -> str:
    return f"{traces} α={alpha:g} {who}"


def featurization_conditions() -> dict[str, tuple[EnsembleSpec, object]]:
    """Tables 5.11–5.13: SARSA(0.8) with each tiling, and their AMRLS (one tiling per learner), per α."""
    conditions = {}
    for traces in TRACE_KINDS:
        for alpha in FEATURIZATION_ALPHAS:
            learner = sarsa(FEATURIZATION_LAMBDA, alpha, traces)
            maps = tuple(tiles(nt, np_) for nt, np_ in TILINGS)
            for rule in FEATURIZATION_RULES:
                conditions[_featurization_label(traces, alpha, f"AMRLS ({rule.upper()})")] = (
                    ensemble([learner] * len(maps), rule), maps)
            for (nt, np_), fmap in zip(TILINGS, maps):
                conditions[_featurization_label(traces, alpha, _tiling_name(nt, np_))] = (ensemble([learner]), fmap)
    return conditions


def mountain_car_batches(conditions: dict[str, tuple[EnsembleSpec, object]]) -> dict[str, RunBatch]:
    """Each (ensemble, feature map(s)) as a batch of runs of :data:`EPISODES` episodes capped at :data:`EPISODE_CAP`."""
    return {label: partial(run_control, spec, "mountain_car", maps, max_episodes=EPISODES, episode_cap=EPISODE_CAP)
            for label, (spec, maps) in conditions.items()}


STUDIES = {
    "mc-alpha-lambda": Study("mc-alpha-lambda", "SARSA(λ) for α ∈ {0.01, 0.05, 0.1, 0.15} × λ ∈ {0.3, 0.5, 0.8, "
                             "0.95}, tiles (10, 9), accumulating and replacing traces; 100 episodes",
                             lambda: mountain_car_batches(alpha_lambda_conditions()), default_runs=50),
    "mc-lambda": Study("mc-lambda", "AMRLS (WBC, WMV, WQV) of SARSA(λ = 0.3, 0.5, 0.8) at α = 0.01 and each "
                       "learner alone, both trace kinds; 100 episodes",
                       lambda: mountain_car_batches(lambda_conditions()), default_runs=30),
    "mc-featurization": Study("mc-featurization", "SARSA(0.8) with tilings (10, 9), (10, 5), (5, 9) and their "
                              "AMRLS (WMV, WBC) at α = 0.01, 0.05, 0.15, both trace kinds; 100 episodes",
                              lambda: mountain_car_batches(featurization_conditions()), default_runs=30),
}

# --------------------------------------------------------------------------- the dissertation's numbers

# Table 5.10: mean steps over the first 20 episodes (50 runs); PAPER_5_10[λ][α].
PAPER_5_10 = {
    0.3: {0.01: 616.2, 0.05: 286.4, 0.1: 245.3, 0.15: 259.8},
    0.5: {0.01: 581.9, 0.05: 262.3, 0.1: 247.8, 0.15: 338.2},
    0.8: {0.01: 508.5, 0.05: 254.8, 0.1: 458.6, 0.15: 684.0},
    0.95: {0.01: 364.4, 0.05: 295.3, 0.1: 771.6, 0.15: 830.5},
}
# §5.4.2 on Fig. 5.13: AMRLS "reduces to 343.8 (... 30 runs)", against Table 5.10's α = 0.01 entries.
PAPER_5_13_AMRLS = 343.8
# Tables 5.11-5.13 (λ = 0.8, 30 runs): (success %, ±), (steps 1-20, ±), (steps 1-100, ±) per row, by α.
SUCCESS, STEPS_20, STEPS_100 = ("success rate in the first 100 episodes (%)", "average steps in the first 20 episodes",
                                "average steps in the first 100 episodes")
TABLE_COLUMNS = (SUCCESS, STEPS_20, STEPS_100)
TABLE_METRICS = {SUCCESS: f"% of a run's episodes 1-100 that reach the goal within {EPISODE_CAP} steps",
                 STEPS_20: "mean steps per episode, episodes 1-20", STEPS_100: "mean steps per episode, episodes 1-100"}
PAPER_FEATURIZATION = {
    0.01: {"(N_t, N_p) = (10, 9)": ((95, 0.9), (508, 19.0), (172, 4.6)),
           "(N_t, N_p) = (10, 5)": ((98, 0.4), (211, 7.6), (102, 1.5)),
           "(N_t, N_p) = (5, 9)": ((89, 1.0), (716, 17.7), (249, 7.5)),
           "AMRLS": ((93, 0.8), (539, 33.1), (183, 9.8))},
    0.05: {"(N_t, N_p) = (10, 9)": ((98, 0.9), (273, 53.6), (125, 14.2)),
           "(N_t, N_p) = (10, 5)": ((98, 0.3), (244, 19.3), (102, 11.5)),
           "(N_t, N_p) = (5, 9)": ((97, 0.7), (302, 25.1), (129, 10.3)),
           "AMRLS": ((98, 0.8), (299, 23.0), (128, 6.5))},
    0.15: {"(N_t, N_p) = (10, 9)": ((42, 15), (718, 143), (705, 127)),
           "(N_t, N_p) = (10, 5)": ((35, 8.9), (629, 106), (754, 168)),
           "(N_t, N_p) = (5, 9)": ((89, 2.1), (302, 8.1), (207, 199)),
           "AMRLS": ((75, 16), (413, 149), (351, 104))},
}
TABLE_IDS = {0.01: "table-5.11", 0.05: "table-5.12", 0.15: "table-5.13"}

# --------------------------------------------------------------------------- summaries


def _window_means(rec: ControlRecords, lo: int, hi: int) -> np.ndarray:
    """Each run's mean steps per episode over episodes ``lo..hi`` (from 1)."""
    return rec.steps[:, lo - 1:hi].mean(axis=1)


def _success_rates(rec: ControlRecords, episodes: int = EPISODES) -> np.ndarray:
    """Each run's share (%) of its first ``episodes`` episodes that reached the goal within the cap."""
    return 100.0 * rec.terminated[:, :episodes].mean(axis=1)


def _trace_suffix(traces: str) -> str:
    return "" if traces == TRACES else f" — {traces} traces"


def _alpha_lambda_grid(results):
    """``(traces, λ, α, records)`` for every cell of the α × λ study, in table order."""
    study = results["mc-alpha-lambda"]
    for traces in TRACE_KINDS:
        for lam in LAMBDAS:
            for alpha in ALPHAS:
                yield traces, lam, alpha, study[_grid_label(traces, lam, alpha)]


def _summarize_5_10(results, exp):
    out = []
    for traces, lam, alpha, rec in _alpha_lambda_grid(results):
        mean, std = mean_std(_window_means(rec, 1, 20))
        out.append(Record(exp.id, f"λ={lam:g}{_trace_suffix(traces)}", f"α={alpha:g}",
                          "mean steps per episode, episodes 1-20", mean, std, len(rec.run_index),
                          PAPER_5_10[lam][alpha]))
    return out


CURVE_WINDOWS = ((1, 20), (21, 50), (51, 100))


def _summarize_5_12(results, exp):
    out = []
    for traces, lam, alpha, rec in _alpha_lambda_grid(results):
        for lo, hi in CURVE_WINDOWS:
            mean, std = mean_std(_window_means(rec, lo, hi))
            out.append(Record(exp.id, f"λ={lam:g} α={alpha:g}{_trace_suffix(traces)}",
                              f"episodes {lo}-{hi}", "mean steps per episode", mean, std, len(rec.run_index),
                              PAPER_5_10[lam][alpha] if (lo, hi) == (1, 20) else None))
    return out


def _figures_5_12(results, out_dir: Path):
    study = results["mc-alpha-lambda"]
    paths = []
    for traces in TRACE_KINDS:
        for lam in LAMBDAS:
            curves = {f"α={alpha:g}": study[_grid_label(traces, lam, alpha)].steps for alpha in ALPHAS}
            name = f"figure-5.12-lambda-{lam:g}" + ("" if traces == TRACES else f"-{traces}")
            paths.append(learning_curves(out_dir / f"{name}.png", curves, ylabel="steps per episode (mean over runs)",
                                         title=f"Fig. 5.12: SARSA(λ={lam:g}), tiles (10, 9), {traces} traces"))
    return paths


def _summarize_5_13(results, exp):
    study = results["mc-lambda"]
    out = []
    for traces in TRACE_KINDS:
        whos = [f"AMRLS ({rule.upper()})" for rule in LAMBDA_RULES] + [f"λ={lam:g}" for lam in ENSEMBLE_LAMBDAS]
        for who in whos:
            rec = study[_lambda_label(traces, who)]
            paper = PAPER_5_13_AMRLS if who.startswith("AMRLS") else PAPER_5_10[float(who[2:])][ENSEMBLE_ALPHA]
            for lo, hi in CURVE_WINDOWS:
                mean, std = mean_std(_window_means(rec, lo, hi))
                out.append(Record(exp.id, who + _trace_suffix(traces), f"episodes {lo}-{hi}",
                                  f"mean steps per episode (α = {ENSEMBLE_ALPHA:g})", mean, std, len(rec.run_index),
                                  paper if (lo, hi) == (1, 20) else None))
    return out


def _figures_5_13(results, out_dir: Path):
    study = results["mc-lambda"]
    paths = []
    for traces in TRACE_KINDS:
        suffix = "" if traces == TRACES else f"-{traces}"
        curves = {who: study[_lambda_label(traces, who)].steps
                  for who in [f"AMRLS ({LAMBDA_RULES[0].upper()})"] + [f"λ={lam:g}" for lam in ENSEMBLE_LAMBDAS]}
        paths.append(learning_curves(out_dir / f"figure-5.13{suffix}.png", curves,
                                     ylabel="steps per episode (mean over runs)",
                                     title=f"Fig. 5.13: AMRLS ({LAMBDA_RULES[0].upper()}) of SARSA(λ), α = "
                                           f"{ENSEMBLE_ALPHA:g}, {traces} traces"))
        rules = {f"AMRLS ({rule.upper()})": study[_lambda_label(traces, f"AMRLS ({rule.upper()})")].steps
                 for rule in LAMBDA_RULES}
        paths.append(learning_curves(out_dir / f"figure-5.13-rules{suffix}.png", rules,
                                     ylabel="steps per episode (mean over runs)",
                                     title=f"Fig. 5.13, aggregation rules compared ({traces} traces)"))
    return paths


def _summarize_featurization(alpha):
    def summarize(results, exp):
        study = results["mc-featurization"]
        paper = PAPER_FEATURIZATION[alpha]
        out = []
        for traces in TRACE_KINDS:
            whos = ([_tiling_name(nt, np_) for nt, np_ in TILINGS]
                    + [f"AMRLS ({rule.upper()})" for rule in FEATURIZATION_RULES])
            for who in whos:
                rec = study[_featurization_label(traces, alpha, who)]
                published = paper["AMRLS" if who.startswith("AMRLS") else who]
                values = (_success_rates(rec), _window_means(rec, 1, 20), _window_means(rec, 1, EPISODES))
                for column, data, (p, p_std) in zip(TABLE_COLUMNS, values, published):
                    mean, std = mean_std(data)
                    out.append(Record(exp.id, who + _trace_suffix(traces), column, TABLE_METRICS[column], mean, std,
                                      len(rec.run_index), float(p), float(p_std)))
        return out
    return summarize


# --------------------------------------------------------------------------- reports

SETTINGS_NOTE = (
    "Settings (the same for every compared learner; see `amrls/experiments/mountain_car.py` for why): tile coding "
    "over [−1.2, 0.5] × [−0.07, 0.07] (N_t tilings of N_p × N_p tiles, uniform offsets); SARSA(λ) with α **per "
    "weight** (not α/N_t as in Sutton & Barto's code: read that way the steps are ten times smaller and every "
    "learner far slower than published, and only per-weight α makes the N_t = 5 learner the stable one at "
    "α = 0.15, as in Table 5.13); **accumulating traces** (Eq. 3.4; rows marked 'replacing traces' repeat "
    "everything with Sutton & Barto's replacing traces as a sensitivity check); "
    "γ = 1; Q = 0; greedy (ε = 0), ties at random; start x ~ U[−0.6, −0.4), v = 0; episodes capped at "
    f"{EPISODE_CAP} steps (inferred from Tables 5.11–5.13; a capped episode counts {EPISODE_CAP} steps and is a "
    "failure); 100 episodes per run; ensembles with accumulative weights, every learner learning from the "
    "ensemble's action. Spreads are standard deviations across runs.")

START_NOTE = (
    "The start state is the main reason our step counts are higher than published: we start at x ~ U[−0.6, −0.4), "
    "v = 0 (Sutton & Barto, Gymnasium; the dissertation gives none), from where even the time-optimal controller "
    "needs ≈ 97 steps on average, yet Table 5.11's (10, 5) row (first-20 mean 211, first-100 mean 102) implies ≈ 75 "
    "steps per episode over episodes 21–100 and Table 5.12's ≈ 66 — impossible from these starts. The dissertation "
    "probably started episodes anywhere in the state space (optimum ≈ 50 steps): a 10-run probe with starts uniform "
    "over [−1.2, 0.5) × [−0.07, 0.07) (`run_control` with `random_start=True`, not part of these outputs) gave "
    "success / first-20 / first-100 of 93 / 463 / 183 for (10, 9) at α = 0.01 against the published 95 / 508 / 172, "
    "and 237 steps for λ = 0.3, α = 0.1 against 245.")

WHY_5_10 = (
    START_NOTE + " Apart from the level, accumulating traces reproduce the published shape: at α = 0.01 a larger λ "
    "learns faster; a larger α learns faster at first and then diverges (§5.4.2: 'although a larger α value results "
    "in a good performance during the early procedure, the steady performance is not good'; see figure-5.12); and "
    "the best α for λ = 0.3 (0.1–0.15) is a failing one for λ = 0.8 and 0.95. The collapse starts earlier and is "
    "more complete than published (λ = 0.8, α = 0.1 and λ = 0.95, α = 0.05 fail here, where the dissertation still "
    "has 459 and 295 steps). With replacing traces (the sensitivity rows) nothing collapses and a larger α is always "
    "faster, which contradicts Table 5.10; this is why accumulating traces (the dissertation's Eq. 3.4) are the "
    "primary setting. Other unknowns — the dissertation's random tile offsets, its tile layout (Eq. 3.13), "
    "exploration — may move the stability boundary.")

WHY_5_13 = (
    "The dissertation's AMRLS needs 343.8 steps per episode over the first 20 episodes, against 616.2 / 581.9 / "
    "508.5 for its members: 32 % fewer than the best member. We do not reproduce that gain with any rule. At the "
    "default 30 runs (seed 0) the voting ensembles (WBC, our a-priori primary rule, and WMV) are as slow as the "
    "λ = 0.5 member and slower than the λ = 0.8 one, in the first 20 episodes and later: the two similar members "
    "(λ = 0.3, 0.5) outvote the fastest one, which therefore agrees least with the executed actions and ends with "
    "the smallest accumulative weight (≈ 28 % of the total against ≈ 40 % for λ = 0.5). The Q-value "
    "rule WQV (allowed for homogeneous learners, §3.4.4) does better than the voting rules and than λ = 0.3 and "
    "0.5, but still not better than λ = 0.8 alone. With replacing traces the picture is the same. At α = 0.01 "
    "every member is slow for the same reason — small steps on optimistic values — and agreeing on an action does "
    "not make any member's values move faster. The text does not say how its ensemble cut the steps so far; "
    "§3.4.6 says the mountain-car learners also shared knowledge ('knowledge is updated more than one time at each "
    "time step'), which aggregating actions alone does not do and which would speed learning directly. "
    + START_NOTE)

WHY_FEATURIZATION = (
    "At α = 0.01 and 0.05 (Tables 5.11, 5.12) the published pattern holds: the tilings rank as published ((10, 5) "
    "best, (5, 9) worst), the success rates are close to the published ones, and AMRLS lies between its best and "
    "worst member ('better than the worst', §5.4.2), close to its (10, 9) member, as published. At "
    "α = 0.15 (Table 5.13) accumulating traces make both N_t = 10 learners collapse, as published but more "
    "completely (a few % success against 42 % and 35 %), and the N_t = 5 learner, the published survivor "
    "(89 %), degrades too. AMRLS collapses with its majority instead of staying near its best member as the "
    "dissertation's did (75 %): two of its three members diverge, their votes decide the action and every member "
    "learns from those actions. With replacing traces nothing collapses at α = 0.15 (all ≥ 99 % success), so the "
    "table's point cannot be tested there. Success is reaching the goal within "
    f"{EPISODE_CAP} steps (the dissertation does not define it). " + START_NOTE)


def _experiment_table(alpha: float) -> Experiment:
    exp_id = TABLE_IDS[alpha]
    number = exp_id.removeprefix("table-")
    return Experiment(exp_id, f"Aggregation of tilings (10, 9), (10, 5), (5, 9), λ = {FEATURIZATION_LAMBDA:g}, "
                      f"α = {alpha:g}", f"§5.4.2, Table {number}", ("mc-featurization",),
                      _summarize_featurization(alpha),
                      notes=SETTINGS_NOTE + " Primary rule WMV (§3.4.5: different featurizations are heterogeneous; "
                      "§5.3 used WMV for heterogeneous learners); WBC is shown beside it. The paper's AMRLS row is "
                      "set beside both.", comparison=WHY_FEATURIZATION)


EXPERIMENTS = [
    Experiment("table-5.10", "Influence of α, λ on the early learning performance (mean steps, episodes 1-20)",
               "§5.4.2, Table 5.10", ("mc-alpha-lambda",), _summarize_5_10, notes=SETTINGS_NOTE,
               comparison=WHY_5_10),
    Experiment("figure-5.12", "Learning performance with different values of α and λ", "§5.4.2, Figure 5.12",
               ("mc-alpha-lambda",), _summarize_5_12, _figures_5_12,
               notes=SETTINGS_NOTE + " Paper numbers (episodes 1-20) are Table 5.10's; the figure itself has none.",
               comparison=WHY_5_10),
    Experiment("figure-5.13", "AMRLS of SARSA(λ = 0.3, 0.5, 0.8) at α = 0.01 against each learner",
               "§5.4.2, Figure 5.13", ("mc-lambda",), _summarize_5_13, _figures_5_13,
               notes=SETTINGS_NOTE + " Primary rule WBC (the dissertation's rule for aggregating λ values on the "
               "cart-pole, §5.3); WMV and WQV (weighted Q-values, allowed for homogeneous learners, §3.4.4) are "
               "shown beside it. Paper: AMRLS 343.8 (30 runs); the single learners' 616.2, 581.9, 508.5 are Table "
               "5.10's (50 runs).", comparison=WHY_5_13),
    *(_experiment_table(alpha) for alpha in FEATURIZATION_ALPHAS),
]
