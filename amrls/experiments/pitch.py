"""§5.5.1, aircraft pitch control: Figures 5.16–5.18, with an LQR baseline and a step-response table.

The task is :mod:`amrls.envs.pitch` (§5.5.1: Euler on A, B at τ = 0.02 s, 11
elevator angles, the limits with q's as written, success when θ is within 1°
by the 10-s deadline and stays there 100 s — 5,500 steps —, failure on a limit
or outside 1° after the deadline; the episode starts from the pitch
disturbance θ0 = −0.2 rad, the CTMS design step). Features: Albus's CMAC
(§2.2.3, ``FeatureMap.cmac``) with 7 sections per variable over the limits,
m_n = 5 neighbours and a physical memory of m = 2,048 cells (the conceptual
memory has 5·8³ = 2,560; the Fibonacci hash shares 41 % of them, the
fewest possible is 40 %, ``amrls.features.cmac_collisions``).

Conditions (30 runs each; a run ends at its first successful episode or
after 300 episodes):

* study ``pitch-algorithms`` — Figures 5.16(d) and 5.17: SARSA(λ), Q(λ),
  R-learning alone, and AMRLS of the three with WMV (the dissertation's rule
  for heterogeneous learners, §3.4.5 and Table 5.9);
* study ``pitch-lambda`` — Figure 5.18: AMRLS of λ = 0.1, 0.5, 0.8 for
  SARSA(λ) and for Q(λ), each with WMV and with WBC.

Settings the dissertation leaves open, fixed for every compared learner:
α = 0.02 per weight (five weights are active, so 0.1 on a value), γ = 0.99
(R-learning is undiscounted, β = 0.01 for its average reward, λ = 0 as its
name in §5.5.1 has none), λ = 0.8 in Figure 5.17, accumulating traces,
ε-greedy on the aggregated scores with ε = 0.1·0.99^episode, accumulative
weights, Q = 0 at the start. Chosen on pilot runs (8–16 runs, seeds 1–2) of
*single* SARSA(λ) learners only: α = 0.1 failed every run in 400 episodes,
α = 0.01–0.05 succeeded in every run (≈ 20 episodes); R-learning failed every
run under every α ∈ {0.005, 0.02, 0.05}, β ∈ {0.001, 0.01, 0.1}, λ ∈ {0, 0.8}
tried. No AMRLS condition was run before the settings were fixed.

After training, each run's *greedy* policy (ε = 0, the ensemble's
aggregation with its learned weights, ties broken from the run's own stream)
flies 20 s from the disturbance; the figures draw θ, q, α and δ_e of those
flights (every run thin, run 1 bold), as the dissertation draws its panels,
except δ_e, which a learned policy switches every step: the runs' median of
its 0.5-s means with their interquartile band.
The flight from θ0 = −0.2 rad to 0 is the response to a 0.2 rad step command
(same error dynamics, ``tests/test_pitch.py``), so its step metrics
(:func:`amrls.envs.pitch_lqr.step_metrics`, python-control's ``step_info``
conventions) make the step-response table, measured the same way for the LQR
baseline (:mod:`amrls.envs.pitch_lqr`): rounded to the 11 angles, and
unsaturated — the CTMS design, whose published figures are its reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import partial
from pathlib import Path

import numpy as np

from amrls.ensemble import EnsembleSpec
from amrls.envs import pitch
from amrls.envs import pitch_lqr as lqr
from amrls.experiments.plotting import (  # (selects the Agg backend)
    Flight, FlightRow, curve_markers, distribution_panel, flight_panels, readable_log_axis, save_figure)
from amrls.experiments.base import Experiment, Record, Study, condition_stream, mean_std, trained_agent
from amrls.exploration import ExplorationSpec
from amrls.learners import LearnerSpec
from amrls.runner.control import ControlRecords, run_control
from amrls.weights import WeightSpec

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

ALPHA = 0.02
GAMMA = 0.99
LAMBDA = 0.8
LAMBDAS = (0.1, 0.5, 0.8)
R_BETA = 0.01
TRACES = "accumulating"
EXPLORATION = ExplorationSpec("epsilon_greedy", start=0.1, end=0.0, rate=0.99, schedule="exponential")
WEIGHTS = WeightSpec("accumulative")
MAX_EPISODES = 300
RUNS = 30
FLIGHT_SECONDS = 20.0
"""How long each greedy policy flies after training (the figures' time axis)."""
PARAMS = pitch.DEFAULT_PARAMS
SUCCESS_STEPS = pitch.success_steps(PARAMS)
FEATURES = pitch.default_features()
ALGORITHMS = {"SARSA(λ)": "sarsa_lambda", "Q(λ)": "q_lambda", "R-learning": "r_learning"}
FAMILIES = {"SARSA(λ)": "sarsa_lambda", "Q(λ)": "q_lambda"}


def learner(algorithm: str, lam: float = LAMBDA) -> LearnerSpec:
    """One learner of this section's settings (R-learning: undiscounted, one-step, β = 0.01)."""
    if algorithm == "r_learning":
        return LearnerSpec("r_learning", alpha=ALPHA, beta=R_BETA, traces=TRACES)
    return LearnerSpec(algorithm, alpha=ALPHA, gamma=GAMMA, lam=lam, traces=TRACES)


def ensemble(learners, rule: str = "wmv") -> EnsembleSpec:
    return EnsembleSpec(tuple(learners), rule=rule, weights=WEIGHTS, exploration=EXPLORATION)


def algorithm_conditions() -> dict[str, EnsembleSpec]:
    """Figure 5.17: each algorithm alone, and AMRLS (WMV) of the three."""
    conditions = {label: ensemble([learner(algorithm)]) for label, algorithm in ALGORITHMS.items()}
    conditions["AMRLS"] = ensemble([learner(algorithm) for algorithm in ALGORITHMS.values()], "wmv")
    return conditions


def lambda_conditions() -> dict[str, EnsembleSpec]:
    """Figure 5.18: AMRLS of λ = 0.1, 0.5, 0.8, for SARSA(λ) and Q(λ), with WMV and WBC."""
    return {f"{family} {rule.upper()}": ensemble([learner(algorithm, lam) for lam in LAMBDAS], rule)
            for family, algorithm in FAMILIES.items() for rule in ("wmv", "wbc")}


# --------------------------------------------------------------------------- runs and greedy flights


@dataclass
class PitchRecords(ControlRecords):
    """:class:`ControlRecords` plus each run's greedy flight after training (per-run arrays, so they concatenate).

    ``flights (runs, n + 1, 4)``: α, q, θ (rad) and δ_e (rad; the last sample
    repeats the one before) every τ from the disturbance, for
    :data:`FLIGHT_SECONDS`; ``flight_failed_at (runs,)``: when the flight first
    broke a rule of the task (NaN: never).
    """

    flights: np.ndarray | None = None
    flight_failed_at: np.ndarray | None = None

    def rollout(self, k: int) -> lqr.Rollout:
        """Run k's flight as a :class:`~amrls.envs.pitch_lqr.Rollout`."""
        f = self.flights[k]
        t = np.arange(f.shape[0]) * PARAMS.tau
        return lqr.Rollout(t, f[:, 0], f[:, 1], f[:, 2], f[:-1, 3], float(self.flight_failed_at[k]))


def greedy_flight(spec: EnsembleSpec, state, run: int, seconds: float = FLIGHT_SECONDS) -> lqr.Rollout:
    """Run ``run``'s greedy policy (its learned W, ρ, weights; its own random stream for ties) from the start."""
    agent = trained_agent(spec, state, run, FEATURES, pitch.N_ACTIONS)
    return lqr.rollout(PARAMS, lambda obs: pitch.elevator(PARAMS, agent.greedy_action(obs)), seconds)


def _as_array(result: lqr.Rollout) -> np.ndarray:
    delta = np.append(result.delta, result.delta[-1])
    return np.stack([result.alpha, result.q, result.theta, delta], axis=1)


def run_pitch(spec: EnsembleSpec, *, runs: int, seed: int, stream: int, first_run: int, jobs: int | None
              ) -> PitchRecords:
    """A batch of §5.5.1 runs (until success or :data:`MAX_EPISODES`), then each run's greedy flight."""
    rec = run_control(spec, pitch.NAME, FEATURES, runs=runs, max_episodes=MAX_EPISODES, episode_cap=SUCCESS_STEPS,
                      success_steps=SUCCESS_STEPS, seed=seed, stream=stream, first_run=first_run, jobs=jobs,
                      keep_state=True)
    flights = [greedy_flight(spec, rec.state, r) for r in range(runs)]
    base = {f.name: getattr(rec, f.name) for f in fields(ControlRecords) if f.name != "state"}
    return PitchRecords(**base, flights=np.stack([_as_array(f) for f in flights]),
                        flight_failed_at=np.array([f.failed_at for f in flights]))


def _batches(conditions: dict[str, EnsembleSpec]):
    return {label: partial(run_pitch, spec) for label, spec in conditions.items()}


STUDIES = {
    "pitch-algorithms": Study("pitch-algorithms", "SARSA(λ), Q(λ), R-learning at λ = 0.8 alone and as AMRLS (WMV) on "
                              "the CMAC; until 5,500 steps within the limits (θ within 1° from 10 s) or 300 episodes",
                              lambda: _batches(algorithm_conditions()), default_runs=RUNS),
    "pitch-lambda": Study("pitch-lambda", "AMRLS of λ = 0.1, 0.5, 0.8 for SARSA(λ) and Q(λ), with WMV and WBC, on the "
                          "CMAC; until 5,500 steps within the limits or 300 episodes",
                          lambda: _batches(lambda_conditions()), default_runs=RUNS),
}

# --------------------------------------------------------------------------- baselines without learning


def baseline_flights(seed: int = 0) -> dict[str, lqr.Rollout]:
    """Figure 5.16(a)–(c) and the LQR rows: no input; a +2° elevator step held; random elevator; LQR."""
    rng = np.random.default_rng([seed, condition_stream("pitch-baselines", "random control")])
    design = lqr.lqr_design(PARAMS)
    return {
        "no input, no control": lqr.rollout(PARAMS, lambda obs: 0.0, FLIGHT_SECONDS),
        "step input (δe = +6°), no control": lqr.rollout(PARAMS, lambda obs: 6 * pitch.GRAD, FLIGHT_SECONDS),
        "random control": lqr.rollout(PARAMS, lambda obs: pitch.elevator(PARAMS, int(rng.integers(pitch.N_ACTIONS))),
                                      FLIGHT_SECONDS),
        "LQR, 11 angles": lqr.rollout(PARAMS, lqr.lqr_controller(design, PARAMS, rounded=True), FLIGHT_SECONDS),
        "LQR, unsaturated": lqr.rollout(PARAMS, lqr.lqr_controller(design, PARAMS, rounded=False), FLIGHT_SECONDS),
    }


# --------------------------------------------------------------------------- summaries

EPISODES, SUCCESS, HOLDS = "episodes", "success", "greedy holds"
STEP_COLUMNS = {
    "overshoot": "overshoot, % (step_info)",
    "rise_time": "10–90 % rise time, s",
    "settling_time": "2 % settling time, s",
    "steady_state_error": "steady-state error, % of the step",
    "effort": "control effort ∫δe² dt, rad²·s",
}
# CTMS's published figures for its LQR design (Control Tutorials, "Aircraft Pitch"): the reference of the unsaturated LQR row.
CTMS = {"overshoot": 5.0, "rise_time": 0.7, "settling_time": 2.0}


def _learning_records(exp_id: str, label: str, rec: PitchRecords) -> list[Record]:
    runs = len(rec.run_index)
    episodes = np.where(rec.success, rec.episodes, MAX_EPISODES).astype(float)
    holds = np.isnan(rec.flight_failed_at).astype(float)
    return [Record(exp_id, label, EPISODES, f"episodes to the first success ({MAX_EPISODES} = none)",
                   *mean_std(episodes), runs),
            Record(exp_id, label, SUCCESS, "share of runs that succeeded", *mean_std(rec.success.astype(float)), runs),
            Record(exp_id, label, HOLDS, f"share of greedy flights that break no rule in {FLIGHT_SECONDS:g} s",
                   *mean_std(holds), runs)]


def _step_records(exp_id: str, label: str, flights: list[lqr.Rollout], paper: dict | None = None) -> list[Record]:
    """The step table's row of one controller: each metric over the flights that break no rule (``runs``: how many)."""
    metrics = [lqr.rollout_metrics(f, PARAMS) for f in flights if math.isnan(f.failed_at)]
    records = []
    for name, meaning in STEP_COLUMNS.items():
        values = np.array([getattr(m, name) for m in metrics])
        finite = values[np.isfinite(values)]
        mean, std = mean_std(finite) if finite.size else (math.nan, math.nan)
        records.append(Record(exp_id, label, name, meaning + " (over the greedy flights that hold)", mean, std,
                              int(finite.size), (paper or {}).get(name)))
    return records


def _condition_records(exp_id: str, label: str, rec: PitchRecords) -> list[Record]:
    return _learning_records(exp_id, label, rec) + _step_records(
        exp_id, label, [rec.rollout(k) for k in range(len(rec.run_index))])


def _lqr_records(exp_id: str) -> list[Record]:
    flights = baseline_flights()
    return (_step_records(exp_id, "LQR, 11 angles", [flights["LQR, 11 angles"]])
            + _step_records(exp_id, "LQR, unsaturated", [flights["LQR, unsaturated"]], CTMS))


def _baseline_records(exp_id: str) -> list[Record]:
    """Fig. 5.16(a)–(c): when each uncontrolled flight first breaks a rule of the task (NaN: never in 20 s)."""
    flights = baseline_flights()
    return [Record(exp_id, label, "fails at", "time of the first broken rule, s (limit or deadline)",
                   flights[label].failed_at, 0.0, 1)
            for label in ("no input, no control", "step input (δe = +6°), no control", "random control")]


def _table(exp_id: str, study: dict[str, PitchRecords], labels, baselines: bool = False) -> list[Record]:
    records = [r for label in labels for r in _condition_records(exp_id, label, study[label])]
    return (_baseline_records(exp_id) if baselines else []) + records + _lqr_records(exp_id)


def _summarize(study: str, labels, baselines: bool = False):
    def summarize(results, exp):
        return _table(exp.id, results[study], labels(results[study]), baselines)
    return summarize


# --------------------------------------------------------------------------- figures

ROWS = (("θ (deg)", 2), ("q (deg/s)", 1), ("α (deg)", 0), ("δe (deg)", 3))
BAND_LABEL = "θ within 1° (success, from the 10-s deadline)"
PANEL_ROWS = tuple(FlightRow(name, (-1, 1) if col == 2 else None, col == 3, BAND_LABEL if col == 2 else "")
                   for name, col in ROWS)


def _panel_flight(f: lqr.Rollout) -> Flight:
    return Flight(f.t, np.degrees(_as_array(f)[:, [col for _, col in ROWS]]), f.failed_at)


def _flight_panels(path: Path, columns: dict[str, list[lqr.Rollout]], title: str, reference: lqr.Rollout | None
                   ) -> Path:
    """θ, q, α, δ_e against time, one column per controller: every run thin, the first bold; LQR dashed."""
    return flight_panels(path, {label: [_panel_flight(f) for f in flights] for label, flights in columns.items()},
                         PANEL_ROWS, title, None if reference is None else _panel_flight(reference), "LQR, 11 angles")


def _learning_panels(path: Path, records: dict[str, PitchRecords], title: str) -> Path:
    """Left: share of runs that have succeeded by each episode; right: each run's episodes to success."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(10.0, 4.3), dpi=110)
    episodes = np.arange(1, MAX_EPISODES + 1)
    for i, (label, rec) in enumerate(records.items()):
        first = np.where(rec.success, rec.episodes, np.inf)
        left.plot(episodes, [(first <= e).mean() for e in episodes], label=label,
                  lw=1.8 if label.startswith("AMRLS") else 1.2, **curve_markers(i, len(records), log_x=True))
    left.set_xscale("log")
    readable_log_axis(left.xaxis)
    left.set_xlabel("episode")
    left.set_ylabel("share of runs succeeded")
    left.set_ylim(-0.02, 1.02)
    left.grid(alpha=0.3)
    left.legend(fontsize=8)
    labels = list(records)
    distribution_panel(right, {k: np.where(records[k].success, records[k].episodes, MAX_EPISODES) for k in labels},
                       log=True)
    right.axhline(MAX_EPISODES, color="0.4", ls=":", lw=1, label=f"{MAX_EPISODES}: no success (run stopped)")
    for i, k in enumerate(labels):
        right.annotate(f"{int((~records[k].success).sum())} failed", (i, MAX_EPISODES * 1.25), ha="center",
                       va="bottom", fontsize=7)
    right.set_ylabel(f"episodes to the first success ({MAX_EPISODES} = none)")
    right.set_ylim(top=MAX_EPISODES * 1.8)
    right.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2, frameon=False)
    n_runs = len(next(iter(records.values())).run_index)
    fig.suptitle(f"{title} ({n_runs} runs)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


TABLE_COLUMNS = (SUCCESS, EPISODES, HOLDS, *STEP_COLUMNS)


def write_step_table(path: Path, records: list[Record], columns=TABLE_COLUMNS, paper_label: str = "CTMS") -> Path:
    """The step-response table, one row per controller (learners, AMRLS, LQR): ``mean ± std (runs)`` per column.

    ``columns``: the record columns it shows, in order (``None``: every one, as
    first met); ``paper_label`` names the source of a record's ``paper`` value.
    """
    rows: dict[str, dict[str, Record]] = {}
    for rec in records:
        rows.setdefault(rec.row, {})[rec.column] = rec
    if columns is None:
        columns = list(dict.fromkeys(rec.column for rec in records))
    columns = [c for c in columns if any(c in cells for cells in rows.values())]

    def cell(rec: Record | None) -> str:
        if rec is None:
            return ""
        if not math.isfinite(rec.mean):
            return f"— ({rec.runs})"
        spread = f" ± {rec.std:.3g}" if rec.runs > 1 else ""
        paper = f" [{paper_label} {rec.paper:g}]" if rec.paper is not None else ""
        return f"{rec.mean:.3g}{spread} ({rec.runs}){paper}"

    lines = ["| controller | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    lines += [f"| {row} | " + " | ".join(cell(cells.get(c)) for c in columns) + " |" for row, cells in rows.items()]
    legend = [f"* {c}: {next(r.metric for cells in rows.values() for k, r in cells.items() if k == c)}"
              for c in columns]
    path.write_text("# Step-response table\n\nmean ± std (runs measured).\n\n" + "\n".join(lines) + "\n\n"
                    + "\n".join(legend) + "\n")
    return path


def _flights(rec: PitchRecords) -> list[lqr.Rollout]:
    return [rec.rollout(k) for k in range(len(rec.run_index))]


def _figures_5_16(results, out_dir: Path):
    base = baseline_flights()
    sarsa = results["pitch-algorithms"]["SARSA(λ)"]
    columns = {"(a) no input, no control": [base["no input, no control"]],
               "(b) step input δe = +6°, no control": [base["step input (δe = +6°), no control"]],
               "(c) random control": [base["random control"]],
               "(d) SARSA(λ), greedy after training": _flights(sarsa)}
    title = "Fig. 5.16: the pitch system under different control strategies (from θ0 = −11.46°)"
    write_step_table(out_dir / "step-response.md", _table("figure-5.16", results["pitch-algorithms"], ["SARSA(λ)"]))
    return [_flight_panels(out_dir / "figure-5.16.png", columns, title, None),
            _learning_panels(out_dir / "figure-5.16-learning.png", {"SARSA(λ)": sarsa}, "Fig. 5.16(d): learning")]


def _figures_5_17(results, out_dir: Path):
    study = results["pitch-algorithms"]
    reference = baseline_flights()["LQR, 11 angles"]
    title = "Fig. 5.17: greedy policies of SARSA(λ), Q(λ), R-learning and their AMRLS (WMV) after training"
    write_step_table(out_dir / "step-response.md", _table("figure-5.17", study, list(study)))
    return [_flight_panels(out_dir / "figure-5.17.png", {k: _flights(v) for k, v in study.items()}, title, reference),
            _learning_panels(out_dir / "figure-5.17-learning.png", study, "Fig. 5.17: learning")]


def _figures_5_18(results, out_dir: Path):
    study = results["pitch-lambda"]
    reference = baseline_flights()["LQR, 11 angles"]
    title = "Fig. 5.18: AMRLS of λ = 0.1, 0.5, 0.8 — (a) SARSA WMV (b) SARSA WBC (c) Q WMV (d) Q WBC"
    columns = {f"({'abcd'[i]}) {k}": _flights(v) for i, (k, v) in enumerate(study.items())}
    write_step_table(out_dir / "step-response.md", _table("figure-5.18", study, list(study)))
    return [_flight_panels(out_dir / "figure-5.18.png", columns, title, reference),
            _learning_panels(out_dir / "figure-5.18-learning.png", study, "Fig. 5.18: learning")]


# --------------------------------------------------------------------------- experiments

SETTINGS_NOTE = (
    "Task: §5.5.1 (amrls/envs/pitch.py) from the pitch disturbance θ0 = −0.2 rad; success = θ within 1° at the 10-s "
    "deadline and for the next 100 s (5,500 steps), failure = a limit left (q's ±0.5°/s as written) or θ outside 1° "
    "after the deadline; reward of §5.5.2's form on the pitch error. CMAC: 7 sections, m_n = 5, m = 2,048 (41 % of "
    f"the 2,560 conceptual cells share a physical one). α = {ALPHA} per weight, γ = {GAMMA}, λ = {LAMBDA} "
    f"(Fig. 5.17), R-learning β = {R_BETA}, accumulating traces, ε = 0.1·0.99^episode, accumulative weights; a run "
    f"stops at its first success or after {MAX_EPISODES} episodes. Chosen on pilot runs of single SARSA(λ) learners "
    "only. Step metrics: each run's greedy flight after training (20 s from the disturbance, the response to a "
    "0.2 rad step command), python-control's step_info (final value: mean of the last second), mean ± std over the "
    "flights that break no rule of the task in the 20 s ('runs' says how many; 'greedy holds' is their share). 'paper' in the LQR rows is the CTMS design's published figures "
    "(Control Tutorials for MATLAB & Simulink, \"Aircraft Pitch\"), not the dissertation, which prints no numbers for Figures 5.16–5.18."
)

LQR_NOTE = (
    "LQR (python-control, Q = 50·CᵀC, R = 1, N̄ = 7.0711) on the same Euler model: unsaturated, overshoot 5.67 %, "
    "rise 0.68 s, 2 % settling 2.02 s — CTMS's ≈ 5 %, ≈ 0.7 s, ≈ 2 s; rounded to the 11 elevator angles it "
    "holds +10° for the first 1.38 s and needs 1.28 s to rise and 2.94 s to settle (overshoot 3.8 %, "
    "steady-state error 0.6 %), with a third of the unsaturated design's effort."
)
WHY_5_16 = (
    "Measured against published (30 runs, seed 0; the dissertation prints curves, no numbers). (a) Without input "
    "the disturbance stays (static stability) and the flight misses the 10-s deadline; (b) a held +6° elevator "
    "step makes θ ramp without rest (the free integrator), through zero at 5 s to +18° at 20 s; (c) random elevator "
    "angles wander around the start and miss the deadline — all as Fig. 5.16 (a)–(c) describe. (d) SARSA(λ) learns "
    "in every run (28 ± 11 episodes to the first success) and 27 of 30 greedy flights then hold θ within 1°: "
    "rise 2.2 s, 2 % settling 11.4 s, overshoot 11 %, a steady offset of 3.1 % of the step (0.35°) and a limit "
    "cycle of the elevator between neighbouring angles — 'much better than (a), (b) and (c)', as the text says, "
    "but slower than the LQR baseline on the same 11 angles (rise 1.28 s, settling 2.94 s)."
)
WHY_5_17 = (
    "Measured against published (30 runs, seed 0). Matched: SARSA(λ) and Q(λ) bring θ back to the band but slowly "
    "(2 % settling 11.4 s and 14.2 s against the rounded LQR's 2.94 s); R-learning does not reach the equilibrium "
    "(no run succeeds in 300 episodes, no greedy flight holds). Not matched: the text's R-learning 'converges "
    "quickly' — ours never settles anywhere (it drifts or sits off zero until the deadline), under every α, β, λ "
    "piloted; and AMRLS (WMV of the three) is not the best: it learns about as fast as SARSA(λ) (32.9 ± 10.7 "
    "against 28.0 ± 11.5 episodes; Q(λ) 59 ± 88 with 3 failed runs), every run succeeds, 27 of 30 greedy flights "
    "hold (SARSA(λ) 27, Q(λ) 25), rise 2.0 s and settling 12.7 s (SARSA(λ) 2.2 s and 11.4 s), and its steady "
    "error is 3.3 % like every learner's, not 'approaching zero'. The offset is the CMAC's resolution: one quantum "
    "of the pitch error is 30°/35 = 0.86°, close to the 1° band, and the reward pays the same anywhere inside it. "
    + LQR_NOTE
)
WHY_5_18 = (
    "Measured against published (30 runs, seed 0). Matched: 'except Q(λ) with WBC, AMRLS gives satisfactory "
    "performances' — Q(λ) with WBC is the weakest of the four: the fewest successful runs (26 of 30), the fewest "
    "greedy flights that hold (21 of 30) and the slowest settling (14.5 s); SARSA(λ) with WBC is the best (every "
    "run, every greedy flight, 41.8 ± 30 episodes, settling 9.95 s), SARSA(λ) WMV (29 runs, 26 flights) and Q(λ) "
    "WMV (28 runs, 24 flights) in between. The difference is one of degree, not the dissertation's failure of one "
    "case: every condition learns in most runs and no greedy flight of any reaches the LQR's 2.9-s settling. "
    + LQR_NOTE
)

EXPERIMENTS = [
    Experiment("figure-5.16", "Pitch under no input, a step input, random control and SARSA(λ)", "§5.5.1, Figure 5.16",
               ("pitch-algorithms",), _summarize("pitch-algorithms", lambda study: ["SARSA(λ)"], baselines=True),
               _figures_5_16,
               notes=SETTINGS_NOTE, comparison=WHY_5_16),
    Experiment("figure-5.17", "Pitch: SARSA(λ), Q(λ), R-learning and their AMRLS (WMV), against LQR",
               "§5.5.1, Figure 5.17", ("pitch-algorithms",), _summarize("pitch-algorithms", list), _figures_5_17,
               notes=SETTINGS_NOTE, comparison=WHY_5_17),
    Experiment("figure-5.18", "Pitch: AMRLS of λ = 0.1, 0.5, 0.8 with WMV and WBC, for SARSA(λ) and Q(λ)",
               "§5.5.1, Figure 5.18", ("pitch-lambda",), _summarize("pitch-lambda", list), _figures_5_18,
               notes=SETTINGS_NOTE, comparison=WHY_5_18),
]
