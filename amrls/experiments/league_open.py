"""The open league: AMRLS on tasks the dissertation never uses, with learners a user would pick.

The dissertation's league (:mod:`amrls.experiments.league`) measures AMRLS on
the settings it was designed on. A user brings other tasks and other
learners, with settings from a textbook, and asks whether the ensemble is at
least as good as the best of them. This league asks it on eight Gymnasium
tasks with discrete actions (:data:`TASKS`: tabular and tile-coded,
deterministic and stochastic, short and long episodes), each with the member
sets a user would build (:func:`member_sets`: a λ sweep, mixed algorithms and,
where there are features, mixed feature maps), under a grid of rules × weight
methods (:data:`RULES` × :data:`METHODS`: adding a weight method to the
league is adding its name to :data:`METHODS`), and against searching at equal
environment steps: successive halving (:func:`amrls.selection.successive_halving`)
and "each member on 1/m of the steps, keep the best".

The settings were written down before any run, and are the same for every
member and task (docs/ensemble-quality.md, "The open league"): α = 0.1
(tabular; 0.1 / tilings with tile coding, Sutton & Barto §9.5.4), γ = 0.99,
ε-greedy with a constant ε = 0.1, accumulating traces; nothing is tuned to
the ensemble.

Runs are measured in environment steps (:data:`OpenTask.budget`): every
condition — a member, an AMRLS, a search — learns until it has used the
task's budget (the episode that crosses it is finished). The metrics are
costs, lower is better: the task's largest return (:data:`OpenTask.bound`)
minus the return, per episode over the whole run and over its last 20 %, and
for the final greedy policy (mean over :data:`OpenTask.greedy_episodes` on its
own stream, :mod:`amrls.runner.budget`).

Where each task runs: FrozenLake, Taxi and CliffWalking in the compiled loop on
Gymnasium's own transition tables (:class:`~amrls.runner.budget.TabularMDP`);
CartPole-v1 as amrls's cart-pole task with CartPole-v1's settings (random
start in ±0.05, +1 per step including the last, 500 steps) — with one
difference: amrls integrates with the dissertation's semi-implicit Euler,
Gymnasium's CartPole-v1 by default with explicit Euler (with
``kinematics_integrator = "semi-implicit euler"`` the two agree step for step,
``tests/test_cartpole.py``); Blackjack-v1 through
Gymnasium's own ``step`` (the step-at-a-time path of :mod:`amrls.training`),
its Tuple observation numbered as one tabular index (:class:`amrls.spaces.DiscreteProduct`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache, partial

import numpy as np

from amrls.ensemble import EnsembleSpec
from amrls.experiments import league
from amrls.experiments.base import Experiment, Study, condition_stream, format_number
from amrls.exploration import ExplorationSpec
from amrls.features.maps import FeatureMap
from amrls.learners import LearnerSpec
from amrls.runner.budget import (BudgetRecords, TabularMDP, greedy_control, greedy_stream, greedy_tabular,
                                 member_view, run_control_budget, run_tabular)
from amrls.weights import WeightSpec

ALPHA = 0.1
GAMMA = 0.99
EPSILON = 0.1
LAMBDAS = (0.0, 0.5, 0.9)
MIXED_LAMBDA = 0.5
EXPLORATION = ExplorationSpec("epsilon_greedy", start=EPSILON, end=EPSILON)
RULES = ("wmv", "wbc", "wnqv")
METHODS = ("fixed", "accumulative", "reward_credit", "hedge", "ucb")
"""The weight methods of the grid: a new method joins the league by its name here."""
HALVING = "successive halving"
SEARCH = "search 1/m"
SEARCHES = {HALVING: dict(search_share=0.5, eta=2), SEARCH: dict(search_share=1.0, eta=3)}
"""The rivals at equal steps (:func:`amrls.selection.successive_halving`'s options): successive halving with half
the budget for the search; and one round of 1/m each (η = m = 3), the best kept, nothing left over."""
DEFAULT_RUNS = 20


@dataclass(frozen=True)
class OpenTask:
    """A task of the open league: how it runs (``kind``: ``tabular``, ``control`` or ``gym``), its step budget,
    its largest return ``bound`` (cost = bound − return) and ``floor`` (the ratios' floor, see
    :func:`amrls.experiments.league.ratio`)."""

    id: str
    title: str
    kind: str
    env_id: str
    kwargs: tuple = ()
    budget: int = 100_000
    max_episodes: int = 20_000
    cap: int = 0
    bound: float = 0.0
    floor: float = 1.0
    greedy_episodes: int = 100


CARTPOLE_V1 = (("random_start", 1.0), ("balanced_reward", 1.0), ("failure_reward", 1.0))
"""amrls's cart-pole with Gymnasium CartPole-v1's start and rewards (its 500 steps are the task's cap)."""
CARTPOLE_LOW = (-2.4, -3.0, -0.21, -3.5)
"""The box a user tiles for CartPole-v1 (its position and angle limits; velocities it rarely exceeds)."""

TASKS = {t.id: t for t in (
    OpenTask("frozenlake4", "FrozenLake-v1 4×4, slippery", "tabular", "FrozenLake-v1", budget=100_000,
             max_episodes=25_000, bound=1.0, floor=0.05, greedy_episodes=1000),
    OpenTask("frozenlake8", "FrozenLake-v1 8×8, slippery", "tabular", "FrozenLake8x8-v1", budget=200_000,
             max_episodes=40_000, bound=1.0, floor=0.05, greedy_episodes=1000),
    OpenTask("frozenlake4-det", "FrozenLake-v1 4×4, not slippery", "tabular", "FrozenLake-v1",
             (("is_slippery", False),), budget=20_000, max_episodes=10_000, bound=1.0, floor=0.05, greedy_episodes=10),
    OpenTask("taxi", "Taxi-v4", "tabular", "Taxi-v4", budget=200_000, max_episodes=25_000, bound=20.0,
             greedy_episodes=100),
    OpenTask("cliff", "CliffWalking-v1 (episodes cut at 1,000 steps)", "tabular", "CliffWalking-v1", budget=100_000,
             max_episodes=8_000, cap=1000, bound=0.0, greedy_episodes=10),
    OpenTask("cliff-slippery", "CliffWalking-v1, slippery (cut at 1,000 steps)", "tabular", "CliffWalking-v1",
             (("is_slippery", True),), budget=200_000, max_episodes=16_000, cap=1000, bound=0.0, greedy_episodes=100),
    OpenTask("blackjack", "Blackjack-v1 (Tuple observation flattened)", "gym", "Blackjack-v1", budget=5_000,
             max_episodes=5_000, cap=100, bound=1.0, floor=0.05, greedy_episodes=500),
    OpenTask("cartpole-v1", "CartPole-v1 (amrls's cart-pole: semi-implicit Euler), tile coding", "control", "cartpole",
             CARTPOLE_V1, budget=100_000, max_episodes=12_500, cap=500, bound=500.0, greedy_episodes=10),
)}


def tiles(n_tilings: int, n_partitions: int) -> FeatureMap:
    return FeatureMap.tiles(CARTPOLE_LOW, tuple(-x for x in CARTPOLE_LOW), n_partitions, n_tilings)


CARTPOLE_TILES = tiles(8, 8)
"""A user's first tile coding: 8 tilings of 8 partitions per variable."""
CARTPOLE_MAPS = (tiles(4, 6), tiles(8, 8), tiles(16, 4))
"""The mixed feature maps: coarse and few, the first one, many and coarse."""


def _learner(algorithm: str, lam: float = 0.0, alpha: float = ALPHA) -> LearnerSpec:
    if algorithm in ("q", "sarsa"):
        return LearnerSpec(algorithm, alpha=alpha, gamma=GAMMA)
    if algorithm == "ac_lambda":  # the critic at the actor's step size
        return LearnerSpec(algorithm, alpha=alpha, gamma=GAMMA, lam=lam, beta=alpha)
    return LearnerSpec(algorithm, alpha=alpha, gamma=GAMMA, lam=lam)


@dataclass(frozen=True)
class OpenSetting:
    """One task with one member set: the members' learners, labels and (on a control task) feature maps."""

    id: str
    title: str
    task: OpenTask
    learners: tuple[LearnerSpec, ...]
    labels: tuple[str, ...]
    maps: tuple[FeatureMap, ...] | None = None

    @property
    def metric(self) -> str:
        return f"{self.task.bound:g} − return per episode, whole run ({self.task.budget:,} steps)"

    @property
    def steady(self) -> str:
        return "the same over the last 20 % of the run's episodes"

    @property
    def greedy(self) -> str:
        return f"{self.task.bound:g} − mean return of the greedy policy, {self.task.greedy_episodes} episodes"

    @property
    def floor(self) -> float:
        return self.task.floor

    def metrics(self, rec) -> dict[str, np.ndarray]:
        cost = self.task.bound - rec.returns
        whole = np.array([cost[r, :n].mean() for r, n in enumerate(rec.episodes)])
        return {"whole": whole, "steady": league.mean_tail(cost, rec.episodes), "greedy": self.task.bound - rec.greedy}

    def pairs(self) -> list[tuple[str, str]]:
        return league.selection_grid(self.learners, RULES, METHODS, RULES)

    def ensemble(self, rule: str, method: str, members=None) -> EnsembleSpec:
        chosen = self.learners if members is None else tuple(self.learners[k] for k in members)
        return EnsembleSpec(chosen, rule=rule, weights=WeightSpec(method), exploration=EXPLORATION)

    def member_maps(self, members) -> tuple[FeatureMap, ...] | None:
        return None if self.maps is None else tuple(self.maps[k] for k in members)


def member_sets(task: OpenTask) -> list[OpenSetting]:
    """A user's member sets for ``task``: SARSA(λ) over :data:`LAMBDAS`; Q-learning, SARSA and actor-critic AC(λ)
    (λ = 0.5); and on the tile-coded task SARSA(λ = 0.5) on three tile codings (:data:`CARTPOLE_MAPS`)."""
    tiled = task.kind == "control"
    alpha = ALPHA / CARTPOLE_TILES.n_tilings if tiled else ALPHA
    maps3 = (CARTPOLE_TILES,) * 3 if tiled else None
    out = [OpenSetting(f"{task.id} lambda", f"{task.title}: SARSA(λ = 0, 0.5, 0.9)", task,
                       tuple(_learner("sarsa_lambda", lam, alpha) for lam in LAMBDAS),
                       tuple(f"λ={lam:g}" for lam in LAMBDAS), maps3),
           OpenSetting(f"{task.id} algorithms", f"{task.title}: Q-learning, SARSA, AC(λ = 0.5)", task,
                       tuple(_learner(a, MIXED_LAMBDA, alpha) for a in ("q", "sarsa", "ac_lambda")),
                       ("Q", "SARSA", "AC(λ)"), maps3)]
    if tiled:
        out.append(OpenSetting(f"{task.id} features", f"{task.title}: SARSA(λ = 0.5) on three tile codings", task,
                               tuple(_learner("sarsa_lambda", MIXED_LAMBDA, ALPHA / fm.n_tilings)
                                     for fm in CARTPOLE_MAPS),
                               tuple(f"{fm.n_tilings}×{fm.n_partitions}" for fm in CARTPOLE_MAPS), CARTPOLE_MAPS))
    return out


SETTINGS = {s.id: s for task in TASKS.values() for s in member_sets(task)}

# --------------------------------------------------------------------------- running a condition


@lru_cache(maxsize=None)
def _model(task: OpenTask):
    """The task's compiled model: a :class:`TabularMDP` or a control :class:`~amrls.envs.protocol.Task`."""
    from amrls.envs.protocol import get_task

    if task.kind == "tabular":
        return TabularMDP.from_gymnasium(task.env_id, cap=task.cap or None, **dict(task.kwargs))
    return get_task(task.env_id).make(**dict(task.kwargs))


class GymRun:
    """One run of ``spec`` on a Gymnasium task through :mod:`amrls.training`'s step-at-a-time path: the agent on
    run ``run``'s stream of ``(seed, stream)``, the environment seeded from it once."""

    def __init__(self, spec: EnsembleSpec, task: OpenTask, seed: int, stream: int, run: int):
        from amrls.ensemble import AMRLSAgent
        from amrls.spaces import DiscreteProduct
        from amrls.training import make_env
        from amrls.utils.rng import make_states

        self.env = make_env(task.env_id, **dict(task.kwargs))
        self.task, self.seed, self.stream, self.run = task, seed, stream, run
        # Blackjack's Tuple observation as one tabular index (row-major), the agent's own numbering of such spaces.
        product = DiscreteProduct.from_space(self.env.observation_space)
        self.agent = AMRLSAgent(spec, product.n, int(self.env.action_space.n), observation_product=product)
        self.agent.state.rng[0] = make_states(seed, 1, run, stream=stream)[0]  # run `run`'s stream, not seed 0's
        self.env_seed = int(make_states(seed, 1, run, stream=stream ^ 1)[0, 0] % (1 << 31))

    def advance(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        from amrls.training import play_episode

        out_steps, out_returns, used = [], [], 0
        while used < steps:
            seed = self.env_seed if self.agent.episode == 0 else None  # seeded once, then its own stream goes on
            n, total, _ = play_episode(self.env, self.agent, seed, self.task.cap, learn=True)
            out_steps.append(n)
            out_returns.append(total)
            used += n
        return np.array(out_steps, dtype=np.int64), np.array(out_returns)

    def greedy(self) -> float:
        from amrls.training import evaluate

        eval_seed = int(greedy_stream(self.seed, self.stream, self.run, 1)[0, 0] % (1 << 31))
        return evaluate(self.agent, self.env, self.task.greedy_episodes, seed=eval_seed,
                        max_steps=self.task.cap)["mean_return"]


class CompiledRun:
    """One run of ``spec`` on a compiled task, advanced a budget at a time (its state kept between calls)."""

    def __init__(self, spec: EnsembleSpec, task: OpenTask, maps, seed: int, stream: int, run: int):
        self.spec, self.task, self.maps = spec, task, maps
        self.seed, self.stream, self.run = seed, stream, run
        self.state, self.episodes = None, 0

    def advance(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        rec = _compiled(self.spec, self.task, self.maps, runs=1, budget=max(1, steps), seed=self.seed,
                        stream=self.stream, first_run=self.run, jobs=1, state=self.state,
                        first_episode=self.episodes, keep_state=True)
        self.state = rec.state
        n = int(rec.episodes[0])
        self.episodes += n
        return rec.steps[0, :n], rec.returns[0, :n]

    def greedy(self) -> float:
        return float(_greedy(self.spec, self.task, self.maps, self.state, seed=self.seed, stream=self.stream,
                             first_run=self.run, jobs=1)[0])


def _compiled(spec, task: OpenTask, maps, *, budget: int | None = None, **options) -> BudgetRecords:
    budget = task.budget if budget is None else budget
    if task.kind == "tabular":
        return run_tabular(spec, _model(task), budget=budget, max_episodes=task.max_episodes, **options)
    return run_control_budget(spec, _model(task), maps, budget=budget, max_episodes=task.max_episodes,
                              episode_cap=task.cap, **options)


def _greedy(spec, task: OpenTask, maps, state, **options) -> np.ndarray:
    if task.kind == "tabular":
        return greedy_tabular(spec, _model(task), state, episodes=task.greedy_episodes, **options)
    return greedy_control(spec, _model(task), maps, state, episodes=task.greedy_episodes, episode_cap=task.cap,
                          **options)[0]


def member_greedy(setting: OpenSetting, spec: EnsembleSpec, state, **options) -> np.ndarray:
    """``(runs, m)``: each member's own final greedy policy (:func:`~amrls.runner.budget.member_view`) of an
    ensemble of ``setting``'s members trained into ``state``, scored as the league scores a greedy policy
    (``options``: ``seed``, ``stream``, ``first_run``, ``jobs`` of :func:`greedy_tabular`)."""
    out = []
    for k in range(spec.m):
        one, alone = member_view(spec, state, k)
        out.append(_greedy(one, setting.task, None if setting.maps is None else setting.maps[k], alone, **options))
    return np.stack(out, axis=1)


def _records(task: OpenTask, parts: list[tuple[np.ndarray, np.ndarray]], greedy: list[float], first_run: int,
             cpu: list[float], **extra) -> BudgetRecords:
    """Records of runs given as ``(steps, returns)`` per run, padded to the task's ``max_episodes``."""
    runs, width = len(parts), task.max_episodes
    steps, returns = np.zeros((runs, width), dtype=np.int64), np.zeros((runs, width))
    episodes = np.zeros(runs, dtype=np.int64)
    for r, (s, ret) in enumerate(parts):
        n = min(len(s), width)
        steps[r, :n], returns[r, :n], episodes[r] = s[:n], ret[:n], n
    kind = SearchRecords if extra else BudgetRecords
    return kind(task.id, task.budget, steps, returns, np.zeros((runs, width), dtype=np.bool_), episodes,
                np.array(greedy, dtype=float), np.full(runs, np.nan), np.array(cpu),
                np.arange(first_run, first_run + runs),
                **extra)


def _gym_run(args) -> tuple:
    """One run of the step-at-a-time path: ``(steps, returns, greedy return, CPU seconds)``."""
    import time

    spec, task, seed, stream, run = args
    started = time.process_time()
    one = GymRun(spec, task, seed, stream, run)
    steps, returns = one.advance(task.budget)
    return steps, returns, one.greedy(), time.process_time() - started


def _map_runs(fn, items: list, jobs: int | None) -> list:
    """``[fn(item) ...]``, over ``jobs`` forked processes for the step-at-a-time path (Python's own loop, which
    threads do not speed up); the runs are independent, so the results do not depend on ``jobs``."""
    if not jobs or jobs < 2 or len(items) < 2:
        return [fn(item) for item in items]
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(min(jobs, len(items))) as pool:
        return pool.map(fn, items)


def train(spec: EnsembleSpec, task: OpenTask, maps, *, runs: int, seed: int, stream: int, first_run: int = 0,
          jobs: int | None = None) -> BudgetRecords:
    """The batch of one condition: ``runs`` runs of ``spec`` for the task's budget, then the greedy policy."""
    if task.kind != "gym":
        return _compiled(spec, task, maps, runs=runs, seed=seed, stream=stream, first_run=first_run, jobs=jobs,
                         greedy_episodes=task.greedy_episodes)
    done = _map_runs(_gym_run, [(spec, task, seed, stream, r) for r in range(first_run, first_run + runs)], jobs)
    return _records(task, [(d[0], d[1]) for d in done], [d[2] for d in done], first_run, [d[3] for d in done])


@dataclass
class SearchRecords(BudgetRecords):
    """:class:`BudgetRecords` of a search: its episodes in the order run (every member's), ``survivor[r]`` the
    member kept, ``search_steps[r]`` the steps its rounds used; ``greedy`` the survivor's final greedy policy."""

    survivor: np.ndarray | None = None
    search_steps: np.ndarray | None = None


def _search_run(args) -> tuple:
    """One run of a search: ``(steps, returns, survivor's greedy return, CPU seconds, survivor, search steps)``."""
    import time

    from amrls.selection import successive_halving

    specs, task, maps, options, seed, stream, run = args
    started = time.process_time()
    arms = []
    for k, spec in enumerate(specs):
        arm_stream = condition_stream(str(stream), f"member {k}")
        arms.append(GymRun(spec, task, seed, arm_stream, run) if task.kind == "gym"
                    else CompiledRun(spec, task, maps[k], seed, arm_stream, run))
    result = successive_halving(arms, task.budget, **dict(options))
    return (result.steps, result.returns, arms[result.survivor].greedy(), time.process_time() - started,
            result.survivor, result.search_steps)


def search(specs: tuple[EnsembleSpec, ...], task: OpenTask, maps: tuple, options: tuple, *, runs: int, seed: int,
           stream: int, first_run: int = 0, jobs: int | None = None) -> SearchRecords:
    """The batch of a search over the members ``specs`` (one learner each; ``maps[k]`` member k's feature map
    or ``None``) at the task's budget: :func:`amrls.selection.successive_halving` with ``options``. Member k of
    run r learns on its own stream (of ``(stream, k)``), so the search's runs depend on its condition alone."""
    items = [(specs, task, maps, options, seed, stream, r) for r in range(first_run, first_run + runs)]
    done = _map_runs(_search_run, items, jobs) if task.kind == "gym" else [_search_run(item) for item in items]
    return _records(task, [(d[0], d[1]) for d in done], [d[2] for d in done], first_run, [d[3] for d in done],
                    survivor=np.array([d[4] for d in done]), search_steps=np.array([d[5] for d in done]))


def open_conditions(setting: OpenSetting) -> dict:
    """The members alone, AMRLS under each pair of the grid, and the two searches."""
    task, m = setting.task, len(setting.learners)
    out = {}
    for k in range(m):
        maps = setting.member_maps((k,))
        out[league.member_label(setting, k)] = partial(train, setting.ensemble("wmv", "accumulative", (k,)), task,
                                                       None if maps is None else maps[0])
    for rule, method in setting.pairs():
        out[league.pair_label(rule, method)] = partial(train, setting.ensemble(rule, method), task, setting.maps)
    members = tuple(setting.ensemble("wmv", "accumulative", (k,)) for k in range(m))
    maps = tuple(None if setting.maps is None else setting.maps[k] for k in range(m))
    for label, options in SEARCHES.items():
        out[label] = partial(search, members, task, maps, tuple(sorted(options.items())))
    return out


def study_key(setting_id: str) -> str:
    return f"open-{setting_id.replace(' ', '-')}"


STUDIES = {study_key(s.id): Study(study_key(s.id), f"open league: {s.title}", lambda s=s: open_conditions(s),
                                  default_runs=DEFAULT_RUNS) for s in SETTINGS.values()}

# --------------------------------------------------------------------------- the report


def present(results: dict) -> list[OpenSetting]:
    return [s for s in SETTINGS.values() if study_key(s.id) in results]


def _labels(setting: OpenSetting) -> dict[str, tuple[str, str]]:
    labels = {league.pair_label(rule, method): (f"{setting.id} {rule.upper()}", method)
              for rule, method in setting.pairs()}
    labels.update({label: (f"{setting.id} search", label) for label in SEARCHES})
    return labels


def _summarize(results, exp):
    out = []
    for setting in present(results):
        out += league.summary_records(exp.id, setting, results[study_key(setting.id)], _labels(setting))
    return out


def _reported() -> dict[str, str]:
    from amrls.ensemble import DEFAULT_RULE, DEFAULT_WEIGHTS

    return {"new default": league.pair_label(DEFAULT_RULE, DEFAULT_WEIGHTS),
            "old default": league.pair_label(*league.OLD_DEFAULT)}


def against_search(setting: OpenSetting, study: dict, pair: str, rival: str) -> dict[str, float]:
    """``{metric: AMRLS's mean / the rival's mean}`` (both raised to the task's floor; below 1: AMRLS better)."""
    mine, theirs = league.metric_means(setting, study[pair]), league.metric_means(setting, study[rival])
    return {name: league.ratio(mine[name], theirs[name], setting.floor) for name in league.METRICS}


def default_by_metric(all_cells: list[dict], settings: list[OpenSetting]) -> list[str]:
    """The default pair's AMRLS / best member per metric over the settings: geometric mean, worst (and where), and
    the worst AMRLS / worst member (the README's figures)."""
    from amrls.ensemble import DEFAULT_RULE, DEFAULT_WEIGHTS

    pair = league.pair_label(DEFAULT_RULE, DEFAULT_WEIGHTS)
    rows = []
    for name in league.METRICS:
        cells = [(c[pair][name], s.id) for c, s in zip(all_cells, settings)
                 if pair in c and math.isfinite(c[pair][name][1])]
        if not cells:
            continue
        to_best = [cell[1] for cell, _ in cells]
        worst, where = max((cell[1], setting) for cell, setting in cells)
        rows.append([name, f"{math.exp(np.mean(np.log(to_best))):.3f}", f"{worst:.2f} ({where})",
                     f"{max(cell[2] for cell, _ in cells):.2f}", str(len(cells))])
    return ([f"### The default, {pair}, per metric", ""]
            + league.markdown_table(["metric", "geometric mean AMRLS / best", "worst AMRLS / best",
                                     "worst AMRLS / worst member", "settings"], rows) + [""])


def _details(results) -> str:
    settings = present(results)
    lines = ["## The open league: AMRLS / best member (AMRLS / worst member) per setting", "",
             league.METRICS_TEXT + " Member settings: α = 0.1 (0.1 / tilings on tiles), γ = 0.99, ε = 0.1, "
             "accumulating traces (module docstring).", ""]
    all_cells = []
    for setting in settings:
        study = results[study_key(setting.id)]
        cells = league.cell_ratios(setting, study, list(_labels(setting)))
        all_cells.append({k: v for k, v in cells.items() if k not in SEARCHES})
        members = "; ".join(f"{label} " + " / ".join(format_number(m[name]) for name in league.METRICS)
                            for label, m in zip(setting.labels, league.member_metric_means(setting, study)))
        lines += [f"### {setting.id}: {setting.title}", "",
                  f"Cost: {setting.metric}; {setting.steady}; {setting.greedy}. Members alone (whole / last 20 % / "
                  f"greedy): {members}.", ""]
        methods = METHODS + league.RETURN_METHODS + league.LEADER_METHODS
        rows = [[rule.upper()] + [league.format_cell(cells[league.pair_label(rule, method)])
                                  if league.pair_label(rule, method) in cells else "·" for method in methods]
                for rule in RULES]
        rows += [[label, league.format_cell(cells[label])] + [""] * (len(methods) - 1) for label in SEARCHES]
        lines += league.markdown_table(["rule"] + list(methods), rows) + [""]
    lines += ["## Ranking across the open league's settings and metrics", "",
              f"Every pair, by the geometric mean of AMRLS / best member over the {len(settings)} settings × 3 "
              "metrics; the worst cell, the cells within 5 %, and the worst AMRLS / worst member.", ""]
    ranked = league.rank_cells(all_cells)
    lines += league.ranking_table(ranked) + [""]
    lines += default_by_metric(all_cells, settings)
    if ranked:
        lines += [f"The pre-registered rule (docs/ensemble-default.md), were it applied here (it is applied to the "
                  f"dissertation's league; this league reports): {league.preregistered_choice(ranked)}.", ""]
    lines += ["## AMRLS against searching at equal environment steps", "",
              f"AMRLS's cost over the search's (whole run / last 20 % / final greedy policy; below 1.00 AMRLS is "
              f"better). {HALVING}: half the budget in ⌈log2 3⌉ = 2 rounds (3 members at B/12 steps each, then 2 "
              f"at B/8 more), the better half kept by the mean return of the last 20 % of its round's episodes, the "
              f"survivor alone for the rest. "
              f"{SEARCH}: each member B/3 steps, the best by the mean return of its round's last 20 % of episodes kept "
              f"(nothing left over). Successive halving judges the same way.",
              ""]
    rows, wins = [], {}
    for setting in settings:
        study = results[study_key(setting.id)]
        for who, pair in _reported().items():
            row = [setting.id, f"{pair} ({who})"]
            for rival in SEARCHES:
                ratios = against_search(setting, study, pair, rival)
                row.append(" / ".join("—" if not math.isfinite(ratios[n]) else f"{ratios[n]:.2f}"
                                      for n in league.METRICS))
                won = wins.setdefault((who, rival), [0, 0, 0, 0])
                measured = [ratios[n] for n in league.METRICS if math.isfinite(ratios[n])]
                won[0] += sum(r < 1 for r in measured)
                won[1] += len(measured)
                won[2] += 2 * sum(r < 1 for r in measured) > len(measured)  # a setting: most of its metrics
                won[3] += 1
            rows.append(row)
    lines += league.markdown_table(["setting", "AMRLS", f"AMRLS / {HALVING}", f"AMRLS / {SEARCH}"], rows) + [""]
    lines += ["AMRLS better than the rival (a setting counts when AMRLS is better on most of its measured metrics): "
              + "; ".join(f"{who} vs {rival} {won} of {n} cells, {settings_won} of {n_settings} settings"
                          for (who, rival), (won, n, settings_won, n_settings) in wins.items()) + ".", ""]
    return "\n".join(lines)


NOTES = ("Eight Gymnasium tasks the dissertation never uses, each with the member sets a user would build, under "
         "textbook settings (α = 0.1, γ = 0.99, ε = 0.1); every condition learns for the task's budget of "
         "environment steps. Costs (lower is better): the task's largest return minus the return. Rows are "
         "settings; columns the members (their three costs) and each AMRLS pair and search (AMRLS / best member and "
         "AMRLS / worst member per metric). `amrls/experiments/league_open.py` and docs/ensemble-quality.md.")

EXPERIMENTS = [
    Experiment("league-open", "The open league: AMRLS on eight tasks the dissertation never uses",
               "§3.2 (the claim), beyond Chapter 5", tuple(STUDIES), _summarize, notes=NOTES, details=_details,
               in_all=False),
]

__all__ = ["EXPERIMENTS", "SETTINGS", "STUDIES", "TASKS", "OpenSetting", "OpenTask", "SearchRecords",
           "against_search", "member_greedy", "member_sets", "open_conditions", "search", "train"]
