"""§4.2.2, §4.4.2 and §5.5.2 on the 747 altitude task: the GARL controller (Fig. 4.8), HGATDRL (Fig. 4.10),
AMRLS of three HGATDRL learners (Fig. 5.20) and the same controller on the changed A (Fig. 5.22).

The task is :mod:`amrls.envs.altitude` (Eq. 5.7, Euler at τ = 0.02 s, the 15
elevator angles of Eq. 5.8, the limits with q and θ in deg(/s), the reward of
the listing after Eq. 5.9; an episode starts 100 ft above the assigned
altitude). Every run of study ``altitude-hgatdrl`` is one HGATDRL pipeline
(:mod:`amrls.evolution.hybrid`):

1. **GARL** (§4.1, §4.2.2): EBP policies of :data:`N_EXEMPLARS` exemplars drawn in
   the limits, population :data:`POPULATION`, :data:`CHILDREN` children a family,
   :data:`GENERATIONS` generations; fitness Eq. (4.1), ``Σ REWARD·(1 − |h/h_limit|)``
   with REWARD = 1 and h_limit = 300 ft over an episode of up to
   :data:`GARL_STEPS` steps, the mean over :data:`GARL_STARTS` start altitudes
   uniform in ±100 ft (the random start of §4.1.5's evaluation), drawn once per run.
2. **Cloning** (§4.3): the best policy's exemplars and its rollouts from those
   starts into a table over Table 5.16's 15,552 sections
   (:func:`amrls.evolution.cloning.clone_policy`, value 1 for the cloned action).
3. **On-line TD** (§4.4): SARSA(λ) from the cloned table for :data:`EPISODES`
   episodes from the nominal start (+100 ft), each until failure or the task's
   success length (5,000 steps): alone at λ = 0.8, 0.5, 0.3, and AMRLS of the
   three (WMV, the pitch section's rule for aggregation of λ; §5.5.2 does not
   name the rule). Run ``r`` of every condition starts from the same GARL policy
   (a shared GARL stream), so the conditions differ only in what the TD phase does.

After training, each run's controllers fly :data:`FLIGHT_SECONDS` s from +100 ft:
the GARL policy (Fig. 4.8) and each condition's greedy policy (ε = 0), on the
nominal model and, for Fig. 5.22, on the changed A of §5.5.2. The flights
ignore the task's 40-s deadline (so that a slow controller is still drawn and
measured) but stop at a limit; a flight "holds" when it breaks no rule of the
task (limits, |h| < 10 ft from 40 s). The step-response table measures each
flight as the response to a −100 ft altitude step (overshoot, 10–90 % rise, 2 %
settling, steady-state error, damping ratio from the overshoot).

Settings the text leaves open, ours: α = 0.1 (one active feature), γ = 0.99,
replacing traces, ε-greedy with ε = 0.05·0.95^episode, accumulative weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import partial
from pathlib import Path

import numpy as np

from amrls.ensemble import AMRLSAgent, EnsembleSpec
from amrls.envs import altitude
from amrls.envs.protocol import get_task, step_once
from amrls.evolution.cloning import clone_policy, initial_state
from amrls.evolution.evaluate import error_reward, return_fitness
from amrls.evolution.garl import GARLConfig, TaskLandscape
from amrls.evolution.hybrid import HybridRecords, evolve, hgatdrl
from amrls.evolution.policies import policy_action
from amrls.experiments import plotting as _plotting  # noqa: F401  (selects the Agg backend)
from amrls.experiments.base import Experiment, Record, Study, condition_stream, mean_std
from amrls.exploration import ExplorationSpec
from amrls.learners import LearnerSpec
from amrls.weights import WeightSpec

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

STUDY = "altitude-hgatdrl"
RUNS = 10
POPULATION = 20
CHILDREN = 2
GENERATIONS = 30
N_EXEMPLARS = 100
GARL_STARTS = 4
GARL_STEPS = 3000
"""60 s: the 40-s deadline and 20 s of holding."""
REWARD = 1.0
"""Eq. (4.1)'s REWARD."""
EPISODES = 50
CLONE_VALUE = 1.0
"""What a cloned pair gives its action (§4.3's "initial value"; module docstring)."""
ALPHA, GAMMA = 0.1, 0.99
LAMBDAS = (0.8, 0.5, 0.3)
TRACES = "replacing"
EXPLORATION = ExplorationSpec("epsilon_greedy", start=0.05, end=0.0, rate=0.95, schedule="exponential")
WEIGHTS = WeightSpec("accumulative")
FLIGHT_SECONDS = 100.0
NOMINAL = altitude.altitude_params("nominal")
CHANGED = altitude.altitude_params("changed")
SUCCESS_STEPS = altitude.success_steps(NOMINAL)
FEATURES = altitude.default_features()
LIMITS = altitude.state_limits(NOMINAL)
H = 4
"""Index of h in the observation and the state."""


def garl_config() -> GARLConfig:
    return GARLConfig(population=POPULATION, children=CHILDREN, generations=GENERATIONS, n_exemplars=N_EXEMPLARS,
                      n_starts=GARL_STARTS, max_steps=GARL_STEPS)


def landscape(jobs: int | None = None) -> TaskLandscape:
    """GARL's landscape: start altitudes uniform in ±100 ft, exemplars in the limits, fitness Eq. (4.1)."""
    task = get_task(altitude.NAME).make(dict(zip(get_task(altitude.NAME).parameter_names, NOMINAL)),
                                        random_start=1.0)
    return TaskLandscape(task, exemplar_ranges=(-LIMITS, LIMITS), fitness=return_fitness,
                         fit_params=np.array([REWARD, LIMITS[H], float(H)]), step_value=error_reward, jobs=jobs)


def _task(params):
    info = get_task(altitude.NAME)
    return info.make(dict(zip(info.parameter_names, params)))


def learner(lam: float) -> LearnerSpec:
    return LearnerSpec("sarsa_lambda", alpha=ALPHA, gamma=GAMMA, lam=lam, traces=TRACES)


def conditions() -> dict[str, EnsembleSpec]:
    """SARSA(λ) alone at each λ (the first is Fig. 4.10's HGATDRL) and AMRLS (WMV) of the three (Fig. 5.20)."""
    out = {f"HGATDRL SARSA(λ={lam})": EnsembleSpec((learner(lam),), exploration=EXPLORATION, weights=WEIGHTS)
           for lam in LAMBDAS}
    out["AMRLS of HGATDRL (λ = 0.8, 0.5, 0.3)"] = EnsembleSpec(tuple(learner(lam) for lam in LAMBDAS), rule="wmv",
                                                              exploration=EXPLORATION, weights=WEIGHTS)
    return out


SINGLE, AMRLS = "HGATDRL SARSA(λ=0.8)", "AMRLS of HGATDRL (λ = 0.8, 0.5, 0.3)"

# --------------------------------------------------------------------------- flights

_SEARCHES: dict = {}
"""GARL results of this process by (seed, run, settings): the conditions of a study share run r's search."""


def _search(seed: int, run: int, jobs):
    key = (seed, run, garl_config(), NOMINAL.tobytes())
    if key not in _SEARCHES:
        _SEARCHES[key] = evolve(landscape(jobs), garl_config(), seed=seed, stream=condition_stream(STUDY, "GARL"),
                                run=run)
    return _SEARCHES[key]


def fly(params, controller, seconds: float | None = None) -> tuple[np.ndarray, float]:
    """A flight from the nominal start under ``controller(obs) -> action``, the task's deadline lifted.

    Returns ``(flight (n + 1, 6): u, w, q, θ, h, δ_e every τ — the last δ_e repeats —, failed_at)``,
    ``failed_at`` the time the task's rules are first broken (a limit, or |h| ≥ 10 ft from 40 s; NaN: never).
    The flight stops at a limit.
    """
    task = _task(params).with_params(reach_time=1e9)
    n = int(round((FLIGHT_SECONDS if seconds is None else seconds) / params[altitude.P_TAU]))
    states = np.full((n + 1, altitude.STATE_SIZE), np.nan)
    deltas = np.full(n + 1, np.nan)
    obs = np.zeros(altitude.OBS_SIZE)
    states[0] = 0.0
    states[0, H] = params[altitude.P_H0]
    obs[:] = states[0, :altitude.OBS_SIZE]
    for k in range(n):
        a = int(controller(obs))
        deltas[k] = params[altitude.P_ELEVATOR + a]
        _, terminated = step_once(task, states[k], a, states[k + 1], obs)
        if terminated:
            break
    last = int(np.flatnonzero(np.isfinite(states[:, 0]))[-1])
    deltas[last] = deltas[last - 1] if last > 0 else 0.0
    flight = np.column_stack([states[:, :altitude.N_STATE], deltas])
    return flight, failed_at(flight, params)


def failed_at(flight: np.ndarray, params) -> float:
    """When a flight first breaks a rule of the task (NaN: never; a flight cut short at a limit fails there)."""
    tau = params[altitude.P_TAU]
    valid = np.isfinite(flight[:, 0])
    t = np.arange(flight.shape[0]) * tau
    out = (np.abs(flight[:, :altitude.N_STATE]) > LIMITS).any(axis=1) | ~valid
    late = (t >= params[altitude.P_REACH_TIME] - 1e-9) & (np.abs(flight[:, H]) >= params[altitude.P_BAND])
    bad = np.flatnonzero(out | (late & valid))
    return float(t[bad[0]]) if bad.size else math.nan


def garl_controller(genome, scale):
    work = np.zeros(max(genome.size // (altitude.OBS_SIZE + 1), 1))
    genome = np.ascontiguousarray(genome)
    return lambda obs: policy_action(0, genome, np.ascontiguousarray(obs), scale, altitude.N_ACTIONS, work)


def greedy_controller(spec: EnsembleSpec, state, run: int):
    """Run ``run``'s greedy policy (its learned W, ρ, weights; its own stream for ties) as ``obs -> action``."""
    agent = AMRLSAgent(spec, n_actions=altitude.N_ACTIONS, feature_map=FEATURES)
    for name in ("W", "rho", "weights", "weight_memory", "rng"):
        getattr(agent.state, name)[0] = getattr(state, name)[run]
    return agent.greedy_action


@dataclass
class AltitudeHybridRecords(HybridRecords):
    """:class:`HybridRecords` plus each run's flights (``(runs, n + 1, 6)``, :func:`fly`) and their failure times:
    the frozen GARL policy's, the cloned table's greedy policy before any TD update, the learned greedy policy's
    on the nominal model and on the changed A."""

    garl_flights: np.ndarray | None = None
    garl_failed_at: np.ndarray | None = None
    cloned_flights: np.ndarray | None = None
    cloned_failed_at: np.ndarray | None = None
    flights: np.ndarray | None = None
    flight_failed_at: np.ndarray | None = None
    changed_flights: np.ndarray | None = None
    changed_failed_at: np.ndarray | None = None


def run_hybrid(spec: EnsembleSpec, *, runs: int, seed: int, stream: int, first_run: int, jobs: int | None
               ) -> AltitudeHybridRecords:
    """A batch of HGATDRL runs (module docstring), then every run's flights."""
    land = landscape(jobs)
    rec = hgatdrl(spec, land, FEATURES, garl_config=garl_config(), runs=runs, max_episodes=EPISODES,
                  episode_cap=SUCCESS_STEPS, success_steps=0, task=_task(NOMINAL), seed=seed, stream=stream,
                  first_run=first_run, evolved=lambda r: _search(seed, r, jobs), clone_value=CLONE_VALUE, jobs=jobs,
                  keep_state=True)
    scale = land.scale
    garl = [fly(NOMINAL, garl_controller(rec.garl_genomes[k], scale)) for k in range(runs)]
    cloned = []
    for k in range(runs):  # the cloned table again (a few compiled rollouts), flown before any TD update
        search = _search(seed, first_run + k, jobs)
        table = clone_policy(land.task, search.best, FEATURES, starts=search.starts, max_steps=GARL_STEPS,
                             scale=scale, value=CLONE_VALUE).W
        cloned.append(fly(NOMINAL, greedy_controller(spec, initial_state(spec, table, runs=1,
                                                                         n_actions=altitude.N_ACTIONS), 0)))
    nominal = [fly(NOMINAL, greedy_controller(spec, rec.state, k)) for k in range(runs)]
    changed = [fly(CHANGED, greedy_controller(spec, rec.state, k)) for k in range(runs)]
    base = {f.name: getattr(rec, f.name) for f in fields(HybridRecords)}
    base["state"] = None
    return AltitudeHybridRecords(
        **base,
        garl_flights=np.stack([f for f, _ in garl]), garl_failed_at=np.array([t for _, t in garl]),
        cloned_flights=np.stack([f for f, _ in cloned]), cloned_failed_at=np.array([t for _, t in cloned]),
        flights=np.stack([f for f, _ in nominal]), flight_failed_at=np.array([t for _, t in nominal]),
        changed_flights=np.stack([f for f, _ in changed]), changed_failed_at=np.array([t for _, t in changed]))


STUDIES = {
    STUDY: Study(STUDY, f"HGATDRL on the 747 altitude task: GARL (EBP, Eq. 4.1) → cloning into Table 5.16's "
                 f"sections → SARSA(λ) for {EPISODES} episodes, λ = 0.8, 0.5, 0.3 alone and as AMRLS (WMV)",
                 lambda: {label: partial(run_hybrid, spec) for label, spec in conditions().items()},
                 default_runs=RUNS),
}

# --------------------------------------------------------------------------- step responses and summaries

STEP_COLUMNS = {
    "overshoot": "overshoot, % of the 100-ft step",
    "rise_time": "10–90 % rise time, s",
    "settling_time": "2 % settling time, s",
    "steady_state_error": "steady-state error, % of the step",
    "damping_ratio": "damping ratio from the overshoot (the text asks for about 0.5)",
}


def step_row(flight: np.ndarray, params=NOMINAL) -> dict[str, float]:
    """A flight from +h0 as the response ``y = h0 − h`` to an h0 step (:func:`amrls.envs.pitch_lqr.step_metrics`:
    python-control's ``step_info``, final value the mean of the last second), with the damping ratio of a
    second-order system of the same overshoot, ``ζ = −ln(OS)/√(π² + ln² OS)`` (1 without overshoot)."""
    from amrls.envs.pitch_lqr import step_metrics

    valid = np.isfinite(flight[:, 0])
    tau = params[altitude.P_TAU]
    h0 = params[altitude.P_H0]
    t = np.arange(int(valid.sum())) * tau
    with np.errstate(invalid="ignore", divide="ignore"):  # step_info divides by a final value that may be 0
        m = step_metrics(t, h0 - flight[valid, H], h0, flight[valid, 5][:-1], tau)
    os = m.overshoot / 100.0
    zeta = 1.0 if os <= 0 else -math.log(os) / math.sqrt(math.pi ** 2 + math.log(os) ** 2)
    return {"overshoot": m.overshoot, "rise_time": m.rise_time, "settling_time": m.settling_time,
            "steady_state_error": m.steady_state_error, "damping_ratio": zeta}


def _step_records(exp_id: str, label: str, flights, failed) -> list[Record]:
    """The step table's row of one controller: each metric over the flights that hold (``runs``: how many)."""
    rows = [step_row(f) for f, t in zip(flights, failed) if math.isnan(t)]
    out = [Record(exp_id, label, "holds", "share of flights that break no rule of the task in 100 s",
                  *mean_std(np.isnan(np.asarray(failed)).astype(float)), len(failed))]
    for name, meaning in STEP_COLUMNS.items():
        values = np.array([r[name] for r in rows])
        finite = values[np.isfinite(values)]
        mean, std = mean_std(finite) if finite.size else (math.nan, math.nan)
        out.append(Record(exp_id, label, name, meaning + " (over the flights that hold)", mean, std, int(finite.size)))
    return out


def _learning_records(exp_id: str, label: str, rec: AltitudeHybridRecords) -> list[Record]:
    success = rec.steps >= SUCCESS_STEPS
    return [Record(exp_id, label, "garl fitness", "Eq. (4.1) fitness of the frozen GARL policy (mean of its starts)",
                   *mean_std(rec.garl_fitness), len(rec.run_index)),
            Record(exp_id, label, "first episode", "the first on-line episode succeeded (5,000 steps)",
                   *mean_std(success[:, 0].astype(float)), len(rec.run_index)),
            Record(exp_id, label, "episodes succeeded", f"share of the {EPISODES} on-line episodes that succeeded",
                   *mean_std(success.mean(axis=1)), len(rec.run_index))]


def _garl_records(exp_id: str, rec: AltitudeHybridRecords, cloned: bool = False) -> list[Record]:
    out = _step_records(exp_id, "GARL (EBP), frozen", rec.garl_flights, rec.garl_failed_at)
    if cloned:
        out += _step_records(exp_id, "cloned table, before TD", rec.cloned_flights, rec.cloned_failed_at)
    return out


def _learned_records(exp_id: str, study: dict, labels, changed: bool = False) -> list[Record]:
    out = []
    for label in labels:
        rec = study[label]
        flights, failed = (rec.changed_flights, rec.changed_failed_at) if changed else (rec.flights,
                                                                                          rec.flight_failed_at)
        out += _learning_records(exp_id, label, rec) + _step_records(
            exp_id, label + (", changed A" if changed else ""), flights, failed)
    return out


def _summary(kind: str):
    def summarize(results, exp):
        study = results[STUDY]
        if kind == "4.8":
            return _garl_records(exp.id, study[SINGLE])
        if kind == "4.10":
            return _garl_records(exp.id, study[SINGLE], cloned=True) + _learned_records(exp.id, study, [SINGLE])
        if kind == "5.20":
            return _learned_records(exp.id, study, list(study))
        return _learned_records(exp.id, study, list(study), changed=True)
    return summarize


# --------------------------------------------------------------------------- figures

ROWS = (("h (ft)", H, 1.0), ("θ (deg)", 3, 180 / math.pi), ("q (deg/s)", 2, 180 / math.pi),
        ("δe (deg)", 5, 180 / math.pi))


def flight_panels(path: Path, columns: dict[str, np.ndarray], title: str) -> Path:
    """h, θ, q, δ_e against time, one column per controller: every run thin, run 1 bold; the ±10-ft band."""
    from amrls.experiments.plotting import save_figure

    fig, axes = plt.subplots(len(ROWS), len(columns), figsize=(3.4 * len(columns), 8.0), sharex=True, squeeze=False)
    for j, (label, flights) in enumerate(columns.items()):
        t = np.arange(flights.shape[1]) * NOMINAL[altitude.P_TAU]
        for i, (name, col, unit) in enumerate(ROWS):
            ax = axes[i, j]
            for k in range(flights.shape[0] - 1, -1, -1):
                ax.plot(t, flights[k, :, col] * unit, lw=1.4 if k == 0 else 0.5,
                        color="tab:blue" if k == 0 else "0.6", zorder=3 if k == 0 else 2,
                        drawstyle="steps-post" if col == 5 else "default")
            if col == H:
                ax.axhspan(-10, 10, color="tab:green", alpha=0.12, lw=0)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel(name, fontsize=9)
            if i == 0:
                ax.set_title(f"{label} ({flights.shape[0]} runs)", fontsize=9)
        axes[-1, j].set_xlabel("t (s)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def step_table(path: Path, records: list[Record]) -> Path:
    """The step-response table of an experiment as markdown, one row per controller."""
    rows: dict[str, dict[str, Record]] = {}
    for rec in records:
        if rec.column in STEP_COLUMNS or rec.column == "holds":
            rows.setdefault(rec.row, {})[rec.column] = rec
    columns = ["holds", *STEP_COLUMNS]

    def cell(rec):
        if rec is None or not math.isfinite(rec.mean):
            return "—" if rec is None else f"— ({rec.runs})"
        return f"{rec.mean:.3g} ± {rec.std:.2g} ({rec.runs})"

    lines = ["| controller | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    lines += [f"| {row} | " + " | ".join(cell(cells.get(c)) for c in columns) + " |" for row, cells in rows.items()]
    path.write_text("# Step-response table\n\nmean ± std (flights measured), from h = +100 ft.\n\n"
                    + "\n".join(lines) + "\n\n" + "\n".join(f"* {c}: {m}" for c, m in STEP_COLUMNS.items()) + "\n")
    return path


def _figures(kind: str):
    def figures(results, out_dir: Path):
        study = results[STUDY]
        records = _summary(kind)(results, Experiment(f"figure-{kind}", "", "", (STUDY,), None))
        step_table(out_dir / "step-response.md", records)
        if kind == "4.8":
            cols = {"GARL (EBP), frozen": study[SINGLE].garl_flights}
            title = "Fig. 4.8: the altitude system under the EBP-based GARL controller (from h = +100 ft)"
        elif kind == "4.10":
            cols = {"GARL (EBP), frozen": study[SINGLE].garl_flights,
                    "cloned table, before TD": study[SINGLE].cloned_flights, SINGLE: study[SINGLE].flights}
            title = "Fig. 4.10: the altitude system under HGATDRL (GARL → cloning → SARSA(λ)), beside its GARL policy"
        elif kind == "5.20":
            cols = {label: rec.flights for label, rec in study.items()}
            title = "Fig. 5.20: AMRLS of three HGATDRL SARSA(λ) learners (λ = 0.8, 0.5, 0.3), and each alone"
        else:
            cols = {AMRLS + ", nominal A": study[AMRLS].flights, AMRLS + ", changed A": study[AMRLS].changed_flights}
            title = "Fig. 5.22: the AMRLS-of-HGATDRL controller on the changed A matrix of §5.5.2"
        return [flight_panels(out_dir / f"figure-{kind}.png", cols, title)]
    return figures


SETTINGS_NOTE = (
    f"Task: §5.5.2 (amrls/envs/altitude.py), from h = +100 ft; reward: the listing after Eq. 5.9. GARL: EBP, "
    f"N_g = {N_EXEMPLARS} exemplars in the limits, N_c = {POPULATION}, {CHILDREN} children a family, "
    f"{GENERATIONS} generations, fitness Eq. (4.1) with REWARD = {REWARD:g} and h_limit = 300 ft over up to "
    f"{GARL_STEPS} steps, mean of {GARL_STARTS} start altitudes uniform in ±100 ft. Cloning (§4.3): the frozen "
    "policy's exemplars and its rollouts from those starts into Table 5.16's 15,552 sections, value 1 for the "
    f"cloned action (share of the cell's pairs). On-line: SARSA(λ), α = {ALPHA}, γ = {GAMMA}, {TRACES} traces, "
    f"ε = 0.05·0.95^episode, {EPISODES} episodes from +100 ft (each until failure or 5,000 steps); AMRLS: WMV of "
    "λ = 0.8, 0.5, 0.3, accumulative weights. Run r of every condition starts from the same GARL policy. Flights: "
    f"{FLIGHT_SECONDS:g} s from +100 ft, greedy, the task's 40-s deadline lifted; 'holds' = no rule of the task broken."
)

EXPERIMENTS = [
    Experiment("figure-4.8", "Altitude: the EBP-based GARL controller", "§4.2.2, Figure 4.8", (STUDY,),
               _summary("4.8"), _figures("4.8"), notes=SETTINGS_NOTE),
    Experiment("figure-4.10", "Altitude: HGATDRL (GARL → experience cloning → SARSA(λ))", "§4.4.2, Figure 4.10",
               (STUDY,), _summary("4.10"), _figures("4.10"), notes=SETTINGS_NOTE),
    Experiment("figure-5.20", "Altitude: AMRLS of three HGATDRL learners (λ = 0.8, 0.5, 0.3)", "§5.5.2, Figure 5.20",
               (STUDY,), _summary("5.20"), _figures("5.20"), notes=SETTINGS_NOTE),
    Experiment("figure-5.22", "Altitude: the AMRLS-of-HGATDRL controller on the changed A", "§5.5.2, Figure 5.22",
               (STUDY,), _summary("5.22"), _figures("5.22"), notes=SETTINGS_NOTE),
]
