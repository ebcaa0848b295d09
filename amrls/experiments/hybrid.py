"""§4.2.2, §4.4.2 and §5.5.2 on the 747 altitude task: the GARL controller (Fig. 4.8), HGATDRL (Fig. 4.10),
AMRLS of three HGATDRL learners (Fig. 5.20) and the same controller on the changed A (Fig. 5.22).

The task is :mod:`amrls.envs.altitude` (Eq. 5.7, Euler at τ = 0.02 s, the 15
elevator angles of Eq. 5.8, the limits with q and θ in deg(/s), the reward of
the listing after Eq. 5.9; an episode starts 100 ft above the assigned
altitude). The learners fly one of two plants (:data:`PLANTS`, :func:`plant_params`): Eq. 5.7 itself
("bare"), or Eq. 5.7 with the pitch damper of the text's autopilot closed around it, A − B·k_in
("damped"; the learner's elevator angle is added to the damper's; this A is §5.5.2's changed A to its
printed digits). Every run of study ``altitude-hgatdrl`` is one HGATDRL pipeline
(:mod:`amrls.evolution.hybrid`):

1. **GARL** (§4.1, §4.2.2): EBP policies of :data:`N_EXEMPLARS` exemplars drawn in
   the limits, population :data:`POPULATION`, :data:`CHILDREN` children a family,
   :data:`GENERATIONS` generations on the bare plant, :data:`DAMPED_GENERATIONS` on the
   damped one; fitness Eq. (4.1), ``Σ REWARD·(1 − |h/h_limit|)``
   with REWARD = 1 and h_limit = 300 ft over an episode of up to
   :data:`GARL_STEPS` steps, the mean over the start altitudes :data:`START_ALTITUDES`
   (+100 ft, the flights' start, among them; ``None``: :data:`GARL_STARTS` uniform in
   ±100 ft, drawn once per run). These settings were chosen at seed 1 by the rule
   docs/hybrid.md writes down, and reported at seed 0.
2. **Cloning** (§4.3): the best policy's exemplars and its rollouts from those
   starts into a table over Table 5.16's 15,552 sections
   (:func:`amrls.evolution.cloning.clone_policy`, value 1 for the cloned action);
   and, the other reading of §4.3 (conditions labelled ``…, prototype cells``),
   into a table whose states are the exemplars and recorded states themselves
   (:func:`amrls.evolution.cloning.clone_prototypes`: nearest-prototype cells, the
   EBP's distance scaling, :data:`MAX_RECORDS` records spread along the rollouts
   plus those the condensing adds). :data:`READINGS` says which the study runs
   (the sections by default).
3. **On-line TD** (§4.4): SARSA(λ) from the cloned table for :data:`EPISODES`
   episodes from the nominal start (+100 ft), each until failure or the task's
   success length (5,000 steps): alone at λ = 0.8, 0.5, 0.3, and AMRLS of the
   three (WMV, the pitch section's rule for aggregation of λ; §5.5.2 does not
   name the rule). Run ``r`` of every condition starts from the same GARL policy
   (a shared GARL stream), so the conditions differ only in what the TD phase does;
   a prototype-cell condition also learns on its sections twin's random stream.

After training, each run's controllers fly :data:`FLIGHT_SECONDS` s from +100 ft
(:func:`amrls.envs.altitude_lqr.rollout`, as the altitude section flies its
learners and its classical controllers): the GARL policy (Fig. 4.8), the cloned
table's greedy policy before any TD update, each condition's greedy policy after
it (ε = 0), on the nominal model and, for Fig. 5.22, on the changed A of §5.5.2 (on the damped plant:
with the pitch damper closed around the changed A, as the text's autopilot flies it there).
A flight goes on past a broken rule; it "holds" when it breaks none (limits,
|h| < 10 ft from 40 s). The step-response table is the altitude section's
(:func:`amrls.experiments.altitude.step_rows`: overshoot, rise, 2 % settling,
steady-state error, damping ratio, effort, over the flights that hold), with its
classical controllers beside the learned ones: the text's autopilot (Franklin et al.), unsaturated and on the
15 angles, and our own LQR and LQI on the 15 angles.

Settings the text leaves open, ours: α = 0.1 (one active feature), γ = 0.99,
replacing traces, ε-greedy with ε = 0.1·0.95^episode, 100 episodes, accumulative weights (ε and the
episodes chosen at seed 1 among on-line variants, docs/hybrid.md; before: ε = 0.05·0.95^episode, 50).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import partial
from pathlib import Path

import numpy as np

from amrls.ensemble import EnsembleSpec
from amrls.envs import altitude
from amrls.envs import altitude_lqr as lqr
from amrls.envs.protocol import get_task
from amrls.evolution.cloning import MAX_RECORDS, initial_state
from amrls.evolution.evaluate import error_reward, return_fitness
from amrls.evolution.garl import GARLConfig, TaskLandscape
from amrls.evolution.hybrid import HybridRecords, evolve, hgatdrl
from amrls.evolution.policies import policy_action
from amrls.experiments.altitude import (AUTOPILOT, LQI_OURS, LQR_OURS, ROUNDED, TEXT_CLASSICAL, UNSATURATED,
                                        altitude_panels, classical_flights, flight_array, step_rows)
from amrls.experiments.base import Experiment, Record, Study, condition_stream, mean_std, trained_agent
from amrls.experiments.pitch import write_step_table
from amrls.exploration import ExplorationSpec
from amrls.learners import LearnerSpec
from amrls.weights import WeightSpec

STUDY = "altitude-hgatdrl"
RUNS = 10
POPULATION = 40
CHILDREN = 2
GENERATIONS = 100
"""GARL's generations on the bare plant."""
DAMPED_GENERATIONS = 30
"""GARL's generations on the damped plant (as many as hold there in 10 of 10 at seed 1: docs/hybrid.md)."""
N_EXEMPLARS = 100
START_ALTITUDES = (100.0, -100.0, 50.0, -50.0)
"""GARL's start altitudes, ft (the flights' +100 ft among them); ``None``: :data:`GARL_STARTS` uniform in ±100 ft
drawn once a run (the reading before)."""
GARL_STARTS = 4
GARL_STEPS = 3000
"""60 s: the 40-s deadline and 20 s of holding."""
READINGS = ("features",)
"""The readings of §4.3 the study clones into: ``"features"`` (Table 5.16's sections) and/or ``"prototypes"``
(prototype cells). The sections only by default: chosen at seed 1 (docs/hybrid.md), and both readings' sixteen
conditions take the four figure ids past 10 minutes."""
PLANTS = {"bare": "", "damped": ", damped plant"}
"""The plants the learners fly and their conditions' label suffix: Eq. 5.7 itself, and Eq. 5.7 with the text's
autopilot's pitch damper closed, A − B·k_in (:func:`plant_params`)."""
REWARD = 1.0
"""Eq. (4.1)'s REWARD."""
EPISODES = 100
CLONE_VALUE = 1.0
"""What a cloned pair gives its action (§4.3's "initial value"; module docstring)."""
ALPHA, GAMMA = 0.1, 0.99
LAMBDAS = (0.8, 0.5, 0.3)
TRACES = "replacing"
EXPLORATION = ExplorationSpec("epsilon_greedy", start=0.1, end=0.0, rate=0.95, schedule="exponential")
WEIGHTS = WeightSpec("accumulative")
FLIGHT_SECONDS = 100.0
NOMINAL = altitude.altitude_params("nominal")
CHANGED = altitude.altitude_params("changed")
SUCCESS_STEPS = altitude.success_steps(NOMINAL)
FEATURES = altitude.default_features()
LIMITS = altitude.state_limits(NOMINAL)
H = 4
"""Index of h in the observation and the state."""


def plant_params(plant: str = "bare", params=NOMINAL):
    """The parameters of ``params``'s model as the learners fly it: itself (``"bare"``), or (``"damped"``)
    with the text's autopilot's pitch damper δe = −k_in·x closed around it, A − B·k_in with k_in = [0, 0, −1.8,
    −6, 0] (:data:`amrls.envs.altitude_lqr.K_INNER`): the learner's elevator angle is added to the damper's.
    On Eq. 5.7 the damped A is §5.5.2's changed A to its printed digits (761.14 for 761, −4.412 for −4.41)."""
    if plant not in PLANTS:
        raise ValueError(f"unknown plant {plant!r}; choose one of {', '.join(PLANTS)}")
    if plant == "bare":
        return params
    A, B = altitude.system_matrices(params)
    damped = A - B @ lqr.K_INNER[None, :]
    info = get_task(altitude.NAME)
    return info.make(dict(zip(info.parameter_names, params)),
                     **{f"a{i + 1}{j + 1}": float(damped[i, j]) for i in range(altitude.N_STATE)
                        for j in range(altitude.N_STATE)}).params


def garl_starts() -> np.ndarray | None:
    """GARL's fixed start states (every state 0 but h, :data:`START_ALTITUDES`), or None for drawn ones."""
    if START_ALTITUDES is None:
        return None
    starts = np.zeros((len(START_ALTITUDES), altitude.STATE_SIZE))
    starts[:, H] = START_ALTITUDES
    return starts


def garl_config(plant: str = "bare") -> GARLConfig:
    generations = GENERATIONS if plant == "bare" else DAMPED_GENERATIONS
    return GARLConfig(population=POPULATION, children=CHILDREN, generations=generations, n_exemplars=N_EXEMPLARS,
                      n_starts=GARL_STARTS if START_ALTITUDES is None else len(START_ALTITUDES),
                      max_steps=GARL_STEPS)


def landscape(jobs: int | None = None, plant: str = "bare") -> TaskLandscape:
    """GARL's landscape on ``plant``: the start altitudes :data:`START_ALTITUDES` (or drawn uniform in ±100 ft),
    exemplars in the limits, fitness Eq. (4.1)."""
    params = plant_params(plant)
    task = get_task(altitude.NAME).make(dict(zip(get_task(altitude.NAME).parameter_names, params)),
                                        random_start=1.0)
    return TaskLandscape(task, exemplar_ranges=(-LIMITS, LIMITS), fitness=return_fitness,
                         fit_params=np.array([REWARD, LIMITS[H], float(H)]), step_value=error_reward, jobs=jobs,
                         starts=garl_starts())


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
PROTOTYPE_CELLS = ", prototype cells"
"""The label suffix of a condition cloned into prototype cells (module docstring, step 2)."""
SINGLE_P, AMRLS_P = SINGLE + PROTOTYPE_CELLS, AMRLS + PROTOTYPE_CELLS


def study_conditions() -> dict:
    """Every condition of the study, on each plant (:data:`PLANTS`, its label suffix last), in each reading of
    :data:`READINGS`: each of :func:`conditions` cloned into the sections, then each cloned into prototype cells
    (on its sections twin's stream, so the two readings share GARL policies and random streams)."""
    out = {}
    for plant, suffix in PLANTS.items():
        if "features" in READINGS:
            out.update({label + suffix: partial(run_hybrid, spec, plant=plant)
                        for label, spec in conditions().items()})
        if "prototypes" in READINGS:
            out.update({label + PROTOTYPE_CELLS + suffix: partial(run_hybrid, spec, clone_into="prototypes",
                                                                  stream_of=label + suffix, plant=plant)
                        for label, spec in conditions().items()})
    return out

# --------------------------------------------------------------------------- flights

_SEARCHES: dict = {}
"""GARL results of this process by (seed, run, settings): the conditions of a study share run r's search."""


def _search(seed: int, run: int, jobs, plant: str = "bare"):
    key = (seed, run, garl_config(plant), START_ALTITUDES, np.asarray(plant_params(plant)).tobytes())
    if key not in _SEARCHES:  # run r searches from the same initial population on either plant (one GARL stream)
        _SEARCHES[key] = evolve(landscape(jobs, plant), garl_config(plant), seed=seed,
                                stream=condition_stream(STUDY, "GARL"), run=run)
    return _SEARCHES[key]


def fly(params, policy, seconds: float | None = None) -> lqr.Rollout:
    """A flight from the task's start under ``policy(obs) -> action`` (:func:`amrls.envs.altitude_lqr.rollout`,
    the altitude section's flights: past a failure, which ``failed_at`` dates)."""
    return lqr.rollout(params, lambda obs: altitude.elevator(params, int(policy(obs))),
                       FLIGHT_SECONDS if seconds is None else seconds)


_GARL_FLIGHTS: dict = {}
"""GARL flights of this process by (genome, scale, plant, seconds): the conditions on one plant share them."""


def _garl_flight(params, genome, scale) -> lqr.Rollout:
    key = (genome.tobytes(), scale.tobytes(), np.asarray(params).tobytes(), FLIGHT_SECONDS)
    if key not in _GARL_FLIGHTS:
        _GARL_FLIGHTS[key] = fly(params, garl_controller(genome, scale))
    return _GARL_FLIGHTS[key]


def garl_controller(genome, scale):
    """A frozen EBP policy as ``obs -> action`` (the nearest exemplar's, as GARL evaluated it)."""
    work = np.zeros(max(genome.size // (altitude.OBS_SIZE + 1), 1))
    genome = np.ascontiguousarray(genome)
    return lambda obs: policy_action(0, genome, np.ascontiguousarray(obs), scale, altitude.N_ACTIONS, work)


def greedy_controller(spec: EnsembleSpec, state, run: int, features=None):
    """Run ``run``'s greedy policy (its learned W, ρ, weights; its own stream for ties) as ``obs -> action``,
    over ``features`` (default Table 5.16's sections)."""
    return trained_agent(spec, state, run, FEATURES if features is None else features, altitude.N_ACTIONS).greedy_action


@dataclass
class AltitudeHybridRecords(HybridRecords):
    """:class:`HybridRecords` plus each run's flights (``(runs, n + 1, 6)``: u, w, q, θ, h, δ_e, :func:`fly`,
    :func:`~amrls.experiments.altitude.flight_array`) and their failure times:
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

    def rollouts(self, which: str = "") -> list[lqr.Rollout]:
        """The flights ``which`` (``"garl"``, ``"cloned"``, ``""`` learned, ``"changed"``) as rollouts."""
        flights = getattr(self, f"{which}_flights" if which else "flights")
        failed = getattr(self, f"{which}_failed_at" if which else "flight_failed_at")
        t = np.arange(flights.shape[1]) * altitude.TAU
        return [lqr.Rollout(t, f[:, :altitude.N_STATE], f[:-1, altitude.N_STATE], float(x))
                for f, x in zip(flights, failed)]


def run_hybrid(spec: EnsembleSpec, *, runs: int, seed: int, stream: int, first_run: int, jobs: int | None,
               clone_into: str = "features", stream_of: str | None = None, plant: str = "bare"
               ) -> AltitudeHybridRecords:
    """A batch of HGATDRL runs (module docstring) on ``plant`` (:func:`plant_params`) cloned into the sections
    (``clone_into="features"``) or into prototype cells (``"prototypes"``), then every run's flights;
    ``stream_of``: learn on that condition's stream instead of the given one. On the damped plant the flight on
    the changed A closes the pitch damper around the changed A, as the text's autopilot does there."""
    land = landscape(jobs, plant)
    nominal_params, changed_params = plant_params(plant), plant_params(plant, CHANGED)
    prototypes = clone_into == "prototypes"
    stream = stream if stream_of is None else condition_stream(STUDY, stream_of)
    rec = hgatdrl(spec, land, None if prototypes else FEATURES, garl_config=garl_config(plant), runs=runs,
                  max_episodes=EPISODES, episode_cap=SUCCESS_STEPS, success_steps=0, task=_task(nominal_params),
                  seed=seed, stream=stream, first_run=first_run, evolved=lambda r: _search(seed, r, jobs, plant),
                  clone_value=CLONE_VALUE, jobs=jobs, keep_state=True, clone_into=clone_into,
                  max_records=MAX_RECORDS)
    scale = land.scale
    maps = [c.feature_map if prototypes else FEATURES for c in rec.cloned_tables]
    garl = [_garl_flight(nominal_params, rec.garl_genomes[k], scale) for k in range(runs)]
    cloned = [fly(nominal_params, greedy_controller(spec, initial_state(spec, c.W, runs=1,
                                                                        n_actions=altitude.N_ACTIONS),
                                                    0, fmap))  # flown before any TD update
              for c, fmap in zip(rec.cloned_tables, maps)]
    nominal = [fly(nominal_params, greedy_controller(spec, rec.state, k, maps[k])) for k in range(runs)]
    changed = [fly(changed_params, greedy_controller(spec, rec.state, k, maps[k])) for k in range(runs)]
    base = {f.name: getattr(rec, f.name) for f in fields(HybridRecords)}
    base["state"] = base["cloned_tables"] = None

    def pack(flights):
        return np.stack([flight_array(f) for f in flights]), np.array([f.failed_at for f in flights])

    (gf, gt), (cf, ct), (nf, nt), (xf, xt) = (pack(garl), pack(cloned), pack(nominal), pack(changed))
    return AltitudeHybridRecords(**base, garl_flights=gf, garl_failed_at=gt, cloned_flights=cf, cloned_failed_at=ct,
                                 flights=nf, flight_failed_at=nt, changed_flights=xf, changed_failed_at=xt)


STUDIES = {
    STUDY: Study(STUDY, f"HGATDRL on the 747 altitude task: GARL (EBP, Eq. 4.1) → cloning into Table 5.16's "
                 f"sections, or into prototype cells (the exemplars' and recorded states) → SARSA(λ) for "
                 f"{EPISODES} episodes, λ = 0.8, 0.5, 0.3 alone and as AMRLS (WMV)",
                 study_conditions, default_runs=RUNS),
}

# --------------------------------------------------------------------------- step responses and summaries

def _learning_records(exp_id: str, label: str, rec: AltitudeHybridRecords) -> list[Record]:
    success = rec.steps >= SUCCESS_STEPS
    return [Record(exp_id, label, "garl fitness", "Eq. (4.1) fitness of the frozen GARL policy (mean of its starts)",
                   *mean_std(rec.garl_fitness), len(rec.run_index)),
            Record(exp_id, label, "first episode", "the first on-line episode succeeded (5,000 steps)",
                   *mean_std(success[:, 0].astype(float)), len(rec.run_index)),
            Record(exp_id, label, "episodes succeeded", f"share of the {EPISODES} on-line episodes that succeeded",
                   *mean_std(success.mean(axis=1)), len(rec.run_index))]


GARL_ROW, CLONED_ROW = "GARL (EBP), frozen", "cloned table, before TD"
CLONED_P_ROW = CLONED_ROW + PROTOTYPE_CELLS
CLASSICAL = (AUTOPILOT + UNSATURATED, TEXT_CLASSICAL, LQR_OURS + ROUNDED, LQI_OURS + ROUNDED)
"""The altitude section's classical controllers set beside the learned ones (:func:`classical_flights`): the text's
autopilot, then our own designs."""
BETTER_OVERSHOOT, BETTER_SETTLING = 1.0, 1.0
"""How much lower an overshoot (percentage points) or shorter a 2 % settling time (s) improves on a flight."""


def _metrics(flight: lqr.Rollout, params):
    return lqr.rollout_metrics(flight, params) if math.isnan(flight.failed_at) else None


def improves(learned: lqr.Rollout, start: lqr.Rollout, params=NOMINAL) -> bool:
    """Whether ``learned`` improves on ``start`` (its run's GARL flight): it holds, and ``start`` does not, or its
    overshoot is :data:`BETTER_OVERSHOOT` points lower, or its 2 % settling time to the target (never: ∞)
    :data:`BETTER_SETTLING` s shorter."""
    new = _metrics(learned, params)
    if new is None:
        return False
    old = _metrics(start, params)
    if old is None:
        return True

    settles_sooner = math.isfinite(new.settling_time) and not (
        math.isfinite(old.settling_time) and new.settling_time > old.settling_time - BETTER_SETTLING)
    return new.overshoot <= old.overshoot - BETTER_OVERSHOOT or settles_sooner


def median_error(flights: list[lqr.Rollout], params=NOMINAL) -> float:
    """The median steady-state error (% of the step) of ``flights``, a flight that does not hold counting ∞
    (so NaN, "none", when half or more do not hold)."""
    errors = [m.steady_state_error if m is not None else math.inf for m in (_metrics(f, params) for f in flights)]
    value = float(np.median(errors)) if errors else math.nan
    return value if math.isfinite(value) else math.nan


def _garl_records(exp_id: str, study: dict, suffix: str, params, cloned: bool = False) -> list[Record]:
    """GARL's flights on the plant of ``suffix`` (and the cloned tables' of each reading in ``study``)."""
    sections, prototypes = study.get(SINGLE + suffix), study.get(SINGLE_P + suffix)
    out = step_rows(exp_id, GARL_ROW + suffix, (sections or prototypes).rollouts("garl"), params)
    if cloned and sections is not None:
        out += step_rows(exp_id, CLONED_ROW + suffix, sections.rollouts("cloned"), params)
    if cloned and prototypes is not None:
        out += step_rows(exp_id, CLONED_P_ROW + suffix, prototypes.rollouts("cloned"), params)
    return out


def _suffix(label: str) -> tuple[str, str]:
    """A condition label's plant and that plant's label suffix."""
    return next(((plant, suffix) for plant, suffix in PLANTS.items() if suffix and label.endswith(suffix)),
                ("bare", ""))


def _learned_records(exp_id: str, study: dict, labels, changed: bool = False) -> list[Record]:
    out = []
    for label in labels:
        rec = study[label]
        plant, _ = _suffix(label)
        out += _learning_records(exp_id, label, rec)
        if changed:
            out += step_rows(exp_id, label + ", changed A", rec.rollouts("changed"), plant_params(plant, CHANGED))
            continue
        params = plant_params(plant)
        out += step_rows(exp_id, label, rec.rollouts(), params)
        garl = rec.rollouts("garl")
        better = [float(improves(f, g, params)) for f, g in zip(rec.rollouts(), garl)]
        out.append(Record(exp_id, label, "improves", "share of runs whose flight improves on the run's own GARL "
                          f"flight (holds, and GARL's does not, or overshoot ≥ {BETTER_OVERSHOOT:g} point lower, "
                          f"or 2 % settling ≥ {BETTER_SETTLING:g} s sooner)", *mean_std(better), len(better)))
        out.append(Record(exp_id, label, "median error", "median steady-state error, % of the step, of all the "
                          "flights (a flight that does not hold counts ∞; NaN: half or more do not hold)",
                          median_error(rec.rollouts(), params), math.nan, len(better)))
    return out


def _classical_records(exp_id: str, params=None) -> list[Record]:
    params = NOMINAL if params is None else params
    flights = classical_flights(params)
    suffix = ", changed A" if params is CHANGED else ""
    return [r for name in CLASSICAL for r in step_rows(exp_id, name + suffix, [flights[name]], params)]


def _plants(study: dict):
    """The plants of ``study`` and their label suffix, in :data:`PLANTS`' order."""
    return [(plant, suffix) for plant, suffix in PLANTS.items()
            if SINGLE + suffix in study or SINGLE_P + suffix in study]


def _summary(kind: str):
    def summarize(results, exp):
        study = results[STUDY]
        rows = []
        if kind in ("4.8", "4.10"):
            for plant, suffix in _plants(study):
                rows += _garl_records(exp.id, study, suffix, plant_params(plant), cloned=kind == "4.10")
                if kind == "4.10":
                    rows += _learned_records(exp.id, study, [label for label in (SINGLE + suffix, SINGLE_P + suffix)
                                                             if label in study])
        elif kind == "5.20":
            rows = _learned_records(exp.id, study, list(study))
        else:
            return _learned_records(exp.id, study, list(study), changed=True) + _classical_records(exp.id, CHANGED)
        return rows + _classical_records(exp.id)
    return summarize


# --------------------------------------------------------------------------- figures


def _figures(kind: str):
    def figures(results, out_dir: Path):
        study = results[STUDY]
        records = _summary(kind)(results, Experiment(f"figure-{kind}", "", "", (STUDY,), None))
        write_step_table(out_dir / "step-response.md", records, None, "goal")
        params = CHANGED if kind == "5.22" else NOMINAL
        reference = classical_flights(params)[TEXT_CLASSICAL]
        plants = [suffix for _, suffix in _plants(study)]
        if kind == "4.8":
            cols = {GARL_ROW + s: (study.get(SINGLE + s) or study[SINGLE_P + s]).rollouts("garl") for s in plants}
            title = "Fig. 4.8: the altitude system under the EBP-based GARL controller (from h = +100 ft)"
        elif kind == "4.10":
            cols = {}
            for s in plants:
                cols[GARL_ROW + s] = (study.get(SINGLE + s) or study[SINGLE_P + s]).rollouts("garl")
                cols.update({label: study[label].rollouts() for label in (SINGLE + s, SINGLE_P + s) if label in study})
            title = "Fig. 4.10: the altitude system under HGATDRL (GARL → cloning → SARSA(λ)), beside its GARL policy"
        elif kind == "5.20":
            cols = {label: study[label].rollouts() for s in plants for label in (AMRLS + s, AMRLS_P + s)
                    if label in study}
            title = "Fig. 5.20: AMRLS of three HGATDRL SARSA(λ) learners (λ = 0.8, 0.5, 0.3)"
        else:
            cols = {f"{label}, {which} A": study[label].rollouts(key) for s in plants
                    for label in (AMRLS + s, AMRLS_P + s) if label in study
                    for which, key in (("nominal", ""), ("changed", "changed"))}
            title = "Fig. 5.22: the AMRLS-of-HGATDRL controller on the changed A matrix of §5.5.2"
        return [altitude_panels(out_dir / f"figure-{kind}.png", cols, title, reference, TEXT_CLASSICAL)]
    return figures


SETTINGS_NOTE = (
    f"Task: §5.5.2 (amrls/envs/altitude.py), from h = +100 ft; reward: the listing after Eq. 5.9. GARL: EBP, "
    f"N_g = {N_EXEMPLARS} exemplars in the limits, N_c = {POPULATION}, {CHILDREN} children a family, "
    f"{GENERATIONS} generations on the bare plant (Eq. 5.7), {DAMPED_GENERATIONS} on the damped plant (Eq. 5.7 "
    "with the text's autopilot's pitch damper closed, A − B·k_in, k_in = [0, 0, −1.8, −6, 0]; conditions "
    f"labelled ', damped plant'), fitness Eq. (4.1) with REWARD = {REWARD:g} and h_limit = 300 ft over up to "
    f"{GARL_STEPS} steps, mean of "
    + (f"{GARL_STARTS} start altitudes uniform in ±100 ft" if START_ALTITUDES is None else
       f"the start altitudes {', '.join(f'{h:+g}' for h in START_ALTITUDES)} ft")
    + " (chosen at seed 1, docs/hybrid.md). Cloning (§4.3): the frozen "
    "policy's exemplars and its rollouts from those starts into Table 5.16's 15,552 sections, value 1 for the "
    "cloned action (share of the cell's pairs); or ('prototype cells') into cells that are the exemplars and "
    f"{MAX_RECORDS} recorded states spread along the rollouts plus the recorded states where the table's action "
    "would differ from the policy's (nearest prototype, the EBP's distance scaling), value 1 for each prototype's "
    f"action. On-line: SARSA(λ), α = {ALPHA}, γ = {GAMMA}, {TRACES} traces, "
    f"ε = {EXPLORATION.start:g}·{EXPLORATION.rate:g}^episode, {EPISODES} episodes from +100 ft (each until failure "
    "or 5,000 steps); AMRLS: WMV of "
    "λ = 0.8, 0.5, 0.3, accumulative weights. Run r of every condition starts from the same GARL policy. Flights: "
    f"{FLIGHT_SECONDS:g} s from +100 ft, greedy, the task's 40-s deadline lifted; 'holds' = no rule of the task broken."
)

MEASURED = (
    "Measured (10 runs, seed 0, the settings chosen at seed 1 by docs/hybrid.md's rule; the dissertation prints "
    "curves, no numbers). GARL (EBP, N_c = 40, from +100, −100, +50, −50 ft): on the damped plant (30 generations) "
    "Eq. (4.1) fitness 2,776 ± 160 and 8 of 10 flights hold (overshoot 6.8 %, steady-state error 2.7 %, 3 settle "
    "within 2 % of the target, at 86 s on average); on the bare plant (100 generations) 2,672 ± 289 and 7 of 10 "
    "(overshoot 39.5 %, error 2.2 %); with the settings before (N_c = 20, 30 generations, 4 starts drawn in "
    "±100 ft, bare plant) 1 of 10. Cloned into Table 5.16's sections, before any TD update: 1 of 10 holds on the "
    "damped plant, 0 on the bare. After 100 on-line SARSA(λ) episodes, damped plant: λ = 0.8, 0.5, 0.3 and AMRLS "
    "hold in 8, 8, 7 and 6 of 10 and improve on their own run's GARL flight (it holds and GARL's does not, or "
    "overshoot ≥ 1 point lower, or 2 % settling ≥ 1 s sooner) in 5, 7, 6 and 4; λ = 0.8's holding flights "
    "overshoot 9.0 %, settle in 56.6 s (6 of 8), error 1.3 %; AMRLS's 6.3 %, 73.9 s (5 of 6), 1.2 %; the median "
    "steady-state errors of all 10 flights (∞ for one that does not hold) are 0.96, 2.14, 1.18 and 2.36 %; 57–64 % "
    "of the on-line episodes succeed. Bare plant: no learned flight holds, no on-line episode succeeds. Classical, "
    "same measurement: the text's autopilot (Franklin et al.) holds, unsaturated with no overshoot, rise 16.2 s, "
    "settling 30.1 s, error 0.12 %; on the 15 angles overshoot 3.8 %, never settled in 2 % (3.2 % short); our LQI "
    "on the 15 angles overshoot 11.1 %, settling 60.8 s, error 0.7 %; our LQR on the 15 angles overshoot 4.9 %, "
    "never settled in 2 % (4.7 % short)."
)
WHY = (
    " Not reproduced: GARL holds in 8 of 10, not 9 (10 of 10 at seed 1); HGATDRL λ = 0.8 improves on its GARL "
    "start in 5 of 10, not 7 (7 at seed 1; λ = 0.5 does in 7 at seed 0); AMRLS's median steady-state error, 2.36 %, "
    "is not below its members' (0.96, 2.14, 1.18 %; at seed 1 it was, 0.73 against 1.43 %). Where it loses "
    "(docs/hybrid.md): on the bare plant GARL is the first loss, and the sections lose the rest (no cloned or "
    "learned flight holds); on the damped plant GARL nearly holds, the cloning into the sections loses the "
    "policy (8 → 1 flights that hold: along GARL's own flight the cloned table takes GARL's angle at 73–100 % of "
    "the states, 89.7 % on average, every state in a cell the cloning reached — a section collects pairs of "
    "several angles and keeps the most frequent — and those few other angles are enough to break the flight) and "
    "TD wins it back and more (1 → 8; the learned flights settle sooner than GARL's: 6 of 8 within 2 % of the "
    "target, at 56.6 s, against GARL's 3 of 8 at 85.8 s). Cloned into prototype cells instead (the other reading, "
    "not chosen at seed 1) the policy survives (8 → 8) but TD leaves it almost as it was."
)

EXPERIMENTS = [
    Experiment("figure-4.8", "Altitude: the EBP-based GARL controller", "§4.2.2, Figure 4.8", (STUDY,),
               _summary("4.8"), _figures("4.8"), notes=SETTINGS_NOTE, comparison=MEASURED + WHY),
    Experiment("figure-4.10", "Altitude: HGATDRL (GARL → experience cloning → SARSA(λ))", "§4.4.2, Figure 4.10",
               (STUDY,), _summary("4.10"), _figures("4.10"), notes=SETTINGS_NOTE, comparison=MEASURED + WHY),
    Experiment("figure-5.20", "Altitude: AMRLS of three HGATDRL learners (λ = 0.8, 0.5, 0.3)", "§5.5.2, Figure 5.20",
               (STUDY,), _summary("5.20"), _figures("5.20"), notes=SETTINGS_NOTE, comparison=MEASURED + WHY),
    Experiment("figure-5.22", "Altitude: the AMRLS-of-HGATDRL controller on the changed A", "§5.5.2, Figure 5.22",
               (STUDY,), _summary("5.22"), _figures("5.22"), notes=SETTINGS_NOTE,
               comparison=MEASURED + " On the changed A (on the damped plant: the pitch damper closed around it, as "
               "the text's autopilot flies it there): λ = 0.8, 0.5, 0.3 and AMRLS of the damped plant hold in 4, 4, 3 "
               "and 4 of 10 (overshoot 1.4–3.8 %), of the bare plant in none; the text's autopilot holds (no "
               "overshoot, 3.2 % short after 100 s unsaturated, 4.4 % on the 15 angles), our LQR (designed on the "
               "changed A) on the 15 angles too (error 2.0 %), our LQI does not." + WHY),
]
