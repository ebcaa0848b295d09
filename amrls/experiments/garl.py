"""§4.2.1, GARL with coefficient-based policies on the cart-pole: Table 4.1 and Figures 4.5–4.6.

Protocol (ours where the text is silent; every method the same):

* **Test states**: 100 start states drawn once (seed's stream
  ``condition_stream("garl-cartpole", "test states")``), uniform in
  :data:`TEST_RANGES` — x ∈ ±2.4 m and θ ∈ ±12° (the failure limits: "within
  the range of each state variable"), ẋ ∈ ±1.5 m/s and θ̇ ∈ ±1.5 rad/s (the
  velocities have no limit; these are our choice). A state is *balanced* when
  the controller keeps the system within the limits for 5,000 steps from it;
  a run's score is the number of the 100 states balanced. Best, worst, mean
  and (population) std are over the runs (50).
* **GARL (LCBP, PCBP)**: §4.1's loop (:mod:`amrls.evolution`) with N_c =
  :data:`POPULATION`, :data:`CHILDREN` children a family, the fitness of
  Eq. (4.10) averaged over :data:`TRAIN_STARTS` training start states drawn
  (per run, once) from the same ranges as the test states but from the run's
  own stream, episodes cut at :data:`TRAIN_STEPS` steps (Eq. 4.10's success
  there, not at 100,000, to fit the budget), until :data:`BUDGET` episode
  evaluations, at the text's settings.
* **CMA-ES** (``cma``): the same LCBP/PCBP vectors, the same fitness, training
  states drawn the same way (each Table 4.1 condition from its own stream)
  and the same number of episode evaluations, from GARL's initial
  distribution (:func:`cmaes_start`: x0 its centre, 0, and per coordinate
  σ0·stds its standard deviation — 1/√3 for a term drawn in ±1, 0.01/√3 for
  PCBP's constant and higher-order terms drawn in ±0.01), cma's defaults
  otherwise.
* **Tuning: neither.** GARL runs at the text's settings and CMA-ES at cma's
  defaults; the ``garl-settings`` grid tunes GARL alone, so its chosen cells
  (:data:`CHOSEN`) are not Table 4.1 rows (a tuned GARL beside an untuned
  CMA-ES is no like-for-like comparison).
* **AC(λ)**: the cart-pole AC(λ) of Table 5.9 (``barto_ac``, pole.c's constants,
  λ = 0.7, Barto's boxes; from the zero state until 100,000 balanced steps or
  1,000 failures), its actor then tested greedily (push right iff w > 0).
* **LQR**: ``control.lqr`` of the cart-pole linearised at the upright state
  (Eqs. 5.2–5.3), Q = I, R = 1 (no tuning), the force u = −Kx saturated at
  ±10 N and applied as a continuous force — which tells how many of the test
  states a good linear controller can hold at all — on the task's
  semi-implicit Euler and on Gymnasium's explicit Euler (the count depends on
  the integrator); and the same gain as an LCBP (``sign(−K·s)``, bang-bang
  ±10 N), what the LCBP form can hold.

The dissertation's rows (AC 30.7 and GA-100 47.5 are Whitley et al.'s, LCBP
50.1, PCBP 61.4) are printed beside ours.

``garl-settings``: at the same budget, GARL LCBP and PCBP over a
grid of family sizes (N_c, children), Eq. (4.7)'s largest rate and the CBP
mutation's size (:func:`settings_grid`), every cell and CMA-ES training run
``r`` on the same states, so that cells differ by their settings alone.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
from numba import njit

from amrls.envs import cartpole as cp
from amrls.envs import get_task
from amrls.envs.protocol import step_once
from amrls.evolution.evaluate import evaluate_population
from amrls.evolution.garl import GARLConfig, TaskLandscape, garl, initial_distribution
from amrls.evolution.operators import MUTATION_BASE, MUTATION_SIZE
from amrls.evolution.policies import kind_code, n_terms, policy_action
from amrls.experiments.plotting import save_figure  # (selects the Agg backend)
from amrls.experiments.base import Experiment, Record, Study, condition_stream, mean_std
from amrls.utils.extras import require

import matplotlib.pyplot as plt  # noqa: E402

STUDY = "garl-cartpole"
TEST_RANGES = (np.array([-2.4, -1.5, -cp.THETA_THRESHOLD, -1.5]), np.array([2.4, 1.5, cp.THETA_THRESHOLD, 1.5]))
N_TEST, TEST_STEPS = 100, 5_000
POPULATION, CHILDREN, TRAIN_STARTS, TRAIN_STEPS = 50, 2, 3, 2_500
BUDGET = 1_500
"""Episode evaluations per training run (GARL stops at the first generation that reaches it)."""
SETTINGS_RUNS = 50
"""garl-settings' default runs per cell."""
LQR_Q, LQR_R = np.eye(4), np.eye(1)
PAPER = {"AC": (60, 11, 30.7, 11.6), "GA-100": (71, 4, 47.5, 14.2), "LCBP": (56, 44, 50.1, 3.9),
         "PCBP": (71, 51, 61.4, 5.2)}
"""Table 4.1: best, worst, mean, std of the start states balanced (of 100, 5,000 steps); AC and GA-100 are
Whitley et al.'s."""
COLUMNS = ("Best", "Worst", "Mean", "Std")


@dataclass
class PolicyRecords:
    """R trained controllers tested on the same 100 start states.

    ``test_steps (R, 100)``: steps each lasted from each test state (5,000 =
    balanced); ``genome (R, G)``: the controller (LCBP/PCBP coefficients,
    AC's box weights, the LQR gain); ``evaluations``: training episodes;
    ``train_fitness``: the training fitness of the controller (GARL/CMA-ES).
    """

    method: str
    kind: str
    test_steps: np.ndarray
    genome: np.ndarray
    evaluations: np.ndarray
    train_fitness: np.ndarray
    cpu_seconds: np.ndarray
    run_index: np.ndarray

    @property
    def balanced(self) -> np.ndarray:
        return (self.test_steps >= TEST_STEPS).sum(axis=1)

    def episode_rows(self):
        """One row per (run, test state): its steps, Eq. (4.8)'s 0.1 a step as the return, balanced or not."""
        for k, run in enumerate(self.run_index):
            for s, steps in enumerate(self.test_steps[k]):
                yield (int(run), s + 1, int(steps), 0.1 * float(steps), bool(steps >= TEST_STEPS),
                       round(float(self.cpu_seconds[k]), 6))


def test_states(seed: int) -> np.ndarray:
    """The 100 test start states of ``seed`` (module docstring), the same for every method."""
    rng = np.random.default_rng([seed, condition_stream(STUDY, "test states")])
    low, high = TEST_RANGES
    return low + (high - low) * rng.random((N_TEST, 4))


def _task():
    return get_task("cartpole").make()


def _test(kind: str, genomes: np.ndarray, seed: int, jobs) -> np.ndarray:
    _, steps = evaluate_population(_task(), kind, genomes, test_states(seed), max_steps=TEST_STEPS, jobs=jobs)
    return steps


def _records(method, kind, genomes, evaluations, fitness, cpu, seed, first_run, jobs) -> PolicyRecords:
    genomes = np.asarray(genomes, dtype=float)
    steps = _test(kind, genomes, seed, jobs)
    runs = genomes.shape[0]
    return PolicyRecords(method, kind, steps, genomes, np.asarray(evaluations, dtype=np.int64),
                         np.asarray(fitness, dtype=float), np.asarray(cpu, dtype=float),
                         np.arange(first_run, first_run + runs))


def _landscape(seed: int, stream: int, run: int, jobs, n_starts: int = TRAIN_STARTS) -> TaskLandscape:
    """Run ``run``'s training landscape: Eq. (4.10) over its own ``n_starts`` training start states (the first
    states of a longer draw are those of a shorter one)."""
    rng = np.random.default_rng([seed, stream, run, 1])
    low, high = TEST_RANGES
    starts = low + (high - low) * rng.random((n_starts, 4))
    return _FixedStarts(_task(), starts, jobs=jobs)


class _FixedStarts(TaskLandscape):
    """A landscape whose start states are given (the run's training states)."""

    def __init__(self, task, starts, jobs=None):
        super().__init__(task, jobs=jobs)
        self._starts = starts

    def draw_starts(self, n, rng):
        return self._starts[:n]


def garl_config(**settings) -> GARLConfig:
    """Table 4.1's GARL (module docstring), any :class:`GARLConfig` field replaced by ``settings`` (the cells of
    ``garl-settings``); ``settings`` may not replace the budget, which is what the comparison holds fixed."""
    fields = {f.name for f in dataclasses.fields(GARLConfig)} - {"max_evaluations", "generations"}
    unknown = sorted(set(settings) - fields)
    if unknown:
        raise ValueError(f"unknown GARL setting {', '.join(unknown)}; the settings are {', '.join(sorted(fields))}")
    return dataclasses.replace(GARLConfig(population=POPULATION, children=CHILDREN, generations=10_000,
                                          n_starts=TRAIN_STARTS, max_steps=TRAIN_STEPS, max_evaluations=BUDGET),
                               **settings)


def run_garl(kind: str, *, runs: int, seed: int, stream: int, first_run: int, jobs, config: GARLConfig | None = None,
             states: int | None = None) -> PolicyRecords:
    """Runs ``first_run ..`` of GARL with ``kind`` policies and ``config`` (default :func:`garl_config`).

    ``states``: the stream of the runs' training states (default ``stream``: each Table 4.1 condition draws its
    own); ``garl-settings`` gives all its cells one, so that run ``r`` of every cell, and of its CMA-ES rows,
    trains on the same states and the cells differ by their settings alone.
    """
    config = garl_config() if config is None else config
    states = stream if states is None else states
    genomes, evals, fitness, cpu = [], [], [], []
    for r in range(first_run, first_run + runs):
        t0 = time.process_time()
        result = garl(_landscape(seed, states, r, jobs, config.n_starts), kind, config, seed=seed, stream=stream + r)
        genomes.append(result.best)
        evals.append(result.evaluations)
        fitness.append(result.best_fitness)
        cpu.append(time.process_time() - t0)
    return _records(f"GARL {kind.upper()}", kind, genomes, evals, fitness, cpu, seed, first_run, jobs)


def cmaes_start(kind: str) -> tuple[np.ndarray, float, np.ndarray]:
    """CMA-ES's start for ``kind``: GARL's initial distribution (:func:`amrls.evolution.garl.initial_distribution`
    of Table 4.1's GARL), ``(x0, σ0, stds)`` with ``x0`` its centre and ``σ0·stds`` its per-coordinate standard
    deviation (σ0 that of the first-order terms, ``stds`` 1 there and PCBP's ±0.01 start elsewhere)."""
    x0, scale = initial_distribution(kind, 4, 2, garl_config())
    sigma0 = float(scale.max())
    return x0, sigma0, scale / sigma0


def cmaes_strategy(kind: str, seed: int):
    """A ``cma.CMAEvolutionStrategy`` from :func:`cmaes_start`, cma's defaults otherwise (population, adaptation)."""
    cma = require("cma", "the CMA-ES rows")
    x0, sigma0, stds = cmaes_start(kind)
    return cma.CMAEvolutionStrategy(x0, sigma0, {"CMA_stds": stds, "seed": int(seed), "verbose": -9})


def run_cmaes(kind: str, *, runs: int, seed: int, stream: int, first_run: int, jobs,
              states: int | None = None) -> PolicyRecords:
    """CMA-ES (``cma``) on the same vectors, fitness and episode budget as :func:`run_garl`, training states from
    the stream ``states`` (default ``stream``, as in :func:`run_garl`), from GARL's initial distribution
    (:func:`cmaes_strategy`), not tuned."""
    require("cma", "the CMA-ES rows")
    genomes, evals, fitness, cpu = [], [], [], []
    for r in range(first_run, first_run + runs):
        t0 = time.process_time()
        landscape = _landscape(seed, stream if states is None else states, r, jobs)
        starts = landscape.draw_starts(TRAIN_STARTS, None)
        rng = np.random.default_rng([seed, stream, r])
        es = cmaes_strategy(kind, int(rng.integers(1, 2**31 - 1)))
        used, best, best_f = 0, None, -np.inf
        while used < BUDGET:
            xs = np.array(es.ask())
            f = landscape.evaluate(kind, xs, starts, TRAIN_STEPS)
            used += len(xs) * TRAIN_STARTS
            es.tell(list(xs), list(-f))
            if f.max() > best_f:
                best_f, best = float(f.max()), xs[int(np.argmax(f))].copy()
        genomes.append(best)
        evals.append(used)
        fitness.append(best_f)
        cpu.append(time.process_time() - t0)
    return _records(f"CMA-ES {kind.upper()}", kind, genomes, evals, fitness, cpu, seed, first_run, jobs)


def run_ac(*, runs: int, seed: int, stream: int, first_run: int, jobs) -> PolicyRecords:
    """Table 5.9's AC(λ) trained as there, its actor's greedy policy tested on the test states."""
    from amrls.experiments.cartpole import ALGORITHM_LAMBDA, MAX_EPISODES, SUCCESS_STEPS, ensemble, learner
    from amrls.features.maps import FeatureMap
    from amrls.learners.kernels import BARTO_ACTOR_ROW
    from amrls.runner.control import run_control

    rec = run_control(ensemble([learner("barto_ac", ALGORITHM_LAMBDA)], "wmv"), "cartpole", FeatureMap.boxes(),
                      runs=runs, max_episodes=MAX_EPISODES, episode_cap=SUCCESS_STEPS, success_steps=SUCCESS_STEPS,
                      seed=seed, stream=stream, first_run=first_run, jobs=jobs, keep_state=True)
    weights = rec.state.W[:, 0, BARTO_ACTOR_ROW, :162]
    return _records("AC(λ)", "boxes", weights, rec.total_steps, np.full(runs, np.nan), rec.cpu_seconds, seed,
                    first_run, jobs)


# ---------------------------------------------------------------------- LQR with a saturated force


def linearised_cartpole(params=cp.DEFAULT_PARAMS) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of Eqs. (5.2)–(5.3) linearised at the upright rest state (sin θ ≈ θ, cos θ ≈ 1, θ̇² ≈ 0),
    state ``(x, ẋ, θ, θ̇)``, input the force F (N)."""
    g, m_p, m = params.gravity, params.pole_mass, params.total_mass
    l = params.pole_half_length
    denom = l * (4.0 / 3.0 - m_p / m)
    a_tt, b_t = g / denom, -1.0 / (m * denom)  # θ̈ = a_tt θ + b_t F
    a_xt, b_x = -m_p * l * a_tt / m, 1.0 / m - m_p * l * b_t / m  # ẍ = F/m − m_p l θ̈ / m
    A = np.array([[0, 1, 0, 0], [0, 0, a_xt, 0], [0, 0, 0, 1], [0, 0, a_tt, 0]], dtype=float)
    B = np.array([[0], [b_x], [0], [b_t]], dtype=float)
    return A, B


def lqr_gain() -> np.ndarray:
    """``K`` of ``control.lqr(A, B, Q, R)`` (u = −Kx)."""
    import control

    A, B = linearised_cartpole()
    K, _, _ = control.lqr(A, B, LQR_Q, LQR_R)
    return np.asarray(K, dtype=float).reshape(-1)


@njit(cache=True)
def saturated_lqr_steps(params, gain, starts, max_steps, limit, out_steps, explicit=False):
    """Steps the cart-pole lasts from each start under ``F = clip(−gain·s, ±limit)`` (a continuous force:
    :func:`~amrls.envs.cartpole.cartpole_pushed`, the task's step under a force that need not be ±F).

    ``explicit``: Gymnasium's default ``kinematics_integrator="euler"`` (positions from the *old* velocities)
    instead of §5.3.1's semi-implicit Euler; the velocities are the same in both, so the task's step is taken
    and its positions redone.
    """
    state = np.empty(4)
    nxt = np.empty(4)
    for s in range(starts.shape[0]):
        state[:] = starts[s]
        steps = 0
        while steps < max_steps:
            u = 0.0
            for j in range(4):
                u -= gain[j] * state[j]
            u = min(max(u, -limit), limit)
            force = abs(u) if u > 0.0 else -abs(u)  # the push of magnitude |u| in the direction of action 1 or 0
            nxt[0], nxt[1], nxt[2], nxt[3], _ = cp.cartpole_pushed(params, state[0], state[1], state[2], state[3],
                                                                   force)
            if explicit:
                nxt[0] = state[0] + params.tau * state[1]
                nxt[2] = state[2] + params.tau * state[3]
            state[:] = nxt
            steps += 1
            if cp.terminal(params, state):
                break
        out_steps[s] = steps


def run_lqr(*, runs: int, seed: int, stream: int, first_run: int, jobs, explicit: bool = False) -> PolicyRecords:
    """The saturated LQR on the test states (deterministic: every run is the same controller); ``explicit``:
    on Gymnasium's explicit Euler instead of the task's semi-implicit one (:func:`saturated_lqr_steps`)."""
    K = lqr_gain()
    steps = np.zeros(N_TEST, dtype=np.int64)
    saturated_lqr_steps(cp.DEFAULT_PARAMS, K, test_states(seed), TEST_STEPS, cp.FORCE_MAG, steps, explicit)
    return PolicyRecords("LQR", "lqr", np.tile(steps, (runs, 1)), np.tile(K, (runs, 1)), np.zeros(runs, np.int64),
                         np.full(runs, np.nan), np.zeros(runs), np.arange(first_run, first_run + runs))


def run_lqr_sign(*, runs: int, seed: int, stream: int, first_run: int, jobs) -> PolicyRecords:
    """The LQR's gain as an LCBP (Eq. 4.2 with k = −K: full ±10 N pushes): what the LCBP form itself can hold."""
    K = np.tile(-lqr_gain(), (runs, 1))
    return _records("LQR gain as LCBP", "lcbp", K, np.zeros(runs), np.full(runs, np.nan), np.zeros(runs), seed,
                    first_run, jobs)


LQR_EXPLICIT = "LQR (±10 N), Gymnasium's explicit Euler"


def conditions():
    """Table 4.1's rows. Neither GARL nor CMA-ES is tuned here: GARL at the text's settings, CMA-ES from GARL's
    initial distribution with cma's defaults (``garl-settings`` tunes GARL alone, and says so)."""
    return {
        "LCBP": partial(run_garl, "lcbp"),
        "PCBP": partial(run_garl, "pcbp"),
        "CMA-ES LCBP": partial(run_cmaes, "lcbp"),
        "CMA-ES PCBP": partial(run_cmaes, "pcbp"),
        "AC(λ)": run_ac,
        "LQR (±10 N)": run_lqr,
        LQR_EXPLICIT: partial(run_lqr, explicit=True),
        "LQR gain as LCBP": run_lqr_sign,
    }


# ---------------------------------------------------------------------- garl-settings: GARL's settings at one budget

SETTINGS_STUDY = "garl-settings"
FAMILIES = ((POPULATION, CHILDREN), (20, 2), (20, 1))
"""(N_c, children a family): Table 4.1's, and a smaller population, which runs more generations in the same
budget: generations of 1,500 episodes at Eq. (4.7)'s base 0.1 / 1, 50/2 9 / 6, 20/2 23 / 15, 20/1 48 / 48 (with
two children a mutated child is evaluated twice, once for Eq. 4.7 and once mutated; one child once, since
Eq. 4.7 does not read its fitness: :func:`amrls.evolution.garl.garl`)."""
MUTATION_BASES = (MUTATION_BASE, 1.0)
"""Eq. (4.7)'s largest rate: the text's 0.1, and 1 (then every child below its family's best child, and a
family's only child, is mutated)."""
MUTATION_SIZES = (MUTATION_SIZE, 0.5, 2.0)
"""The CBP mutation ``k·(1 + u)``, ``u`` uniform in ``±size``: §4.1.4's ±5 %; ±50 %, which moves far but keeps
the sign; ±200 %, whose factor ``1 + u`` is negative a quarter of the time, so a coefficient can change sign."""


CHOSEN: dict[str, dict] = {
    "lcbp": {"population": 20, "children": 1, "mutation_base": 1.0, "mutation_size": 2.0},
    "pcbp": {"population": 20, "children": 1, "mutation_base": 1.0, "mutation_size": 2.0},
}
"""Each policy's chosen cell of :func:`settings_grid`: the best mean of the grid at seed 1, 50 runs (``amrls
reproduce garl-settings --seed 1``: LCBP 70.4 ± 19.7; PCBP 44.4 ± 35.0; CMA-ES then 58.3 and 7.9 from its old
start, x0 uniform in ±1 and σ0 = 0.5), never Table 4.1's seed 0. CMA-ES gets no such grid, so these cells are
``garl-settings``' rows only, not Table 4.1's. (Before a one-child family's child was evaluated once instead of
twice, the same rule had chosen LCBP's cell at 63.5 and PCBP's 50/2, r_m ≤ 0.1, ±50 % at 37.1.)"""


MUTATIONS = tuple((base, size) for base in MUTATION_BASES for size in MUTATION_SIZES)
"""(Eq. 4.7's base, mutation size) pairs, the text's first: the grid's columns."""


def settings_cell(family: tuple[int, int], mutation: tuple[float, float]) -> dict:
    """The settings (:class:`GARLConfig` fields) of family ``(N_c, children)`` and mutation ``(base, size)``."""
    (n_c, children), (base, size) = family, mutation
    return {"population": n_c, "children": children, "mutation_base": base, "mutation_size": size}


def settings_grid() -> list[dict]:
    """Every cell of ``garl-settings``: family × Eq. (4.7)'s base × mutation size, Table 4.1's GARL first."""
    return [settings_cell(family, mutation) for family in FAMILIES for mutation in MUTATIONS]


def setting_label(kind: str, settings: dict) -> str:
    """A cell's row label, e.g. ``LCBP N_c 20, 1 child, r_m ≤ 1, ±200 %``."""
    config = garl_config(**settings)
    children = f"{config.children} child" + ("ren" if config.children > 1 else "")
    return (f"{kind.upper()} N_c {config.population}, {children}, r_m ≤ {config.mutation_base:g}, "
            f"±{100 * config.mutation_size:g} %")


def chosen_label(kind: str) -> str:
    """Table 4.1's row of ``kind``'s chosen settings, e.g. ``GARL LCBP (N_c 20, 1 child, r_m ≤ 1, ±200 %)``."""
    return f"GARL {kind.upper()} ({setting_label(kind, CHOSEN[kind]).split(' ', 1)[1]})"


def settings_conditions():
    """GARL LCBP and PCBP in every cell of :func:`settings_grid`, then CMA-ES, all on one stream of training
    states (:func:`run_garl`), so that the cells of a run differ by their settings alone."""
    states = condition_stream(SETTINGS_STUDY, "training states")
    out = {}
    for kind in ("lcbp", "pcbp"):
        for settings in settings_grid():
            out[setting_label(kind, settings)] = partial(run_garl, kind, config=garl_config(**settings), states=states)
        out[f"CMA-ES {kind.upper()}"] = partial(run_cmaes, kind, states=states)
    return out


STUDIES = {STUDY: Study(STUDY, "GARL LCBP/PCBP, CMA-ES, AC(λ) and a saturated LQR, each tested on the same 100 "
                        "random start states for 5,000 steps", conditions, requires=("cma",)),
           SETTINGS_STUDY: Study(SETTINGS_STUDY, "GARL LCBP/PCBP over a grid of family sizes and mutation settings "
                                 "at Table 4.1's budget, beside CMA-ES on the same training states",
                                 settings_conditions, default_runs=SETTINGS_RUNS, requires=("cma",))}

# ---------------------------------------------------------------------- summaries


def _stats(balanced: np.ndarray) -> dict[str, tuple[float, float]]:
    mean, std = mean_std(balanced)
    return {"Best": (float(balanced.max()), math.nan), "Worst": (float(balanced.min()), math.nan),
            "Mean": (mean, std), "Std": (std, math.nan)}


PAPER_ROW = {"LCBP": "LCBP", "PCBP": "PCBP", "AC(λ)": "AC"}


def _balanced_records(exp, study) -> list[Record]:
    """Best, worst, mean (± std) and std of the test states balanced, and the training episodes, of each row."""
    records = []
    for label, rec in study.items():
        paper = PAPER.get(PAPER_ROW.get(label, ""))
        for i, (column, (value, spread)) in enumerate(_stats(rec.balanced).items()):
            records.append(Record(exp.id, label, column, "start states balanced (of 100, 5,000 steps)", value,
                                  spread, len(rec.run_index), paper[i] if paper else None))
        records.append(Record(exp.id, label, "training episodes", "episode evaluations per run",
                              *mean_std(rec.evaluations), len(rec.run_index)))
    return records


def _summarize_table(results, exp) -> list[Record]:
    records = _balanced_records(exp, results[STUDY])
    for i, column in enumerate(COLUMNS):
        records.append(Record(exp.id, "GA-100 (Whitley et al.)", column, "start states balanced (of 100, 5,000 steps)",
                              math.nan, math.nan, 0, PAPER["GA-100"][i]))
    return records


def _summarize_settings(results, exp) -> list[Record]:
    return _balanced_records(exp, results[SETTINGS_STUDY])


def _settings_details(results) -> str:
    """The grid as one table a policy: families down, (Eq. 4.7's base, mutation size) across, mean ± std of the
    test states balanced, CMA-ES on the same training states below; the cell :data:`CHOSEN` marked."""
    study = results[SETTINGS_STUDY]
    lines = []
    for kind in ("lcbp", "pcbp"):
        cma = study[f"CMA-ES {kind.upper()}"].balanced
        lines += [f"## {kind.upper()}: mean ± std of the test states balanced (of 100), "
                  f"{len(cma)} runs", "",
                  "| N_c, children | " + " | ".join(f"r_m ≤ {b:g}, ±{100 * s:g} %" for b, s in MUTATIONS) + " |",
                  "|---" * (len(MUTATIONS) + 1) + "|"]
        for family in FAMILIES:
            cells = []
            for mutation in MUTATIONS:
                settings = settings_cell(family, mutation)
                mean, std = mean_std(study[setting_label(kind, settings)].balanced)
                mark = " (chosen)" if settings == CHOSEN.get(kind) else ""
                cells.append(f"{mean:.1f} ± {std:.1f}{mark}")
            lines.append(f"| {family[0]}, {family[1]} | " + " | ".join(cells) + " |")
        mean, std = mean_std(cma)
        lines += ["", f"CMA-ES {kind.upper()} (same training states and budget): {mean:.1f} ± {std:.1f}. "
                  "Differences paired by run (the same training states), ± their standard error:", ""]
        text = study[setting_label(kind, settings_grid()[0])].balanced
        pairs = [("the text's settings − CMA-ES", text, cma)]
        if kind in CHOSEN:
            chosen = study[setting_label(kind, CHOSEN[kind])].balanced
            pairs += [("the chosen cell − CMA-ES", chosen, cma), ("the chosen cell − the text's settings", chosen, text)]
        lines += [f"- {name}: {_paired(a, b)}" for name, a, b in pairs] + [""]
    return "\n".join(lines)


def _paired(a: np.ndarray, b: np.ndarray) -> str:
    """The mean of the run-by-run differences ``a − b`` ± its standard error (ddof 1; none from one run)."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    if len(d) < 2:
        return f"{d.mean():+.1f}"
    return f"{d.mean():+.1f} ± {d.std(ddof=1) / math.sqrt(len(d)):.1f}"


DEMO_START = np.array([1.0, 0.0, 0.1, 0.0])
"""Start of the trajectory figures: 1 m right of centre, the pole 0.1 rad (5.7°) to the right, at rest."""
DEMO_STEPS = 500


def trajectory(kind: str, genome: np.ndarray, start=DEMO_START, steps: int = DEMO_STEPS) -> np.ndarray:
    """The states ``(steps + 1, 4)`` of the cart-pole under a policy from ``start`` (shorter if it fails)."""
    task = _task()
    code = kind_code(kind)
    genome = np.ascontiguousarray(genome, dtype=float)
    states = [np.asarray(start, dtype=float)]
    obs, nxt, work = np.empty(4), np.empty(4), np.empty(max(n_terms(4), 4))
    for _ in range(steps):
        a = policy_action(code, genome, states[-1], np.ones(4), 2, work)
        _, done = step_once(task, states[-1], a, nxt, obs)
        states.append(nxt.copy())
        if done:
            break
    return np.array(states)


def _best_run(rec: PolicyRecords) -> int:
    return int(np.argmax(rec.balanced))


def _trajectory_figure(label: str, number: str):
    def figures(results, out_dir: Path):
        rec = results[STUDY][label]
        k = _best_run(rec)
        states = trajectory(rec.kind, rec.genome[k])
        t = np.arange(len(states)) * cp.TAU
        fig, axes = plt.subplots(4, 1, figsize=(7, 7), dpi=120, sharex=True)
        for ax, j, name in zip(axes, range(4), ("x (m)", "ẋ (m/s)", "θ (rad)", "θ̇ (rad/s)")):
            ax.plot(t, states[:, j], lw=1.2)
            ax.set_ylabel(name, fontsize=8)
            ax.grid(alpha=0.3)
        axes[-1].set_xlabel("time (s)")
        fig.suptitle(f"Fig. {number}: a learned {label} controller (run {int(rec.run_index[k])}, "
                     f"{int(rec.balanced[k])}/100 test states), from x = 1 m, θ = 0.1 rad", fontsize=9)
        fig.tight_layout()
        return [save_figure(fig, out_dir / f"figure-{number}.png")]
    return figures


def _summarize_trajectory(label: str):
    def summarize(results, exp):
        rec = results[STUDY][label]
        k = _best_run(rec)
        states = trajectory(rec.kind, rec.genome[k])
        last = states[-100:]
        n = len(rec.run_index)
        return [Record(exp.id, label, "steps", f"steps lasted from the demo start (of {DEMO_STEPS})",
                       float(len(states) - 1), math.nan, n),
                Record(exp.id, label, "|x| last 2 s", "mean |x| over the last 100 steps (m)",
                       float(np.abs(last[:, 0]).mean()), math.nan, n),
                Record(exp.id, label, "|θ| last 2 s", "mean |θ| over the last 100 steps (rad)",
                       float(np.abs(last[:, 2]).mean()), math.nan, n)]
    return summarize


NOTES = (
    f"Test: {N_TEST} start states uniform in x ∈ ±2.4 m, ẋ ∈ ±1.5 m/s, θ ∈ ±12°, θ̇ ∈ ±1.5 rad/s (the same for "
    f"every method and run), {TEST_STEPS:,} steps each. GARL: N_c = {POPULATION}, {CHILDREN} children a family, "
    f"Eq. (4.10) fitness over {TRAIN_STARTS} training start states from the same ranges, episodes cut at "
    f"{TRAIN_STEPS:,} steps, {BUDGET:,} episode evaluations a run (a budget that fits 50 runs of every row in "
    "minutes), the text's settings; CMA-ES the same vectors, fitness and budget, training states drawn the same "
    "way, started from GARL's initial distribution (x0 its centre, per-coordinate σ its standard deviation: "
    "every term in ±1, PCBP's constant and higher-order terms in ±0.01), cma's defaults otherwise. Tuning: "
    "neither method is tuned (the garl-settings grid tunes GARL alone; its cells are not rows here). AC(λ) = "
    "Table 5.9's barto_ac (zero start, until 100,000 steps or 1,000 failures), tested greedily; LQR: control.lqr "
    "of the linearised cart-pole, Q = I, R = 1, force clipped to ±10 N, on the task's semi-implicit Euler and on "
    "Gymnasium's explicit Euler (its CartPole's default integrator). 'Best'/'Worst' are the max/min over the runs; "
    "'Std' the population standard deviation. See amrls/experiments/garl.py and docs/evolution.md."
)

SETTINGS_NOTES = (
    f"Table 4.1's protocol and budget ({BUDGET:,} episode evaluations a run, {TRAIN_STARTS} training states, "
    f"episodes cut at {TRAIN_STEPS:,} steps, the same {N_TEST} test states), GARL's family (N_c, children), "
    "Eq. (4.7)'s largest mutation rate and the CBP mutation's size varied; every cell and CMA-ES train run r on "
    "the same states. The chosen cells (marked) were picked as the best mean of each policy at seed 1, never at "
    "the seed Table 4.1 reports (0). CMA-ES is not tuned (one setting: GARL's initial distribution, cma's defaults), "
    "so a chosen cell against it is GARL's best of 18 against one setting. See docs/evolution.md, 'Closing the gap "
    "to CMA-ES'."
)

EXPERIMENTS = [
    Experiment("table-4.1", "Start states balanced out of 100 random ones, 5,000 steps: GARL LCBP/PCBP, CMA-ES, "
               "AC(λ), LQR", "§4.2.1, Table 4.1", (STUDY,), _summarize_table, notes=NOTES),
    Experiment("figure-4.5", "State trajectories of a learned LCBP controller", "§4.2.1, Figure 4.5", (STUDY,),
               _summarize_trajectory("LCBP"), _trajectory_figure("LCBP", "4.5"), notes=NOTES),
    Experiment("figure-4.6", "State trajectories of a learned PCBP controller", "§4.2.1, Figure 4.6", (STUDY,),
               _summarize_trajectory("PCBP"), _trajectory_figure("PCBP", "4.6"), notes=NOTES),
    Experiment("garl-settings", "GARL's family size and mutation against CMA-ES at Table 4.1's budget: start states "
               "balanced out of 100", "§4.1.3–4.1.4, on Table 4.1's protocol (§4.2.1)", (SETTINGS_STUDY,),
               _summarize_settings, notes=SETTINGS_NOTES, details=_settings_details,
               in_all=False),  # not a table of the dissertation: `reproduce garl-settings` on its own
]
