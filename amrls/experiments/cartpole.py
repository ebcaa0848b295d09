"""§5.3, the cart-pole balancing system: Tables 5.8–5.9 and Figures 5.8–5.10.

The task is the dissertation's (§5.3.1, :mod:`amrls.envs.cartpole`): Eqs.
(5.2)–(5.3) with semi-implicit Euler at τ = 0.02 s, every episode from the
zero state, failure at |θ| > 12° or |x| > 2.4 m, reward 0 while balanced and −2
on failure, Barto, Sutton & Anderson's 162 boxes as the (tabular) state, two
actions (±10 N). A run ends in success when an episode lasts 100,000 steps
and in failure after 1,000 failed episodes (:func:`amrls.runner.control.run_control`).

Conditions (50 runs each):

* Table 5.8, Figures 5.8 and 5.9 (study ``cartpole-lambda``): homogeneous
  AMRLS of three SARSA(λ) learners (λ = 0.1, 0.5, 0.8) with WBC against each
  learner alone; the same with Watkins Q(λ);
* Table 5.9, Figure 5.10 (study ``cartpole-algorithms``): heterogeneous AMRLS
  of AC(λ), Q(λ), SARSA(λ), all λ = 0.7, with WMV against each learner alone.

A single learner is run through the same agent with the condition's rule
(with one learner WBC and WMV both reduce to its greedy action, then the same
ε-greedy exploration), so the only difference between AMRLS and a single
learner is the ensemble.

Settings the dissertation leaves open, chosen once and kept fixed across every
compared learner (single learners and AMRLS alike):

* γ = 0.95, the discount of Barto et al.'s ``pole.c``; Q (and the ASE/ACE's
  weights) initialised to 0, which with the 0/−2 reward is optimistic;
* α = 0.1, the textbook step size, for every Q(λ) and SARSA(λ) learner;
* accumulating traces (Barto et al.'s ASE and ACE accumulate their traces),
  decayed by γλ (the ASE/ACE's by λ and λ_v, as in ``pole.c``), dropped below
  1e-4, cleared at the start of every episode;
* ε-greedy on the aggregated scores (§5.3.1 "the ε-greedy strategy is
  adopted"), decayed as §2.1.6 asks: ε = 0.01·0.99^episode (0.0037 at
  episode 100, 0.00049 at episode 300). ε > 0 matters: with ε = 0 and the
  optimistic start Q(λ) and SARSA(λ) make identical runs;
* AC(λ) of Table 5.9: Barto, Sutton & Anderson's ASE/ACE (learner
  ``barto_ac``, §5.3.1 "Barto et al.'s method is extended") with pole.c's
  constants — actor α = 1000, critic β = 0.5 and λ_v = 0.8 — and the table's
  λ = 0.7 as the actor's trace factor; it votes its most probable action
  (push right iff w > 0);
* weights: accumulative (§3.4.2) for WBC and WMV.

How they were chosen: on pilot sweeps of 10–20 runs of the *single learners
only* (never of AMRLS), over α ∈ {0.1, 0.2, 0.5}, accumulating/replacing
traces, and ε ∈ {0, 0.01·0.99^e, 0.05·0.99^e, 0.1·0.99^e, 0.1·0.995^e}, taking
the setting under which the most single-learner runs succeed (α = 0.1 and
ε = 0.01·0.99^e: 80–100% of the runs of every SARSA(λ) and Q(λ) learner;
at α = 0.5 at most half succeed). The settings were fixed before any AMRLS
condition was run; a selection on the single learners can only favour them.

Metrics (per run, then mean and population standard deviation over the runs,
failed runs included):

* *episodes*: the episodes a run took — the last one balanced 100,000 steps —
  or 1,000 when the run failed (the dissertation's "1000 (failure)");
* *steps*: all steps of the run, the successful 100,000-step episode
  included, in units of 10^5 as in the tables;
* *CPU time*: the run's thread CPU time, in seconds (compiled code: orders of
  magnitude below the dissertation's, compare ratios only);
* *failed runs*: how many of the R runs hit 1,000 failures; its spread is the
  binomial standard deviation √(R·p·(1 − p)) of that count (p the failed share).
"""

from __future__ import annotations

import math
from functools import partial
from pathlib import Path

import numpy as np

from amrls.ensemble import EnsembleSpec
from amrls.experiments.plotting import distribution_panel, save_figure  # (selects the Agg backend)
from amrls.experiments.base import Experiment, Record, RunBatch, Study, mean_std
from amrls.features.maps import FeatureMap
from amrls.learners import LearnerSpec
from amrls.exploration import ExplorationSpec
from amrls.runner.control import ControlRecords, run_control
from amrls.weights import WeightSpec

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

ALPHA = 0.1
GAMMA = 0.95
TRACES = "accumulating"
EXPLORATION = ExplorationSpec("epsilon_greedy", start=0.01, end=0.0, rate=0.99, schedule="exponential")
WEIGHTS = WeightSpec("accumulative")
LAMBDAS = (0.1, 0.5, 0.8)
ALGORITHM_LAMBDA = 0.7
MAX_EPISODES = 1_000  # §5.3.1: a run fails after 1,000 failures
SUCCESS_STEPS = 100_000  # ... and succeeds when an episode lasts 100,000 steps
FAMILIES = {"SARSA(λ)": "sarsa_lambda", "Q(λ)": "q_lambda"}


# AC(λ) of Table 5.9 is "Barto et al.'s method extended" (§5.3.1): the ASE/ACE of pole.c, with its own
# constants: actor α = 1000 on (1 − λ)(y − ½)-scaled traces, critic β = 0.5 and λ_v = 0.8;
# the table's λ = 0.7 is the actor's trace factor.
BARTO_ALPHA, BARTO_BETA, BARTO_LAMBDA_CRITIC = 1000.0, 0.5, 0.8


def learner(algorithm: str, lam: float) -> LearnerSpec:
    """One §5.3.2 learner at trace factor ``lam``: ``barto_ac`` with pole.c's constants, else this module's α."""
    if algorithm == "barto_ac":
        return LearnerSpec("barto_ac", alpha=BARTO_ALPHA, beta=BARTO_BETA, gamma=GAMMA, lam=lam,
                           lam_critic=BARTO_LAMBDA_CRITIC)
    return LearnerSpec(algorithm, alpha=ALPHA, gamma=GAMMA, lam=lam, traces=TRACES)


def ensemble(learners, rule) -> EnsembleSpec:
    return EnsembleSpec(tuple(learners), rule=rule, weights=WEIGHTS, exploration=EXPLORATION)


def lambda_conditions() -> dict[str, EnsembleSpec]:
    """§5.3.2, first case: AMRLS (WBC) of one algorithm at λ = 0.1, 0.5, 0.8, and each learner alone."""
    conditions = {}
    for family, algorithm in FAMILIES.items():
        conditions[f"{family} AMRLS"] = ensemble([learner(algorithm, lam) for lam in LAMBDAS], "wbc")
        for lam in LAMBDAS:
            conditions[f"{family} λ={lam:g}"] = ensemble([learner(algorithm, lam)], "wbc")
    return conditions


def algorithm_conditions() -> dict[str, EnsembleSpec]:
    """§5.3.2, second case: AMRLS (WMV) of AC(λ), Q(λ), SARSA(λ) at λ = 0.7, and each learner alone."""
    learners = {label: learner(algorithm, ALGORITHM_LAMBDA)
                for label, algorithm in (("AC(λ)", "barto_ac"), ("Q(λ)", "q_lambda"), ("SARSA(λ)", "sarsa_lambda"))}
    conditions = {"AMRLS": ensemble(learners.values(), "wmv")}
    conditions.update({label: ensemble([spec], "wmv") for label, spec in learners.items()})
    return conditions


def cartpole_batches(conditions: dict[str, EnsembleSpec]) -> dict[str, RunBatch]:
    """Each ensemble as a batch of §5.3.1 runs: boxes, until 100,000 balanced steps or 1,000 failures."""
    return {label: partial(run_control, spec, "cartpole", FeatureMap.boxes(), max_episodes=MAX_EPISODES,
                           episode_cap=SUCCESS_STEPS, success_steps=SUCCESS_STEPS)
            for label, spec in conditions.items()}


STUDIES = {
    "cartpole-lambda": Study("cartpole-lambda", "SARSA(λ) and Q(λ), λ = 0.1/0.5/0.8, alone and as AMRLS with WBC; "
                             "until 100,000 balanced steps or 1,000 failures",
                             lambda: cartpole_batches(lambda_conditions())),
    "cartpole-algorithms": Study("cartpole-algorithms", "AC(λ), Q(λ), SARSA(λ) at λ = 0.7, alone and as AMRLS with "
                                 "WMV; until 100,000 balanced steps or 1,000 failures",
                                 lambda: cartpole_batches(algorithm_conditions())),
}

# --------------------------------------------------------------------------- the dissertation's numbers

EPISODES, STEPS, CPU, FAILED = "Episode", "Step(10^5)", "CPU-time (s)", "Failed runs"
METRICS = {
    EPISODES: "episodes per run (the last balanced 100,000 steps; 1,000 = the run failed)",
    STEPS: "total steps per run, in 10^5",
    CPU: "CPU seconds per run",
    FAILED: "runs that hit 1,000 failures (count; spread √(R·p·(1−p)))",
}
LAMBDA_COLUMNS = ("AMRLS", "λ=0.1", "λ=0.5", "λ=0.8")
ALGORITHM_COLUMNS = ("AMRLS", "AC(λ)", "Q(λ)", "SARSA(λ)")

# Table 5.8 (mean, std). The λ = 0.1 learners failed every run: the table prints "1000 (failure)" (SARSA) and
# "failure" (Q), both with std 0, for the episodes, and "failure" with a std for steps and CPU time.
# Failed runs are not in the table; the text says AMRLS "is consistently successful" and "each learning
# algorithm fails once" (Figs. 5.8(a), 5.9(a)), and λ = 0.1 failed all 50 runs (1000 episodes, std 0).
PAPER_5_8 = {
    "SARSA(λ)": {
        EPISODES: {"AMRLS": (408, 172.2), "λ=0.1": (1000, 0), "λ=0.5": (705, 265.7), "λ=0.8": (420, 208.5)},
        STEPS: {"AMRLS": (5.5, 3.2), "λ=0.1": (None, 0.3), "λ=0.5": (7.2, 4.2), "λ=0.8": (5.3, 3.3)},
        CPU: {"AMRLS": (65, 37.1), "λ=0.1": (None, 2.1), "λ=0.5": (67, 45.7), "λ=0.8": (42, 21.6)},
        FAILED: {"AMRLS": (0, None), "λ=0.1": (50, None), "λ=0.5": (1, None), "λ=0.8": (1, None)},
    },
    "Q(λ)": {
        EPISODES: {"AMRLS": (409, 200.2), "λ=0.1": (1000, 0), "λ=0.5": (684, 227.6), "λ=0.8": (456, 227.5)},
        STEPS: {"AMRLS": (6.1, 4.5), "λ=0.1": (None, 0.3), "λ=0.5": (11.4, 7.5), "λ=0.8": (7.6, 5.9)},
        CPU: {"AMRLS": (74, 43.2), "λ=0.1": (None, 2.1), "λ=0.5": (76, 49.6), "λ=0.8": (57, 46.9)},
        FAILED: {"AMRLS": (0, None), "λ=0.1": (50, None), "λ=0.5": (1, None), "λ=0.8": (1, None)},
    },
}
# Table 5.9 (mean, std); failed runs are not reported.
PAPER_5_9 = {
    EPISODES: {"AMRLS": (237, 118.4), "AC(λ)": (159, 178.3), "Q(λ)": (452, 263.5), "SARSA(λ)": (421, 205.2)},
    STEPS: {"AMRLS": (3.7, 2.1), "AC(λ)": (5.0, 5.4), "Q(λ)": (6.5, 4.4), "SARSA(λ)": (5.3, 3.6)},
    CPU: {"AMRLS": (55, 31.3), "AC(λ)": (34, 27.9), "Q(λ)": (45, 30.3), "SARSA(λ)": (40, 24.0)},
    FAILED: {column: (None, None) for column in ALGORITHM_COLUMNS},
}


def run_metrics(rec: ControlRecords) -> dict[str, np.ndarray]:
    """Each run's value of every metric (failed runs as a 0/1 per run)."""
    return {EPISODES: rec.episodes.astype(float), STEPS: rec.total_steps / 1e5, CPU: rec.cpu_seconds,
            FAILED: (~rec.success).astype(float)}


def _cell(exp_id: str, row: str, column: str, metric: str, rec: ControlRecords, paper) -> Record:
    values = run_metrics(rec)[metric]
    if metric == FAILED:
        # A count of runs; its spread is the binomial standard deviation √(R·p·(1 − p)) of that count.
        p = float(values.mean())
        mean, std = float(values.sum()), math.sqrt(len(values) * p * (1 - p))
    else:
        mean, std = mean_std(values)
    return Record(exp_id, row, column, METRICS[metric], mean, std, len(rec.run_index), *paper)


def _summarize_5_8(results, exp):
    study = results["cartpole-lambda"]
    return [_cell(exp.id, f"{family} {metric}", column, metric, study[f"{family} {column}"], paper)
            for family, rows in PAPER_5_8.items() for metric, columns in rows.items()
            for column, paper in columns.items()]


def _summarize_5_9(results, exp):
    study = results["cartpole-algorithms"]
    return [_cell(exp.id, metric, column, metric, study[column], paper)
            for metric, columns in PAPER_5_9.items() for column, paper in columns.items()]


def _summarize_lambda_figure(family):
    def summarize(results, exp):
        study = results["cartpole-lambda"]
        return [_cell(exp.id, column, metric, metric, study[f"{family} {column}"], PAPER_5_8[family][metric][column])
                for column in LAMBDA_COLUMNS for metric in METRICS]
    return summarize


def _summarize_5_10(results, exp):
    study = results["cartpole-algorithms"]
    return [_cell(exp.id, column, metric, metric, study[column], PAPER_5_9[metric][column])
            for column in ALGORITHM_COLUMNS for metric in METRICS]


# --------------------------------------------------------------------------- figures

PANELS = ((EPISODES, "(a) episodes (failures) to success"), (STEPS, "(b) training steps (10^5)"),
          (CPU, "(c) CPU time (s)"))


CAP_LABEL = f"{MAX_EPISODES:,} failures: the run stopped without success"


def _bar_panels(path: Path, records: dict[str, ControlRecords], paper: dict[str, dict], title: str) -> Path:
    """Three panels (episodes, steps, CPU time) of each condition's runs as box plots with every run a dot
    (:func:`~amrls.experiments.plotting.distribution_panel`: the values are skewed and capped at 1,000
    failures, so a mean ± std bar would misstate them; steps and CPU time on log axes, since a few long runs
    span orders of magnitude), the published mean as a hollow diamond; the number of failed runs is written
    above each box."""
    labels = list(records)
    colours = {label: "tab:red" if label == "AMRLS" else "tab:blue" for label in labels}
    fig, axes = plt.subplots(1, 3, figsize=(11.5, 3.9))
    for ax, (metric, name) in zip(axes, PANELS):
        values = {label: run_metrics(records[label])[metric] for label in labels}
        published = {label: paper[metric][label][0] for label in labels} if metric != CPU else None
        # (the dissertation's CPU seconds are another machine and implementation: not marked)
        distribution_panel(ax, values, paper=published, colours=colours, log=metric != EPISODES)
        if metric == EPISODES:
            for i, label in enumerate(labels):
                failed = int((~records[label].success).sum())
                ax.annotate(f"{failed} failed", (i, 1.0), xycoords=("data", "axes fraction"), ha="center",
                            va="top", fontsize=7, xytext=(0, -2), textcoords="offset points")
            ax.axhline(MAX_EPISODES, color="0.5", ls=":", lw=1, label=CAP_LABEL)
            ax.set_ylim(0, MAX_EPISODES * 1.12)
        ax.set_title(name + (", log scale" if metric != EPISODES else ""), fontsize=9)
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=len(names), fontsize=8, frameon=False)
    n_runs = len(next(iter(records.values())).run_index)
    fig.suptitle(f"{title} (n = {n_runs} runs per condition)", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return save_figure(fig, path)


def _run_panels(path: Path, records: dict[str, ControlRecords], title: str) -> Path:
    """The same three quantities run by run (x: run), the form of the dissertation's Figs. 5.8–5.10."""
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 7.5), sharex=True)
    for ax, (metric, name) in zip(axes, PANELS):
        for label, rec in records.items():
            values = run_metrics(rec)[metric]
            ax.plot(rec.run_index + 1, values, marker="o", ms=2.5, lw=1.6 if label == "AMRLS" else 0.9,
                    label=label, color="tab:red" if label == "AMRLS" else None)
        ax.set_ylabel(name.split(" ", 1)[1], fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].axhline(MAX_EPISODES, color="0.5", ls=":", lw=1, label=CAP_LABEL)
    axes[-1].set_xlabel("run")
    axes[-1].xaxis.get_major_locator().set_params(integer=True)
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="upper center", bbox_to_anchor=(0.5, 0.955), ncol=len(names), fontsize=8,
               frameon=False)  # above the panels: inside, it hid the runs it describes
    n_runs = len(next(iter(records.values())).run_index)
    fig.suptitle(f"{title} (n = {n_runs} runs)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    return save_figure(fig, path)


def _figures_lambda(family: str, number: str):
    def figures(results, out_dir: Path):
        study = results["cartpole-lambda"]
        records = {column: study[f"{family} {column}"] for column in LAMBDA_COLUMNS}
        title = f"Fig. {number}: WBC aggregation of {family} with λ = 0.1, 0.5, 0.8"
        return [_bar_panels(out_dir / f"figure-{number}.png", records, PAPER_5_8[family], title),
                _run_panels(out_dir / f"figure-{number}-runs.png", records, title + ", run by run")]
    return figures


def _figures_5_10(results, out_dir: Path):
    records = {column: results["cartpole-algorithms"][column] for column in ALGORITHM_COLUMNS}
    title = "Fig. 5.10: WMV aggregation of AC(λ), Q(λ), SARSA(λ), λ = 0.7"
    return [_bar_panels(out_dir / "figure-5.10.png", records, PAPER_5_9, title),
            _run_panels(out_dir / "figure-5.10-runs.png", records, title + ", run by run")]


# --------------------------------------------------------------------------- experiments

SETTINGS_NOTE = (
    "Settings (fixed for every compared learner): Barto's 162 boxes, reward 0 / −2 on failure, start at the zero "
    f"state; α = {ALPHA}, γ = {GAMMA}, accumulating traces, ε = 0.01·0.99^episode on the aggregated scores, "
    f"accumulative weights; Table 5.9's AC(λ) is Barto's ASE/ACE (α = {BARTO_ALPHA:g}, β = {BARTO_BETA}, "
    f"λ_v = {BARTO_LAMBDA_CRITIC}). A run succeeds when an episode lasts 100,000 steps and fails "
    "after 1,000 failures; means and population standard deviations are over all runs, failed ones included "
    "(1,000 episodes). Chosen on pilot runs of the single learners only; see `amrls/experiments/cartpole.py`. "
    "'—' in the paper columns: the dissertation prints 'failure' there (λ = 0.1), or gives no number."
)
CPU_NOTE = "CPU times are compiled code against the dissertation's implementation, so only their ratios mean anything."
WHY_5_8 = (
    "Why it differs (numbers at the default 50 runs, seed 0). The dissertation gives neither α, γ, ε nor its "
    "traces; under ours a run that succeeds does so sooner than the dissertation's (a median of 96–217 episodes "
    "against published means of 400–700), but all conditions save one also have runs that fail (SARSA(λ): 4–12 "
    "of 50, Q(λ): 0–6 of 50). A failed run counts 1,000 episodes and, because its episodes grow to tens of "
    "thousands of steps before they fail, up to millions of steps, so a few failed runs dominate our means and "
    "make our standard deviations larger than the published ones. λ = 0.1, which failed all of the "
    "dissertation's runs, learns in most of ours (6 and 3 failed runs): its successful runs are the slowest of "
    "each family (median 216.5 and 195 episodes), but it does not fail most often (SARSA(λ) with λ = 0.8 fails 12 "
    "runs), so its total failure is not reproduced — with 162 tabular boxes and optimistic zero values a short "
    "trace slows learning down without preventing it, and we know of no setting that would make it fail always "
    "without being chosen for that purpose. AMRLS with Q(λ) has the fewest episodes and steps and never fails, "
    "like the dissertation's AMRLS; AMRLS with SARSA(λ) has the fewest episodes and failed runs of its family "
    "(4 against 5–12) but the most steps (its failed runs are long), so there it is not better than every "
    "learner on every measure. AMRLS costs 1.5–2.2 times a single learner's CPU time per run — more than the "
    "dissertation's 'only a little longer than that of each algorithm' — and less than the three together."
)
WHY_5_9 = (
    "Why it differs (numbers at the default 50 runs, seed 0). AC(λ) here is Barto et al.'s ASE/ACE (pole.c's "
    "updates, α = 1000, β = 0.5, λ_v = 0.8, with the table's λ = 0.7 for the actor); inside AMRLS — and alone, "
    "as the m = 1 case of the same agent — it acts on its decision (push right iff w > 0) with the ensemble's small "
    "ε. It fails 28 of 50 runs, and the cause is the table's λ = 0.7, not the greedy action: over 100 runs of "
    "AC(λ) alone (seed 0, streams of their own), acting greedily it succeeds in 47 of 100 runs at λ = 0.7 and in "
    "98 of 100 at pole.c's λ = 0.9, and sampling its own stochastic policy (rule wap, proportional exploration) "
    "does no better at λ = 0.7 (44 of 100). The runs it wins it wins fast "
    "(fewest steps). Q(λ) fails 7 and SARSA(λ) 6 runs. AMRLS (WMV) fails only 5 runs and needs the fewest "
    "episodes on average — the robustness the dissertation claims, though its AMRLS never failed and its AC(λ) "
    "alone needed fewer episodes (159) than AMRLS (237). Failed runs count 1,000 episodes each and dominate our "
    "means and standard deviations. AMRLS costs about twice a single learner's CPU time per run (1.7–2.5 times)."
)

EXPERIMENTS = [
    Experiment("table-5.8", "Aggregation of λ (WBC): SARSA(λ) and Q(λ), λ = 0.1, 0.5, 0.8", "§5.3.2, Table 5.8",
               ("cartpole-lambda",), _summarize_5_8, notes=SETTINGS_NOTE, comparison=WHY_5_8 + " " + CPU_NOTE),
    Experiment("table-5.9", "Aggregation of AC(λ), Q(λ), SARSA(λ) at λ = 0.7 (WMV)", "§5.3.2, Table 5.9",
               ("cartpole-algorithms",), _summarize_5_9, notes=SETTINGS_NOTE, comparison=WHY_5_9 + " " + CPU_NOTE),
    Experiment("figure-5.8", "Episodes, steps and CPU time: WBC aggregation of SARSA(λ), λ = 0.1, 0.5, 0.8",
               "§5.3.2, Figure 5.8", ("cartpole-lambda",), _summarize_lambda_figure("SARSA(λ)"),
               _figures_lambda("SARSA(λ)", "5.8"), notes=SETTINGS_NOTE, comparison=WHY_5_8 + " " + CPU_NOTE),
    Experiment("figure-5.9", "Episodes, steps and CPU time: WBC aggregation of Q(λ), λ = 0.1, 0.5, 0.8",
               "§5.3.2, Figure 5.9", ("cartpole-lambda",), _summarize_lambda_figure("Q(λ)"),
               _figures_lambda("Q(λ)", "5.9"), notes=SETTINGS_NOTE, comparison=WHY_5_8 + " " + CPU_NOTE),
    Experiment("figure-5.10", "Episodes, steps and CPU time: WMV aggregation of AC(λ), Q(λ), SARSA(λ), λ = 0.7",
               "§5.3.2, Figure 5.10", ("cartpole-algorithms",), _summarize_5_10, _figures_5_10, notes=SETTINGS_NOTE,
               comparison=WHY_5_9 + " " + CPU_NOTE),
]
