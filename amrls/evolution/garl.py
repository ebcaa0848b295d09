"""The improved GARL loop of §4.1.1 (Fig. 4.1) over a fitness landscape.

Per generation:

1. *Couple*: the ``N_c`` chromosomes (``N_c`` even) are paired at random into
   ``N_c/2`` families; in each, the first is the father, the second the mother.
2. *Form a family*: ``N_children`` children per family by crossover
   (Eqs. 4.4–4.6) and mutation (Eq. 4.7 and §4.1.4; the readings are in
   :mod:`amrls.evolution.operators`).
3. *Evaluate* every child (the parents' fitness is kept while the start states
   stay the same, and recomputed when they are drawn afresh).
4. *Select* and *replace*: the two fittest of each family (parents and
   children; ties to the earlier member, parents first) become its parents
   in the population pool.

until a stopping rule holds: ``generations`` done, the best fitness at or
above ``target_fitness``, ``time_limit`` seconds of wall time, or
``max_evaluations`` episodes evaluated.

The landscape (:class:`TaskLandscape` for a registered task, evaluated by
the compiled loop of :mod:`amrls.evolution.evaluate`;
:class:`GymLandscape` for a Gymnasium env with a Box observation and
discrete actions, stepped in Python and much slower) gives the policy sizes,
the exemplar ranges and the evaluation. Random numbers: generation ``g`` of
a run draws from ``numpy.random.default_rng([seed, stream, g])`` (generation
0 is the initial population and the start states), and nothing random
happens inside the evaluation, so a run is a function of (seed, stream,
settings) alone — not of ``jobs``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from amrls.envs.protocol import Task, get_task, reset_once, step_once
from amrls.evolution.evaluate import default_fitness, evaluate_population
from amrls.evolution.operators import (
    MUTATION_BASE,
    MUTATION_SIZE,
    cbp_crossover,
    cbp_mutate,
    crossover_rate,
    ebp_crossover,
    ebp_mutate,
    mutation_rate,
)
from amrls.evolution.policies import BOXES, EBP, KIND_NAMES, LCBP, PCBP, genome_size, kind_code, linear_terms
from amrls.utils.memory import require_memory

DEFAULT_RANGE = 1.0
"""Half-width of an exemplar range where the task's observation bound is infinite (a velocity)."""


def _is_int(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, np.integer))


MAXIMA = {"population": 1_000_000, "children": 10_000, "generations": 1_000_000, "n_exemplars": 1_000_000,
          "n_starts": 1_000_000, "max_steps": 100_000_000}
"""The largest value of each count of :class:`GARLConfig`: far above any search of the text, low enough that a
typo cannot start a search that never ends; the memory a search needs is checked too (:func:`garl`)."""


@dataclass(frozen=True)
class GARLConfig:
    """Settings of one GARL run (§4.1; defaults: N_c around 50, N_g = 100, as §4.1.2 says).

    ``init_scale``: CBP coefficients start uniform in ``±init_scale`` (the
    text gives no range); PCBP's constant and higher-order terms in
    ``±init_scale·nonlinear_scale``. Table 4.1's PCBP learned nothing from
    ±1 for all 15 terms (0 of 100 test states, 6-run pilot) and 37.5 with the
    higher-order terms in ±0.01 (``docs/evolution.md``): a random cubic
    policy almost never balances, a nearly linear one often does. ``n_starts`` start states per evaluation, drawn once
    (``resample_starts=False``) or every generation; ``max_steps`` the
    episode cap (Eq. 4.10's success: 100,000). ``mutation_base`` is Eq. 4.7's
    0.1 and ``mutation_size`` the CBP mutation's ±5 %.
    """

    population: int = 50
    children: int = 4
    generations: int = 100
    n_exemplars: int = 100
    init_scale: float = 1.0
    nonlinear_scale: float = 0.01
    n_starts: int = 1
    resample_starts: bool = False
    max_steps: int = 100_000
    mutation_base: float = MUTATION_BASE
    mutation_size: float = MUTATION_SIZE
    target_fitness: float | None = None
    time_limit: float | None = None
    max_evaluations: int | None = None

    def __post_init__(self):
        def counted(value, low, name, shown=None):  # an integer in [low, MAXIMA[name]]: 10**12 is refused at once
            return (_is_int(value) and low <= value <= MAXIMA[name],
                    f"{shown or name} must be an integer in [{low}, {MAXIMA[name]:,}], got {value!r}")

        checks = [
            (_is_int(self.population) and 2 <= self.population <= MAXIMA["population"] and self.population % 2 == 0,
             f"population N_c must be an even integer in [2, {MAXIMA['population']:,}], got {self.population!r}"),
            counted(self.children, 1, "children"),
            counted(self.generations, 1, "generations"),
            counted(self.n_exemplars, 1, "n_exemplars", "n_exemplars N_g"),
            counted(self.n_starts, 1, "n_starts"),
            counted(self.max_steps, 1, "max_steps"),
            (_finite(self.init_scale) and self.init_scale > 0, f"init_scale must be > 0, got {self.init_scale!r}"),
            (_finite(self.nonlinear_scale) and self.nonlinear_scale > 0,
             f"nonlinear_scale must be > 0, got {self.nonlinear_scale!r}"),
            (_finite(self.mutation_base) and 0 <= self.mutation_base <= 1,
             f"mutation_base (Eq. 4.7's 0.1) must be a rate in [0, 1], got {self.mutation_base!r}"),
            (_finite(self.mutation_size) and self.mutation_size >= 0,
             f"mutation_size must be ≥ 0, got {self.mutation_size!r}"),
            (self.time_limit is None or (_finite(self.time_limit) and self.time_limit > 0),
             f"time_limit must be > 0 seconds, got {self.time_limit!r}"),
            (self.max_evaluations is None or (_is_int(self.max_evaluations) and self.max_evaluations >= 1),
             f"max_evaluations must be an integer ≥ 1, got {self.max_evaluations!r}"),
            (self.target_fitness is None or _finite(self.target_fitness),
             f"target_fitness must be a finite number, got {self.target_fitness!r}"),
        ]
        for ok, message in checks:
            if not ok:
                raise ValueError(message)


def _finite(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)


class TaskLandscape:
    """A registered task as GARL's fitness landscape: the population × start states in one compiled call.

    ``start_ranges`` ``(low, high)``: start states uniform in that box (task
    state variables); default: the task's own start (``initial``, e.g. the
    cart-pole's zero state). ``exemplar_ranges``: the box EBP exemplars are
    drawn in (R_limit of §4.1.2) and whose widths scale the exemplar distance;
    default: the task's observation bounds, ``±DEFAULT_RANGE`` where a bound
    is infinite. ``fitness``/``fit_params``: a compiled fitness function
    (:mod:`amrls.evolution.evaluate`), default Eq. (4.10) for a balancing task;
    ``step_value`` what an episode's return sums (default the task's reward;
    :func:`~amrls.evolution.evaluate.error_reward` with ``return_fitness`` is Eq. 4.1).
    ``starts``: fixed start states ``(n, state size)``, used by every evaluation instead of drawn ones (then
    ``GARLConfig.n_starts`` must be ``n``).
    """

    def __init__(self, task: str | Task, *, start_ranges=None, exemplar_ranges=None, fitness=None, fit_params=None,
                 step_value=None, jobs: int | None = None, starts=None):
        self.task = task if isinstance(task, Task) else get_task(task).make()
        info = self.task.info
        self.name = info.name
        self.obs_size, self.state_size, self.n_actions = info.obs_size, info.state_size, info.n_actions
        self.start_ranges = None if start_ranges is None else _ranges(start_ranges, info.state_size, "start_ranges")
        if starts is not None:
            starts = np.array(starts, dtype=np.float64, ndmin=2)
            if starts.shape[1:] != (info.state_size,) or not np.isfinite(starts).all():
                raise ValueError(f"starts must be finite start states of {info.state_size} numbers each "
                                 f"(the task's state), got shape {starts.shape}")
        self.starts = starts
        if exemplar_ranges is None:
            low, high = info.observation_bounds(self.task)
            low = np.where(np.isfinite(low), low, -DEFAULT_RANGE)
            high = np.where(np.isfinite(high), high, DEFAULT_RANGE)
            exemplar_ranges = (low, high)
        self.exemplar_ranges = _ranges(exemplar_ranges, info.obs_size, "exemplar_ranges")
        if fitness is None:
            fitness, default_params = default_fitness(self.task)
            fit_params = default_params if fit_params is None else fit_params
        self.fitness, self.fit_params, self.step_value = fitness, fit_params, step_value
        self.jobs = jobs
        self._n_draws = int(info.module.initial_draws(self.task.params))

    @property
    def scale(self) -> np.ndarray:
        """The EBP distance scaling: 1 / the width of each exemplar range."""
        low, high = self.exemplar_ranges
        return 1.0 / (high - low)

    def draw_starts(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` start states: the fixed ``starts``, else uniform in ``start_ranges``, else the task's ``initial``
        of ``rng``'s uniforms."""
        if self.starts is not None:
            if n != len(self.starts):
                raise ValueError(f"the landscape has {len(self.starts)} fixed start states; set n_starts to "
                                 f"{len(self.starts)}, not {n}")
            return self.starts.copy()
        if self.start_ranges is not None:
            low, high = self.start_ranges
            return low + (high - low) * rng.random((n, self.state_size))
        starts = np.empty((n, self.state_size))
        obs = np.empty(self.obs_size)
        for i in range(n):
            reset_once(self.task, rng.random(self._n_draws), starts[i], obs)
        return starts

    def evaluate(self, kind, genomes, starts, max_steps) -> np.ndarray:
        """Mean fitness over ``starts`` of every genome."""
        fitness, _ = evaluate_population(self.task, kind, genomes, starts, max_steps=max_steps, scale=self.scale,
                                         fitness=self.fitness, fit_params=self.fit_params,
                                         step_value=self.step_value, jobs=self.jobs)
        return fitness.mean(axis=1)

    def step_function(self):
        """One task step from an exemplar's state, for the TD-like EBP mutation (None if obs ≠ state)."""
        if self.obs_size != self.state_size:
            return None
        task, nxt, obs = self.task, np.empty(self.state_size), np.empty(self.obs_size)

        def step(state, action):
            step_once(task, state, action, nxt, obs)
            return obs

        return step

    def describe(self) -> dict:
        return {"kind": "task", "task": self.name, "params": self.task.params.tolist()}


def _ranges(ranges, size, what):
    try:
        low, high = (np.asarray(r, dtype=np.float64).reshape(-1) for r in ranges)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be (low, high), two sequences of {size} numbers") from None
    if low.shape != (size,) or high.shape != (size,) or not (np.isfinite(low).all() and np.isfinite(high).all()):
        raise ValueError(f"{what} must be (low, high), two sequences of {size} finite numbers")
    if not (high > low).all():
        raise ValueError(f"{what}: every high must exceed its low")
    return low, high


class GymLandscape:
    """A Gymnasium env with a Box observation and discrete actions, stepped in Python (slow: one Python call per
    policy and step). Start states are the env's resets, seeded from the generation's stream; the fitness is the
    episode return; exemplar ranges as in :class:`TaskLandscape` (from the observation space)."""

    def __init__(self, env_id: str, *, exemplar_ranges=None, **make_kwargs):
        import gymnasium as gym

        from amrls.training import make_env

        self.env = make_env(env_id, **make_kwargs) if make_kwargs else make_env(env_id)
        obs, act = self.env.observation_space, self.env.action_space
        if not isinstance(obs, gym.spaces.Box) or not isinstance(act, gym.spaces.Discrete):
            raise ValueError(f"GARL on a Gymnasium env needs a Box observation and Discrete actions; {env_id} has "
                             f"{obs} and {act}")
        self.name = env_id
        self.obs_size, self.n_actions = int(np.prod(obs.shape)), int(act.n)
        if exemplar_ranges is None:
            low, high = obs.low.reshape(-1).astype(float), obs.high.reshape(-1).astype(float)
            exemplar_ranges = (np.where(np.isfinite(low) & (np.abs(low) < 1e30), low, -DEFAULT_RANGE),
                               np.where(np.isfinite(high) & (np.abs(high) < 1e30), high, DEFAULT_RANGE))
        self.exemplar_ranges = _ranges(exemplar_ranges, self.obs_size, "exemplar_ranges")

    @property
    def scale(self) -> np.ndarray:
        low, high = self.exemplar_ranges
        return 1.0 / (high - low)

    def draw_starts(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Reset seeds (one per start state)."""
        return rng.integers(0, 2**31 - 1, size=n)

    def evaluate(self, kind, genomes, starts, max_steps) -> np.ndarray:
        from amrls.evolution.policies import policy_action, n_terms

        code, scale = kind_code(kind), self.scale
        work = np.empty(max(n_terms(self.obs_size), 1))
        out = np.zeros(len(genomes))
        for p, genome in enumerate(np.atleast_2d(genomes)):
            genome = np.ascontiguousarray(genome, dtype=np.float64)
            total = 0.0
            for seed in starts:
                obs, _ = self.env.reset(seed=int(seed))
                for _ in range(max_steps):
                    o = np.ascontiguousarray(obs, dtype=np.float64).reshape(-1)
                    obs, reward, terminated, truncated, _ = self.env.step(
                        policy_action(code, genome, o, scale, self.n_actions, work))
                    total += float(reward)
                    if terminated or truncated:
                        break
            out[p] = total / len(starts)
        return out

    def step_function(self):
        return None

    def describe(self) -> dict:
        return {"kind": "gymnasium", "env": self.name}


@dataclass
class GARLResult:
    """What a GARL run produced: the final population, its fitness, the best policy, the history per generation
    (``(generation, best, mean, evaluations so far)``) and why it stopped."""

    kind: str
    best: np.ndarray
    best_fitness: float
    population: np.ndarray
    fitness: np.ndarray
    history: list = field(default_factory=list)
    evaluations: int = 0
    generations: int = 0
    stopped: str = ""
    starts: np.ndarray | None = None


def initial_population(kind, landscape, config: GARLConfig, rng: np.random.Generator) -> np.ndarray:
    """§4.1.2: EBP exemplars uniform in the exemplar ranges with random actions; CBP coefficients uniform in
    ``±init_scale``, PCBP's constant and higher-order terms shrunk by ``nonlinear_scale``."""
    code = kind_code(kind)
    size = genome_size(code, landscape.obs_size, landscape.n_actions, config.n_exemplars)
    if code == EBP:
        low, high = landscape.exemplar_ranges
        pop = np.empty((config.population, config.n_exemplars, landscape.obs_size + 1))
        pop[..., :-1] = low + (high - low) * rng.random((config.population, config.n_exemplars, landscape.obs_size))
        pop[..., -1] = rng.integers(landscape.n_actions, size=(config.population, config.n_exemplars))
        return pop.reshape(config.population, size)
    population = rng.uniform(-config.init_scale, config.init_scale, size=(config.population, size))
    if code == PCBP:
        population *= _pcbp_shrink(size, landscape.obs_size, landscape.n_actions, config)
    return population


def _pcbp_shrink(size: int, obs_size: int, n_actions: int, config: GARLConfig) -> np.ndarray:
    """Per coefficient of a PCBP genome: 1 for the first-order terms, ``nonlinear_scale`` for the others."""
    shrink = np.full(size, config.nonlinear_scale)
    shrink[linear_terms(obs_size, n_actions)] = 1.0
    return shrink


def initial_distribution(kind, obs_size: int, n_actions: int, config: GARLConfig = GARLConfig()
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Centre and per-coordinate standard deviation of :func:`initial_population`'s CBP genomes.

    Coordinate i is uniform in ``±w_i`` (``w_i = init_scale``, times ``nonlinear_scale`` for PCBP's constant
    and higher-order terms), so the centre is 0 and the standard deviation ``w_i/√3``: the start another
    search (CMA-ES in Table 4.1) is given so that it begins where GARL does. EBP genomes (exemplars and
    actions) are no such vector: a ``ValueError``.
    """
    code = kind_code(kind)
    if code not in (LCBP, PCBP):
        raise ValueError(f"only CBP genomes (lcbp, pcbp) have a centre and a scale, not {kind!r}")
    size = genome_size(code, obs_size, n_actions)
    width = np.full(size, float(config.init_scale))
    if code == PCBP:
        width *= _pcbp_shrink(size, obs_size, n_actions, config)
    return np.zeros(size), width / math.sqrt(3.0)


def generation_rng(seed: int, stream: int, generation: int) -> np.random.Generator:
    """The stream of one generation of one run (module docstring)."""
    return np.random.default_rng([int(seed), int(stream), int(generation)])


def garl(landscape, kind, config: GARLConfig = GARLConfig(), *, seed: int = 0, stream: int = 0,  # noqa: C901  (§4.1's loop, read top to bottom)
         progress: Callable[[int, float, float, int], None] | None = None) -> GARLResult:
    """Run the improved GARL of §4.1.1 (module docstring) with policies of ``kind`` (``"ebp"``, ``"lcbp"``,
    ``"pcbp"``) on ``landscape`` (a :class:`TaskLandscape`, a :class:`GymLandscape`, or a task name).

    ``progress(generation, best, mean, evaluations)`` is called after the initial population and after every
    generation. An evaluation is one episode (one policy from one start state).
    """
    if isinstance(landscape, (str, Task)):
        landscape = TaskLandscape(landscape)
    code = kind_code(kind)
    if code == BOXES:
        raise ValueError("GARL searches ebp, lcbp or pcbp policies")
    for name, value in (("seed", seed), ("stream", stream)):
        if not _is_int(value) or value < 0:
            raise ValueError(f"{name} must be an integer ≥ 0, got {value!r}")
    size = genome_size(code, landscape.obs_size, landscape.n_actions, config.n_exemplars)
    # The population twice (EBP draws it, then fills it), every family's children, and the start states.
    require_memory(8 * (size * config.population * (2 + config.children / 2) + config.n_starts * landscape.obs_size),
                   f"GARL's population ({config.population:,} policies of {size:,} numbers, {config.children:,} "
                   f"children per family, {config.n_starts:,} start states)")
    clock = time.perf_counter()
    rng = generation_rng(seed, stream, 0)
    population = initial_population(code, landscape, config, rng)
    starts = landscape.draw_starts(config.n_starts, rng)
    fitness = landscape.evaluate(code, population, starts, config.max_steps)
    evaluations = population.shape[0] * config.n_starts
    history = [(0, float(fitness.max()), float(fitness.mean()), evaluations)]
    if progress:
        progress(*history[-1])
    width = landscape.obs_size + 1
    step = landscape.step_function() if code == EBP else None
    low, high = landscape.exemplar_ranges

    def fresh(r):
        return np.concatenate([low + (high - low) * r.random(landscape.obs_size), [float(r.integers(landscape.n_actions))]])

    n_families = config.population // 2
    generation, stopped = 0, ""
    while True:
        stopped = _stop_reason(config, generation, float(fitness.max()), time.perf_counter() - clock, evaluations)
        if stopped:
            break
        generation += 1
        rng = generation_rng(seed, stream, generation)
        if config.resample_starts:
            starts = landscape.draw_starts(config.n_starts, rng)
            fitness = landscape.evaluate(code, population, starts, config.max_steps)
            evaluations += population.shape[0] * config.n_starts
        families = rng.permutation(config.population).reshape(n_families, 2)  # (1) couple
        children = np.empty((n_families, config.children, population.shape[1]))
        for f, (father, mother) in enumerate(families):  # (2a) crossover
            r_c = crossover_rate(fitness[father], fitness[mother])
            for c in range(config.children):
                if code == EBP:
                    children[f, c] = ebp_crossover(population[father], population[mother], r_c, width, rng, fresh)
                else:
                    children[f, c] = cbp_crossover(population[father], population[mother], r_c, rng)
        flat = children.reshape(-1, population.shape[1])
        # Eq. (4.7) reads the fitness of a family's children, so they are evaluated before the mutation and the
        # mutated ones again after it. A family of one child has a spread of 0, so the rate is the base whatever
        # the child's fitness: its first evaluation would be thrown away whenever it is mutated, and is skipped
        # (the same random draws, fewer episodes spent).
        rate_reads_fitness = config.children > 1
        child_fitness = np.zeros((n_families, config.children))
        if rate_reads_fitness:
            child_fitness[:] = landscape.evaluate(code, flat, starts, config.max_steps).reshape(child_fitness.shape)
            evaluations += flat.shape[0] * config.n_starts
        mutated = []
        for f in range(n_families):  # (2a) mutation, at the rate of Eq. (4.7)
            best, mean = child_fitness[f].max(), child_fitness[f].mean()
            for c in range(config.children):
                if rng.random() < mutation_rate(child_fitness[f, c], best, mean, config.mutation_base):
                    if code == EBP:
                        ebp_mutate(children[f, c], width, landscape.scale, rng, step, landscape.n_actions)
                    else:
                        cbp_mutate(children[f, c], rng, config.mutation_size)
                    mutated.append(f * config.children + c)
        again = mutated if rate_reads_fitness else list(range(flat.shape[0]))
        if again:  # (2b) evaluate the mutated children again (one child a family: every child, once)
            child_fitness.reshape(-1)[again] = landscape.evaluate(code, flat[again], starts, config.max_steps)
            evaluations += len(again) * config.n_starts
        for f, (father, mother) in enumerate(families):  # (2c) select, (2d) replace
            members = np.concatenate([population[[father, mother]], children[f]])
            member_fitness = np.concatenate([fitness[[father, mother]], child_fitness[f]])
            top = np.argsort(-member_fitness, kind="stable")[:2]
            population[[father, mother]] = members[top]
            fitness[[father, mother]] = member_fitness[top]
        history.append((generation, float(fitness.max()), float(fitness.mean()), evaluations))
        if progress:
            progress(*history[-1])
    best = int(np.argmax(fitness))
    return GARLResult(KIND_NAMES[code], population[best].copy(), float(fitness[best]), population, fitness, history,
                      evaluations, generation, stopped, starts)


def _stop_reason(config: GARLConfig, generation: int, best: float, elapsed: float, evaluations: int) -> str:
    if config.target_fitness is not None and best >= config.target_fitness:
        return "target fitness"
    if generation >= config.generations:
        return "generations"
    if config.time_limit is not None and elapsed >= config.time_limit:
        return "time limit"
    if config.max_evaluations is not None and evaluations >= config.max_evaluations:
        return "evaluations"
    return ""


__all__: Sequence[str] = ("GARLConfig", "GARLResult", "GymLandscape", "TaskLandscape", "garl", "generation_rng",
                          "initial_distribution", "initial_population")
