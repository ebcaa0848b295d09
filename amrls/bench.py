"""Env-steps per second of the compiled loops, beside a plain-NumPy loop measured in the same run.

Lines: (a) one SARSA(λ) learner on the maze; (b) AMRLS of three SARSA(λ)
learners with WBC and accumulative weights; each for one run on one core and
for R runs on all cores; cart-pole AMRLS (three learners on the 162 boxes),
mountain-car SARSA(λ) on 10 tilings, pitch-control AMRLS (three learners on
the CMAC of §5.5.1), altitude-control AMRLS (three SARSA(λ) on the 233,280-entry
table of §5.5.2, beside a dense-trace NumPy SARSA(λ) on the same task) and the pursuit domain. The reference is
the same single SARSA(λ) learner written as an ordinary NumPy program (a
Python loop over steps, dense trace matrix updated with array operations),
which is how it is usually written.
Compilation is done before timing (a warm-up call), as the on-disk cache
makes it for every later process. Each line gives the fastest of several
repeats (as ``timeit`` reports), the repeat least disturbed by the rest of the
machine, and beside it the median repeat, which shows how much the machine
moved the others.
"""

from __future__ import annotations

import statistics

import numba
import numpy as np

from amrls.ensemble import EnsembleSpec
from amrls.envs.maze import load_maze
from amrls.learners import LearnerSpec
from amrls.exploration import ExplorationSpec
from amrls.features.maps import FeatureMap
from amrls.runner.control import run_control
from amrls.runner.control import run_maze
from amrls.utils.clock import Rates, measure_rates
from amrls.weights import WeightSpec

EXPLORATION = ExplorationSpec("epsilon_greedy", start=0.1, end=0.0, rate=0.95, schedule="exponential")
# Every line names its weight method: the lines measure the configurations their targets were set on, so a
# change of the package's defaults must not move them.
BENCH_WEIGHTS = WeightSpec("accumulative")
# The two per-core maze lines and their targets on the project's machine (env-steps/s, one core).
SINGLE = EnsembleSpec((LearnerSpec("sarsa_lambda", alpha=0.1, gamma=0.95, lam=0.8),), rule="wmv", weights=BENCH_WEIGHTS,
                      exploration=EXPLORATION)
AMRLS_WBC = EnsembleSpec(tuple(LearnerSpec("sarsa_lambda", alpha=0.1, gamma=0.95, lam=lam) for lam in (0.01, 0.5, 0.8)),
                         rule="wbc", weights=BENCH_WEIGHTS, exploration=EXPLORATION)
SINGLE_LINE, AMRLS_LINE = "(a) SARSA(λ), 1 core", "(b) AMRLS 3×SARSA(λ) WBC, 1 core"
PER_CORE_TARGETS = {SINGLE_LINE: 10e6, AMRLS_LINE: 3e6}
SINGLE_CORE_RUNS = 20  # one run is ~1 ms: time several one-core runs back to back


def numpy_sarsa_lambda(maze, episodes: int, alpha=0.1, gamma=0.95, lam=0.8, seed=0) -> int:
    """Plain NumPy SARSA(λ), ε-greedy with the same schedule; returns the number of env steps taken."""
    rng = np.random.default_rng(seed)
    n_s, n_a = maze.n_states, maze.n_actions
    Q = np.zeros((n_s, n_a))
    E = np.zeros((n_s, n_a))
    nxt, blocked, goal = maze.next_state, maze.blocked, maze.goal
    total = 0

    def choose(s, eps):
        if rng.random() < eps:
            return int(rng.integers(n_a))
        q = Q[s]
        return int(rng.choice(np.flatnonzero(q == q.max())))

    for ep in range(episodes):
        eps = 0.1 * 0.95**ep
        E[:] = 0.0
        s = maze.start
        a = choose(s, eps)
        for _ in range(10_000):
            s1 = int(nxt[s, a])
            if blocked[s1]:
                s1 = s
            r, done = -1.0, s1 == goal
            total += 1
            a1 = choose(s1, eps)
            delta = r + (0.0 if done else gamma * Q[s1, a1]) - Q[s, a]
            E[s, a] += 1.0
            Q += alpha * delta * E
            E *= gamma * lam
            if done:
                break
            s, a = s1, a1
    return total


def per_core_rates(episodes: int = 100) -> dict[str, Rates]:
    """The one-core maze lines (a) and (b), timed as :func:`main` times them
    (``benchmarks/spread.py`` runs this in fresh processes)."""
    maze = load_maze("amrls10x10")
    rates = {name: _compiled_line(spec, maze, SINGLE_CORE_RUNS, episodes, 1)
             for name, spec in ((SINGLE_LINE, SINGLE), (AMRLS_LINE, AMRLS_WBC))}
    return rates


def _compiled_line(spec, maze, runs, episodes, jobs):
    run_maze(spec, maze, runs=min(runs, 2), episodes=2, jobs=jobs)  # compile / load the cache

    def go():
        rec = run_maze(spec, maze, runs=runs, episodes=episodes, seed=1, jobs=jobs)
        return int(rec.steps.sum())

    return measure_rates(go)


def _control_line(spec, task, maps, runs, episodes, cap, jobs):
    run_control(spec, task, maps, runs=min(runs, 2), max_episodes=2, episode_cap=50, jobs=jobs)  # compile

    def go():
        rec = run_control(spec, task, maps, runs=runs, max_episodes=episodes, episode_cap=cap, seed=1, jobs=jobs)
        return int(rec.steps.sum())

    return measure_rates(go)


SHORT_LINES = 6
"""``amrls bench`` without ``--all``: the reference, the maze lines (a) and (b) on one core and on all, and the
cart-pole AMRLS on one core — the lines of the project's per-core targets and of the compiled loops' speed-up."""
SHORT_SECONDS, ALL_SECONDS = 10, 510
"""Wall seconds of the short set with a warm cache on the project's 2-core machine (5 s measured, shared), and of
``--all`` (about 8.5 min on the project's 2-core machine; docs/performance.md)."""


def first_line(everything: bool, quick: bool = False) -> str:
    """What ``amrls bench`` says before it measures: which set, and how long it takes."""
    if everything:
        return (f"amrls bench --all: every line, about {ALL_SECONDS / 60:.0f} min on the project's 2-core machine"
                + (" (--quick: less)" if quick else "") + "; a cold compile cache adds about half a minute of CPU per loop")
    return (f"amrls bench: the short set ({SHORT_LINES} lines, about {SHORT_SECONDS} s once compiled); "
            f"--all measures every line (about {ALL_SECONDS / 60:.0f} min)")


def main(runs: int = 50, quick: bool = False, everything: bool = False) -> list[tuple[str, Rates]]:
    """Measure and print the lines: all of them (``everything``), or the short set (:data:`SHORT_LINES`)."""
    print(first_line(everything, quick), flush=True)
    maze = load_maze("amrls10x10")
    episodes = 20 if quick else 100
    cores = numba.config.NUMBA_NUM_THREADS
    reference = measure_rates(lambda: numpy_sarsa_lambda(maze, 5 if quick else 30), repeats=1 if quick else 3)
    lines = PrintedLines(reference)
    lines.append(("reference: plain NumPy SARSA(λ), 1 run, 1 core", reference))
    single_runs = 4 if quick else SINGLE_CORE_RUNS
    lines.append((SINGLE_LINE, _compiled_line(SINGLE, maze, single_runs, episodes, 1)))
    lines.append((f"(a) SARSA(λ), {runs} runs, {cores} cores", _compiled_line(SINGLE, maze, runs, episodes, cores)))
    lines.append((AMRLS_LINE, _compiled_line(AMRLS_WBC, maze, single_runs, episodes, 1)))
    lines.append((f"(b) AMRLS 3×SARSA(λ) WBC, {runs} runs, {cores} cores",
                  _compiled_line(AMRLS_WBC, maze, runs, episodes, cores)))
    # Cart-pole AMRLS of three learners on Barto's boxes, mountain car SARSA(λ) on 10 tilings.
    cart = EnsembleSpec((LearnerSpec("ac_lambda", alpha=0.5, beta=0.5, lam=0.7), LearnerSpec("q_lambda", alpha=0.5, lam=0.7),
                         LearnerSpec("sarsa_lambda", alpha=0.5, lam=0.7)), rule="wmv", weights=BENCH_WEIGHTS,
                        exploration=ExplorationSpec(start=0.01))
    car = EnsembleSpec((LearnerSpec("sarsa_lambda", alpha=0.01, gamma=1.0, lam=0.8, traces="replacing"),), rule="wmv",
                       weights=BENCH_WEIGHTS, exploration=ExplorationSpec(start=0.0))
    tiles = FeatureMap.tiles((-1.2, -0.07), (0.5, 0.07), 9, 10)
    cp_episodes, mc_episodes = (20, 5) if quick else (200, 30)
    lines.append(("cart-pole AMRLS 3 learners, 1 core", _control_line(cart, "cartpole", FeatureMap.boxes(), 2, cp_episodes,
                                                                        100_000, 1)))
    if not everything:
        return list(lines)
    lines.append((f"cart-pole AMRLS 3 learners, {runs} runs, {cores} cores",
                  _control_line(cart, "cartpole", FeatureMap.boxes(), runs, cp_episodes, 100_000, cores)))
    lines.append(("mountain car SARSA(λ) 10 tilings, 1 core", _control_line(car, "mountain_car", tiles, 2, mc_episodes,
                                                                              10_000, 1)))
    lines.append((f"mountain car SARSA(λ) 10 tilings, {runs} runs, {cores} cores",
                  _control_line(car, "mountain_car", tiles, runs, mc_episodes, 10_000, cores)))
    # Pitch control (§5.5.1), AMRLS of SARSA(λ), Q(λ), R-learning with WMV on the 5-neighbour CMAC.
    from amrls.envs import pitch

    pitch_spec = EnsembleSpec((LearnerSpec("sarsa_lambda", alpha=0.02, gamma=0.99, lam=0.8),
                               LearnerSpec("q_lambda", alpha=0.02, gamma=0.99, lam=0.8),
                               LearnerSpec("r_learning", alpha=0.02, beta=0.01)), rule="wmv", weights=BENCH_WEIGHTS,
                              exploration=ExplorationSpec(start=0.1, rate=0.99, schedule="exponential"))
    pitch_episodes, pitch_cap = (10 if quick else 40), pitch.success_steps(pitch.DEFAULT_PARAMS)
    for name, pitch_runs, pitch_jobs in (("pitch AMRLS SARSA+Q+R CMAC, 1 core", 2, 1),
                                         (f"pitch AMRLS SARSA+Q+R CMAC, {runs} runs, {cores} cores", runs, cores)):
        lines.append((name, _control_line(pitch_spec, "pitch", pitch.default_features(), pitch_runs, pitch_episodes,
                                          pitch_cap, pitch_jobs)))
    lines.extend(altitude_lines(runs, cores, quick))
    # Two predators, each an AMRLS of three Q(λ) learners with MV, on the 10×10 pursuit domain.
    from amrls.runner.pursuit import bench_pursuit

    lines.append(("pursuit 2 predators × AMRLS 3×Q(λ), 1 core", bench_pursuit(episodes=60 if quick else 300)))
    print_step_overhead(step_overhead(steps=5_000 if quick else 50_000))
    print_garl_lines(quick)
    return list(lines)


# -- the altitude task (§5.5.2): a 233,280-entry table, where sparse traces should pay ----------------------------
ALTITUDE_AMRLS = EnsembleSpec(tuple(LearnerSpec("sarsa_lambda", alpha=0.1, gamma=0.99, lam=lam) for lam in (0.8, 0.5, 0.3)),
                              rule="wmv", weights=BENCH_WEIGHTS, exploration=ExplorationSpec(start=0.1, rate=0.99, schedule="exponential"))
"""AMRLS of three SARSA(λ) learners (λ = 0.8, 0.5, 0.3, Figure 5.20's) with WMV on Table 5.16."""


def numpy_altitude_sarsa(steps: int, alpha=0.1, gamma=0.99, lam=0.8, seed=0) -> int:
    """One SARSA(λ) learner on the altitude task as a plain NumPy program with a *dense* trace table (15,552 × 15,
    decayed and applied in full every step); ε = 0.1; returns the env steps taken (episodes restart on failure)."""
    from amrls.envs import altitude

    params, fmap = altitude.DEFAULT_PARAMS, altitude.default_features()
    rng = np.random.default_rng(seed)
    Q = np.zeros((fmap.n_features, altitude.N_ACTIONS))
    E = np.zeros_like(Q)
    now, nxt, obs = np.zeros(altitude.STATE_SIZE), np.zeros(altitude.STATE_SIZE), np.zeros(altitude.OBS_SIZE)

    def choose(s):
        if rng.random() < 0.1:
            return int(rng.integers(altitude.N_ACTIONS))
        return int(rng.choice(np.flatnonzero(Q[s] == Q[s].max())))

    altitude.initial(params, None, now)
    altitude.observation(params, now, obs)
    s = int(fmap.encode(obs)[0])
    a = choose(s)
    for _ in range(steps):
        altitude.transition(params, None, now, a, nxt)
        r, done = altitude.reward(params, now, a, nxt), altitude.terminal(params, nxt)
        altitude.observation(params, nxt, obs)
        s1 = int(fmap.encode(obs)[0])
        a1 = choose(s1)
        delta = r + (0.0 if done else gamma * Q[s1, a1]) - Q[s, a]
        E[s, a] += 1.0
        Q += alpha * delta * E
        E *= gamma * lam
        if done:
            E[:] = 0.0
            altitude.initial(params, None, nxt)
            altitude.observation(params, nxt, obs)
            s1 = int(fmap.encode(obs)[0])
            a1 = choose(s1)
        now, nxt = nxt, now
        s, a = s1, a1
    return steps


def altitude_lines(runs: int, cores: int, quick: bool = False) -> list[tuple[str, Rates]]:
    """Altitude AMRLS env-steps/s (3 × SARSA(λ) on Table 5.16, live-trace lists) on 1 core and on all, and the dense-
    trace NumPy SARSA(λ) on the same task measured in the same run (its rate shows what a sweep of 233,280 entries
    per step costs)."""
    from amrls.envs import altitude

    fmap, cap = altitude.default_features(), altitude.success_steps(altitude.DEFAULT_PARAMS)
    episodes = 10 if quick else 40
    dense = measure_rates(lambda: numpy_altitude_sarsa(200 if quick else 1000), repeats=1 if quick else 3)
    return [("altitude NumPy SARSA(λ), dense 233,280 traces, 1 core", dense),
            ("altitude AMRLS 3×SARSA(λ) Table 5.16, 1 core", _control_line(ALTITUDE_AMRLS, "altitude", fmap, 2,
                                                                          episodes, cap, 1)),
            (f"altitude AMRLS 3×SARSA(λ) Table 5.16, {runs} runs, {cores} cores",
             _control_line(ALTITUDE_AMRLS, "altitude", fmap, runs, episodes, cap, cores))]


class PrintedLines(list):
    """The bench's ``(name, Rates)`` lines; each is printed as it is appended, i.e. as soon as it is measured,
    its rate also as a multiple of ``reference`` (the header comes before the first line)."""

    WIDTH = 52

    def __init__(self, reference: Rates):
        super().__init__()
        self.reference = reference

    def append(self, line: tuple[str, Rates]) -> None:
        if not self:
            print(f"{'benchmark':<{self.WIDTH}}  {'env-steps/s':>14}  {'median':>14}  {'× NumPy':>8}", flush=True)
        name, rates = line
        print(f"{name:<{self.WIDTH}}  {rates.best:14,.0f}  {rates.median:14,.0f}  "
              f"{rates.best / self.reference.best:8.1f}", flush=True)
        super().append(line)


# -- AMRLSAgent.step, the step-at-a-time path ----------------------------------------------------------
STEP_ENSEMBLE = EnsembleSpec(tuple(LearnerSpec("sarsa_lambda", alpha=0.1, lam=lam) for lam in (0.01, 0.5, 0.8)),
                             rule="wmv", weights=BENCH_WEIGHTS)
STEP_TARGET_US = 5.0  # the target for AMRLSAgent.step's overhead (µs per step)


def _agent_step_loop(agent, observations, steps: int):
    """``run()`` for :func:`measure_rates`: ``steps`` calls of ``agent.step`` on given observations, episodes of 200."""
    def run():
        n = len(observations)
        agent.begin_episode(observations[0])
        for i in range(1, steps):
            if agent.step(-1.0, observations[i % n], False, i % 200 == 0) is None:
                agent.begin_episode(observations[i % n])
        return steps
    return run


def step_overhead(steps: int = 50_000, repeats: int = 5) -> list[tuple[str, Rates]]:
    """Steps per second of ``AMRLSAgent.step`` (3 SARSA(λ) learners, WMV) on tabular and tile features, beside
    Gymnasium's own ``CartPole-v1`` ``env.step`` measured in the same run.

    The agent's observations are drawn beforehand (no environment in its loop):
    what is timed is the agent's overhead per step, featurization included.
    Timed in this thread's CPU time (``time.thread_time``), which a machine
    shared with other work disturbs far less than the wall clock does.
    """
    import time

    import gymnasium as gym

    from amrls.ensemble import AMRLSAgent

    rng = np.random.default_rng(0)
    env = gym.make("CartPole-v1")
    env.reset(seed=0)

    def gym_run():
        for i in range(steps):
            _, _, terminated, truncated, _ = env.step(i % 2)
            if terminated or truncated:
                env.reset()
        return steps

    tabular = AMRLSAgent(STEP_ENSEMBLE, 100, 4, seed=0)
    tiles = FeatureMap.tiles((-2.4, -3.0, -0.21, -3.5), (2.4, 3.0, 0.21, 3.5), 8, 10)
    tiled = AMRLSAgent(STEP_ENSEMBLE, n_actions=2, seed=0, feature_map=tiles)
    python_tiles = AMRLSAgent(STEP_ENSEMBLE, tiles.n_features, 2, seed=0, featurize=tiles.encode,
                              n_active=tiles.n_active)
    indices = [int(i) for i in rng.integers(0, 100, 1000)]
    states = list(rng.uniform(-0.2, 0.2, (1000, 4)))
    runs = [("Gymnasium CartPole-v1 env.step (reference)", gym_run),
            ("AMRLSAgent.step 3×SARSA(λ) WMV, tabular", _agent_step_loop(tabular, indices, steps)),
            ("AMRLSAgent.step 3×SARSA(λ) WMV, tiles (10 tilings, 4-D)", _agent_step_loop(tiled, states, steps)),
            ("  same, featurize=map.encode (Python)", _agent_step_loop(python_tiles, states, steps // 5))]
    lines = []
    for name, run in runs:
        run()  # warm-up: compile or load from the cache
        lines.append((name, measure_rates(run, repeats=repeats, timer=time.thread_time)))
    return lines


def print_step_overhead(lines) -> None:
    width = max(len(name) for name, _ in lines)
    print(f"\n{'per step (thread CPU time)':<{width}}  {'µs (best)':>10}  {'µs (median)':>12}  "
          f"target ≤ {STEP_TARGET_US:g} µs")
    for name, rates in lines:
        print(f"{name:<{width}}  {1e6 / rates.best:10.2f}  {1e6 / rates.median:12.2f}")


def spread(processes: list[dict[str, Rates]]) -> list[tuple[str, float, float, float, int]]:
    """Per line over the processes: ``(name, lowest, median, highest fastest-repeat rate, processes at the
    target or above)`` (the count is −1 for a line without a target)."""
    rows = []
    for name in processes[0]:
        best = [p[name].best for p in processes]
        target = PER_CORE_TARGETS.get(name)
        at_target = -1 if target is None else sum(rate >= target for rate in best)
        rows.append((name, min(best), statistics.median(best), max(best), at_target))
    return rows


# --------------------------------------------------------------------------- GARL evaluation (§4.1.5)

GARL_TARGETS = {"lcbp": 20e6, "pcbp": 20e6, "ebp": 5e6}
"""Cart-pole evaluation steps/s on one core that the GARL lines aim at (and ≥ 100× the Gymnasium loop)."""
GARL_GAIN = (0.5, 1.0, 20.0, 3.0)  # a linear gain that balances the cart-pole from near the upright state


EBP_BOX = np.array([0.5, 0.5, 0.05, 0.5])  # the benchmark's exemplars: uniform in ± this box around upright


def garl_policies(n_policies: int = 8, n_exemplars: int = 100, seed: int = 0) -> dict[str, np.ndarray]:
    """Balancing LCBP, PCBP and EBP-100 populations for the cart-pole (so episodes last): the gain
    :data:`GARL_GAIN` perturbed by ±5 %; the same gain as the linear terms of Eq. (4.3); exemplars uniform in
    ±:data:`EBP_BOX` labelled with that gain's action (evaluated with the distance scaled by the box)."""
    from amrls.evolution.policies import polynomial_terms

    rng = np.random.default_rng(seed)
    gains = np.array(GARL_GAIN) * rng.uniform(0.95, 1.05, (n_policies, 4))
    pcbp = np.zeros((n_policies, 15))
    pcbp[:, [1, 3, 8, 10]] = gains  # x, ẋ, θ, θ̇ in Eq. (4.3)
    assert polynomial_terms(np.array([1.0, 2.0, 3.0, 4.0]), np.zeros(15)) == 15
    states = rng.uniform(-1, 1, (n_policies, n_exemplars, 4)) * EBP_BOX
    actions = (np.einsum("pei,pi->pe", states, gains) > 0).astype(float)
    ebp = np.concatenate([states, actions[..., None]], axis=2).reshape(n_policies, -1)
    return {"lcbp": gains, "pcbp": pcbp, "ebp": ebp}


def python_policy(kind: str, genome, scale=None):
    """A plain-Python (NumPy) twin of a GARL policy, ``obs -> action``, as a user without the compiled evaluator
    would write it: Eq. (4.2)'s ``sign(k·obs)``, Eq. (4.3)'s 15 terms then their dot product, or the nearest
    exemplar by ``numpy.argmin`` over the scaled squared distances (two actions, four variables)."""
    genome = np.asarray(genome, dtype=float)
    if kind == "lcbp":
        return lambda obs: 1 if float(genome @ obs) > 0 else 0
    if kind == "pcbp":
        def pcbp(obs):
            x, x_dot, theta, theta_dot = (float(v) for v in obs)
            terms = np.array([1.0, x, x * x, x_dot, x_dot * x_dot, x * x_dot, x * x * x_dot, x * x_dot * x_dot, theta,
                              theta * theta, theta_dot, theta_dot * theta_dot, theta * theta_dot,
                              theta * theta * theta_dot, theta * theta_dot * theta_dot])
            return 1 if float(genome @ terms) > 0 else 0
        return pcbp
    exemplars = genome.reshape(-1, 5)
    scale = np.ones(4) if scale is None else np.asarray(scale, dtype=float)
    states, actions = exemplars[:, :4] * scale, exemplars[:, 4].astype(int)
    return lambda obs: int(actions[np.argmin(((states - np.asarray(obs, dtype=float) * scale) ** 2).sum(axis=1))])


def gymnasium_policy_loop(policy, steps: int) -> int:
    """The plain-Python reference: ``policy(obs) -> action`` (:func:`python_policy`) stepping Gymnasium's
    ``CartPole-v1`` for ``steps`` steps (resetting when an episode ends); returns the steps taken."""
    import gymnasium as gym

    env = gym.make("CartPole-v1")
    obs, _ = env.reset(seed=0)
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    return steps


def garl_lines(quick: bool = False) -> list[tuple[str, Rates, Rates]]:
    """The GARL evaluation lines: for LCBP, PCBP and EBP-100 cart-pole populations, ``(name, wall-clock rates,
    CPU-time rates)`` of the plain-Python loop of the first policy through Gymnasium (the reference the
    compiled line is measured against), then of the compiled evaluator on one core."""
    import time

    from amrls.envs import get_task
    from amrls.evolution.evaluate import evaluate_population

    task = get_task("cartpole").make()
    policies = garl_policies()
    start = np.zeros((1, 4))
    scale = 1.0 / (2 * EBP_BOX)
    reference_steps = 5_000 if quick else 50_000
    lines = []
    for kind, genomes in policies.items():
        label = "EBP-100" if kind == "ebp" else kind.upper()
        policy = python_policy(kind, genomes[0], scale)
        lines.append((f"reference: {label} through Gymnasium CartPole-v1, plain Python",
                      measure_rates(lambda: gymnasium_policy_loop(policy, reference_steps), repeats=3),
                      measure_rates(lambda: gymnasium_policy_loop(policy, reference_steps), repeats=1,
                                    timer=time.process_time)))
        max_steps = (20_000 if quick else 400_000) // (5 if kind == "ebp" else 1)
        evaluate_population(task, kind, genomes, start, max_steps=10, scale=scale, jobs=1)  # compile / load

        def go(kind=kind, genomes=genomes, max_steps=max_steps):
            _, steps = evaluate_population(task, kind, genomes, start, max_steps=max_steps, scale=scale, jobs=1)
            assert (steps == max_steps).all()  # every policy balanced: the rate is of long episodes
            return int(steps.sum())

        lines.append((f"GARL {label} evaluation, {len(genomes)} policies, 1 core", measure_rates(go),
                      measure_rates(go, timer=time.process_time)))
    return lines


def altitude_garl_line(quick: bool = False, n_policies: int = 8, n_exemplars: int = 100
                       ) -> tuple[str, Rates, Rates]:
    """GARL evaluation of EBP-100 policies on the 747 altitude task (§4.2.2): ``(name, wall, CPU-time rates)``
    on one core. The exemplars are uniform in the task's limits (§4.1.2), all but one with δ_e = 0 so that
    the aircraft (statically stable) stays inside its limits; the 40-s deadline is lifted so that every
    episode lasts its ``max_steps`` — the rate is of the nearest-exemplar search over 5 variables and the
    5 × 5 Euler step, whatever the actions."""
    import time

    from amrls.envs import altitude, get_task
    from amrls.evolution.evaluate import evaluate_population

    task = get_task(altitude.NAME).make(reach_time=1e9)
    limits = altitude.state_limits(task.params)
    rng = np.random.default_rng(0)
    states = rng.uniform(-1, 1, (n_policies, n_exemplars, altitude.OBS_SIZE)) * limits
    actions = np.full((n_policies, n_exemplars, 1), float(altitude.NEUTRAL))
    actions[:, 0] = altitude.NEUTRAL + 1  # one exemplar of another action: the search cannot stop early
    genomes = np.concatenate([states, actions], axis=2).reshape(n_policies, -1)
    start = np.zeros((1, altitude.STATE_SIZE))
    start[0, 4] = altitude.H0
    scale = 1.0 / (2 * limits)
    max_steps = 10_000 if quick else 100_000
    evaluate_population(task, "ebp", genomes, start, max_steps=10, scale=scale, jobs=1)  # compile / load

    def go():
        _, steps = evaluate_population(task, "ebp", genomes, start, max_steps=max_steps, scale=scale, jobs=1)
        assert (steps == max_steps).all()  # no policy failed: the rate is of long episodes
        return int(steps.sum())

    return (f"GARL EBP-{n_exemplars} evaluation, altitude, {n_policies} policies, 1 core", measure_rates(go),
            measure_rates(go, timer=time.process_time))


def print_garl_lines(quick: bool = False) -> list[tuple[str, Rates, Rates]]:
    """Print :func:`garl_lines` with the targets: cart-pole steps/s (wall clock: fastest and median repeat; CPU
    time: fastest), the ratio to the plain-Python loop of the same policies (the line above it) and to the
    LCBP loop, the cheapest policy in Python."""
    lines = garl_lines(quick)
    lcbp_reference = lines[0][1].best
    width = max(len(name) for name, _, _ in lines)
    print(f"\n{'GARL evaluation (cart-pole)':<{width}}  {'steps/s':>12}  {'median':>12}  {'CPU-time':>12}  "
          f"{'× Python':>8}  {'× LCBP loop':>11}  target")
    reference = lcbp_reference
    for name, wall, cpu in lines:
        if name.startswith("reference"):
            reference = wall.best
            print(f"{name:<{width}}  {wall.best:12,.0f}  {wall.median:12,.0f}  {cpu.best:12,.0f}")
            continue
        kind = next(k for k in GARL_TARGETS if k.upper() in name.upper())
        print(f"{name:<{width}}  {wall.best:12,.0f}  {wall.median:12,.0f}  {cpu.best:12,.0f}  "
              f"{wall.best / reference:8.0f}  {wall.best / lcbp_reference:11.0f}  "
              f"≥ {GARL_TARGETS[kind] / 1e6:g} M and ≥ 100× Python")
    name, wall, cpu = altitude_garl_line(quick)  # the 747 altitude task (§4.2.2): no target, no Gymnasium twin
    print(f"{name:<{width}}  {wall.best:12,.0f}  {wall.median:12,.0f}  {cpu.best:12,.0f}")
    return lines + [(name, wall, cpu)]
