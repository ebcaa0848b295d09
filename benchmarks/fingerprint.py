"""Fingerprints of the records: prove that a refactor keeps every record bit-identical.

A fixed list of small configurations is run through the library's public entry
points — ``amrls.runner.control.run_maze`` and ``run_control``,
``amrls.runner.pursuit.run_pursuit`` / ``run_random_pursuit``, and the
step-at-a-time ``amrls.ensemble.AMRLSAgent`` driven by ``amrls.training.train``
and ``evaluate`` on the Gymnasium ids ``amrls/Maze-v0``, ``amrls/CartPole-v0``
and ``amrls/MountainCar-v0`` — and each configuration's records are reduced to
one SHA-256. Two versions of the code make the same records exactly when they
make the same fingerprints (up to a hash collision).

What is hashed, per configuration: every array of the records (steps, returns,
success / terminated / captured, episodes, greedy_steps, run_index, and the
task / cooperation labels), with its dtype and shape, and the learned state
where the records expose it (``keep_state=True``: ``state.W``,
``state.weights`` and ``state.rho``). For ``AMRLSAgent``: the per-episode
steps, returns and terminated flags from ``train``, the agent's ``W``,
``weights`` and ``rho`` after training, and the summary ``evaluate`` returns.
Never ``cpu_seconds`` (timing). A changed dtype counts as a change: the bits
differ.

The configurations cover every learner algorithm alone under several rules,
every aggregation rule of ``amrls.aggregation.RULES`` in a three-learner
ensemble, every weight method, every exploration kind and schedule, replacing
and accumulating traces, the maze's random starts and noise obstacle, a second
maze, other rewards, streams and first runs, cut episodes, cart-pole's random
start, per-learner feature maps, every pursuit cooperation mode, and the same
runs on one and on two threads. Names are stable: a configuration that is
changed must get a new name.

Use::

    python benchmarks/fingerprint.py --out before.json     # on the old code
    python benchmarks/fingerprint.py --compare before.json # on the new code

``--compare`` prints one line per configuration whose fingerprint differs (or
is missing, or failed to run) and a summary ``N identical, M differ, K
missing``; it exits with status 1 if any differ or are missing. Without
``--out`` or ``--compare`` the JSON goes to standard output. ``--only TEXT``
restricts the run (and the comparison) to configurations whose name contains
TEXT; ``--list`` prints the names; ``--fields`` prints each field's own hash
(run it with ``--only`` on both versions and diff the two outputs to see which
part of the records changed).

The script also checks itself: configurations that must agree (the same runs on
one and on two threads) are compared with each other, and a mismatch fails the
run. Run on one core, the jobs=2 configurations simply run on one thread.

Which code is measured: the checkout that holds this script (it puts that
checkout first on ``sys.path``, since ``python benchmarks/fingerprint.py`` would
otherwise import whatever the editable install points at), or the checkout
given with ``--tree DIR``; it stops if ``amrls`` is then imported from anywhere
else, and prints where it came from. So copy (or merge) this file into the tree
under test, or point ``--tree`` at it. The first run in a checkout compiles the
kernels (a few minutes on a busy 2-core machine); later runs load them from
numba's cache and take a few seconds.

Fingerprints are comparable on one machine and software stack (NumPy, numba /
LLVM, libm): transcendental functions and code generation may differ between
them without any change to ``amrls``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
import traceback
from pathlib import Path


def _tree_argument(argv) -> Path:
    """The checkout to measure (``--tree``, default: the one holding this script), read before ``import amrls``."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--tree", type=Path, default=Path(__file__).resolve().parents[1])
    return pre.parse_known_args(argv)[0].tree.resolve()


# `python benchmarks/fingerprint.py` puts benchmarks/ on sys.path, not the checkout, so `import amrls` would find the
# editable install wherever it points. Measure the checkout explicitly instead, and refuse to measure another one.
TREE = _tree_argument(sys.argv[1:])
if not (TREE / "amrls" / "__init__.py").is_file():
    sys.exit(f"fingerprint: {TREE} is not an amrls checkout (no amrls/__init__.py); give --tree")
sys.path.insert(0, str(TREE))

import numpy as np  # noqa: E402

import gymnasium as gym  # noqa: E402

import amrls  # noqa: E402

if Path(amrls.__file__).resolve().parent != TREE / "amrls":
    sys.exit(f"fingerprint: imported amrls from {Path(amrls.__file__).parent}, not from {TREE}")
import amrls.envs  # noqa: F401  (registers the amrls/* Gymnasium ids)
from amrls.aggregation import RULES
from amrls.ensemble import EnsembleSpec
from amrls.envs.maze import load_maze
from amrls.envs.pursuit import PursuitConfig
from amrls.exploration import ExplorationSpec
from amrls.features.maps import FeatureMap
from amrls.learners import LearnerSpec
from amrls.runner.control import run_control
from amrls.runner.control import run_maze
from amrls.runner.pursuit import run_pursuit, run_random_pursuit
from amrls.training import evaluate, make_agent, train
from amrls.weights import WeightSpec

# --------------------------------------------------------------------------
# Hashing
# --------------------------------------------------------------------------

MAZE_FIELDS = ("steps", "returns", "success", "greedy_steps", "run_index")
CONTROL_FIELDS = ("task", "success_steps", "steps", "returns", "terminated", "episodes", "success", "run_index")
PURSUIT_FIELDS = ("steps", "returns", "captured", "run_index", "cooperation")
STATE_FIELDS = ("W", "weights", "rho")


def _field_bytes(value) -> bytes:
    """A canonical byte string for one field: its kind, dtype, shape and raw bytes."""
    if isinstance(value, str) or (isinstance(value, (tuple, list)) and all(isinstance(v, str) for v in value)
                                  and len(value) > 0):
        return b"str:" + json.dumps(value if isinstance(value, str) else list(value)).encode()
    array = np.ascontiguousarray(np.asarray(value))
    if array.dtype.kind not in "biuf":
        raise TypeError(f"cannot fingerprint a field of dtype {array.dtype}")
    return b"arr:" + array.dtype.str.encode() + repr(array.shape).encode() + b":" + array.tobytes()


def field_digests(fields: dict) -> dict[str, str]:
    return {name: hashlib.sha256(_field_bytes(value)).hexdigest() for name, value in sorted(fields.items())}


def digest(fields: dict) -> str:
    """SHA-256 over the fields in name order (each as its name and its canonical bytes)."""
    h = hashlib.sha256()
    for name in sorted(fields):
        data = _field_bytes(fields[name])
        h.update(name.encode() + b"\0" + str(len(data)).encode() + b"\0")
        h.update(data)
    return h.hexdigest()


def _state_fields(state, prefix="state.") -> dict:
    if state is None:
        raise RuntimeError("records carry no state: was keep_state=True passed?")
    return {prefix + name: getattr(state, name) for name in STATE_FIELDS}


def record_fields(records, names) -> dict:
    fields = {name: getattr(records, name) for name in names}
    if getattr(records, "state", None) is not None:
        fields.update(_state_fields(records.state))
    return fields


# --------------------------------------------------------------------------
# Building blocks of the configurations
# --------------------------------------------------------------------------

SEED = 20240501
MAZE_EPISODES = 40
MAZE_MAX_STEPS = 3000
MAZE_EXPLORATION = ExplorationSpec("epsilon_greedy", start=0.1, end=0.0, rate=0.95, schedule="exponential")
PURSUIT_EXPLORATION = ExplorationSpec("epsilon_greedy", start=0.1, end=0.0, rate=0.995, schedule="exponential")
MC_LOW, MC_HIGH = (-1.2, -0.07), (0.5, 0.07)
CP_LOW, CP_HIGH = (-2.4, -3.0, -0.21, -3.5), (2.4, 3.0, 0.21, 3.5)
ONE_STEP = ("q", "sarsa")


def learner(algorithm, lam=None, alpha=0.5, gamma=0.95, beta=None, **kw) -> LearnerSpec:
    if lam is None:
        lam = 0.0 if algorithm in ONE_STEP else 0.5
    if beta is None:
        beta = alpha if algorithm == "ac_lambda" else 0.1
    return LearnerSpec(algorithm, alpha=alpha, gamma=gamma, lam=lam, beta=beta, **kw)


def barto(lam=0.7) -> LearnerSpec:
    # The constants of Barto, Sutton & Anderson's pole.c, as amrls.experiments.cartpole uses them.
    return LearnerSpec("barto_ac", alpha=1000.0, beta=0.5, gamma=0.95, lam=lam, lam_critic=0.8)


def ensemble(learners, rule="wmv", weights=None, exploration=None) -> EnsembleSpec:
    return EnsembleSpec(tuple(learners), rule=rule, weights=weights or WeightSpec("accumulative"),
                        exploration=exploration or MAZE_EXPLORATION)


# Three heterogeneous learner sets and one homogeneous (the Q-value rules need one algorithm).
HET_A = (learner("q"), learner("sarsa_lambda", 0.5), learner("ac_lambda", 0.5))
HET_B = (learner("sarsa"), learner("q_lambda", 0.8), learner("r_learning", 0.3, alpha=0.3, beta=0.05))
HOMOGENEOUS = tuple(learner("sarsa_lambda", lam) for lam in (0.01, 0.5, 0.8))
STAGES = ((0, (1.0, 1.0, 1.0)), (5, (3.0, 1.0, 0.5)), (10, (0.5, 1.0, 3.0)))


def maze(spec, *, name="amrls10x10", runs=2, episodes=MAZE_EPISODES, max_steps=MAZE_MAX_STEPS, jobs=1, **kw):
    def run():
        records = run_maze(spec, load_maze(name), runs=runs, episodes=episodes, seed=SEED, max_steps=max_steps,
                           jobs=jobs, keep_state=True, **kw)
        return record_fields(records, MAZE_FIELDS)
    return run


def control(spec, task, feature_maps, *, runs=2, max_episodes=20, episode_cap=2000, success_steps=0, jobs=1, **kw):
    def run():
        records = run_control(spec, task, feature_maps, runs=runs, max_episodes=max_episodes, episode_cap=episode_cap,
                              success_steps=success_steps, seed=SEED, jobs=jobs, keep_state=True, **kw)
        return record_fields(records, CONTROL_FIELDS)
    return run


def cartpole(spec, feature_maps=None, **kw):
    kw.setdefault("success_steps", 2000)
    return control(spec, "cartpole", feature_maps or FeatureMap.boxes(), **kw)


def mountain_car(spec, feature_maps=None, **kw):
    return control(spec, "mountain_car", feature_maps or FeatureMap.tiles(MC_LOW, MC_HIGH, 9, 10), **kw)


def pursuit(spec, cooperation="independent", *, config=None, runs=2, episodes=10, max_steps=1000, jobs=1, **kw):
    def run():
        records = run_pursuit(spec, cooperation=cooperation, config=config, runs=runs, episodes=episodes, seed=SEED,
                              max_steps=max_steps, jobs=jobs, keep_state=True, **kw)
        return record_fields(records, PURSUIT_FIELDS)
    return run


def random_pursuit(*, config=None, runs=2, episodes=10, max_steps=1000, jobs=1, **kw):
    def run():
        records = run_random_pursuit(config=config, runs=runs, episodes=episodes, seed=SEED, max_steps=max_steps,
                                     jobs=jobs, **kw)
        return record_fields(records, PURSUIT_FIELDS)
    return run


def garl_evaluation(kind, *, n_policies=6, n_starts=5, max_steps=3000, n_exemplars=30, seed=7):
    """``evaluate_population`` of random cart-pole policies from random start states: fitness and steps."""
    def run():
        from amrls.envs import get_task
        from amrls.evolution.evaluate import evaluate_population
        from amrls.evolution.garl import TaskLandscape, initial_population, GARLConfig

        rng = np.random.default_rng(seed)
        task = get_task("cartpole").make()
        landscape = TaskLandscape(task)
        genomes = initial_population(kind, landscape, GARLConfig(population=n_policies, n_exemplars=n_exemplars,
                                                                 init_scale=0.5), rng)
        if kind != "ebp":  # policies that balance for a while: a known gain plus noise
            gain = np.array([0.5, 1.0, 20.0, 3.0])
            if kind == "lcbp":
                genomes += gain
            else:
                genomes[:, [1, 3, 8, 10]] += gain
        starts = rng.uniform(-1, 1, (n_starts, 4)) * np.array([1.0, 0.5, 0.15, 0.5])
        fitness, steps = evaluate_population(task, kind, genomes, starts, max_steps=max_steps,
                                             scale=landscape.scale, jobs=1)
        return {"fitness": fitness, "steps": steps}
    return run


def garl_bench_policies(*, max_steps=5000):
    """The bench's balancing GARL populations (``amrls.bench.garl_policies``) from near-upright random starts."""
    def run():
        from amrls.bench import EBP_BOX, garl_policies
        from amrls.envs import get_task
        from amrls.evolution.evaluate import evaluate_population

        task = get_task("cartpole").make()
        starts = np.random.default_rng(11).uniform(-1, 1, (3, 4)) * np.array([0.5, 0.3, 0.05, 0.3])
        fields = {}
        for kind, genomes in garl_policies(n_policies=4).items():
            fitness, steps = evaluate_population(task, kind, genomes, starts, max_steps=max_steps,
                                                 scale=1.0 / (2 * EBP_BOX), jobs=1)
            fields[f"{kind}.fitness"], fields[f"{kind}.steps"] = fitness, steps
        return fields
    return run


def garl_run(kind, *, generations=4, seed=3):
    """A short GARL run on the cart-pole from random starts: the final population, its fitness, the history."""
    def run():
        from amrls.evolution.garl import GARLConfig, TaskLandscape, garl

        landscape = TaskLandscape("cartpole", start_ranges=((-0.5, -0.3, -0.1, -0.3), (0.5, 0.3, 0.1, 0.3)))
        config = GARLConfig(population=8, children=2, generations=generations, n_exemplars=20, n_starts=2,
                            max_steps=2000)
        result = garl(landscape, kind, config, seed=seed)
        return {"population": result.population, "fitness": result.fitness,
                "history": np.array(result.history, dtype=np.float64)}
    return run


def agent(spec, env_id, *, features=None, episodes=5, max_steps=300, eval_episodes=2, env_kwargs=None):
    """``AMRLSAgent`` through ``train`` and ``evaluate`` on a Gymnasium environment."""
    def run():
        env = gym.make(env_id, **(env_kwargs or {}))
        try:
            a = make_agent(spec, env, seed=SEED, features=features)
            rows = train(a, env, episodes, seed=SEED, max_steps=max_steps)
            fields = {
                "train.episode": np.array([r.episode for r in rows], dtype=np.int64),
                "train.steps": np.array([r.steps for r in rows], dtype=np.int64),
                "train.returns": np.array([r.total_reward for r in rows], dtype=np.float64),
                "train.terminated": np.array([r.terminated for r in rows], dtype=np.bool_),
            }
            fields.update(_state_fields(a.state, prefix="agent."))
            summary = evaluate(a, env, eval_episodes, seed=SEED + 1000, max_steps=max_steps)
            fields["evaluate"] = np.array([summary[k] for k in sorted(summary)], dtype=np.float64)
            return fields
        finally:
            env.close()
    return run


# --------------------------------------------------------------------------
# The configurations
# --------------------------------------------------------------------------

SINGLE_ALGORITHMS = ("q", "sarsa", "q_lambda", "sarsa_lambda", "ac_lambda", "r_learning")
SINGLE_RULES = ("mv", "bc", "ap")
SINGLE_EXTRA = {"q": ("pv",), "sarsa": ("wmv",)}

# Every rule of amrls.aggregation.RULES once in a three-learner ensemble; the weighted rules carry the weight methods.
ENSEMBLE_RULES = {
    "ap": (HET_A, WeightSpec("fixed")),
    "wap": (HET_A, WeightSpec("hill_climber", delta=0.1)),
    "mp": (HET_B, WeightSpec("fixed")),
    "wmp": (HET_B, WeightSpec("performance", eta=0.2)),
    "mv": (HET_A, WeightSpec("fixed")),
    "wmv": (HET_A, WeightSpec("accumulative")),
    "pv": (HET_B, WeightSpec("fixed")),
    "wpv": (HET_B, WeightSpec("fixed", initial=(2.0, 1.0, 0.5))),
    "bc": (HET_A, WeightSpec("fixed")),
    "wbc": (HET_A, WeightSpec("staged", stages=STAGES)),
    "irv": (HET_B, WeightSpec("fixed")),
    "wirv": (HET_B, WeightSpec("accumulative", initial=(1.0, 2.0, 1.0))),
    "imv": (HET_A, WeightSpec("fixed")),
    "wimv": (HET_A, WeightSpec("hill_climber", delta=0.3)),
    "qv": (HOMOGENEOUS, WeightSpec("fixed")),
    "wqv": (HOMOGENEOUS, WeightSpec("performance", eta=0.5, baseline_rate=0.3, min_weight=0.05)),
    # The rules and weight methods beside the dissertation's (issue #15).
    "bm": (HET_B, WeightSpec("fixed")),
    "wbm": (HET_A, WeightSpec("hedge", hedge_rate=0.05)),
    "ba": (HET_A, WeightSpec("fixed")),
    "wba": (HET_B, WeightSpec("reward_credit", discount=0.9)),
    "nqv": (HET_A, WeightSpec("fixed")),
    "wnqv": (HET_B, WeightSpec("ucb")),
}

# Every exploration kind, every schedule (the default, ε-greedy exponential, is in most maze configurations).
EXPLORATIONS = {
    "epsilon_greedy-constant": ("wmv", ExplorationSpec("epsilon_greedy", start=0.1)),
    "epsilon_greedy-linear": ("wmv", ExplorationSpec("epsilon_greedy", start=0.2, end=0.01, rate=0.02,
                                                     schedule="linear")),
    "boltzmann-constant": ("wbc", ExplorationSpec("boltzmann", start=0.5)),
    "boltzmann-exponential": ("wmv", ExplorationSpec("boltzmann", start=1.0, end=0.05, rate=0.8,
                                                     schedule="exponential")),
    "boltzmann-linear": ("bc", ExplorationSpec("boltzmann", start=1.0, end=0.1, rate=0.1, schedule="linear")),
    "semi_uniform-constant": ("wmv", ExplorationSpec("semi_uniform", start=0.9)),
    "semi_uniform-exponential": ("wbc", ExplorationSpec("semi_uniform", start=0.7, end=1.0, rate=0.8,
                                                        schedule="exponential")),
    "semi_uniform-linear": ("mv", ExplorationSpec("semi_uniform", start=0.6, end=0.99, rate=0.05,
                                                  schedule="linear")),
    "proportional": ("wap", ExplorationSpec("proportional")),
}


def configurations() -> dict:
    """``name -> zero-argument callable`` returning the fields to hash. The order is the run order."""
    c = {}

    # Every learner alone on the maze under several rules. With one learner and ε-greedy, mv / pv / wmv take the
    # lone-voter shortcut of ensemble_select and make the same records (as bc and ap do through the full
    # aggregation): equal fingerprints among these are by design. The last two leave the shortcut through its
    # two conditions (another exploration kind; a zero weight).
    for algorithm in SINGLE_ALGORITHMS:
        for rule in SINGLE_RULES + SINGLE_EXTRA.get(algorithm, ()):
            c[f"maze/single/{algorithm}/{rule}"] = maze(ensemble([learner(algorithm)], rule))
    c["maze/single/sarsa_lambda/mv-boltzmann"] = maze(
        ensemble([learner("sarsa_lambda")], "mv", exploration=ExplorationSpec("boltzmann", start=0.3)))
    c["maze/single/q_lambda/wmv-zero-weight"] = maze(
        ensemble([learner("q_lambda")], "wmv", weights=WeightSpec("fixed", initial=(0.0,))))
    # barto_ac needs two actions: cart-pole. With wap + proportional it acts on its own stochastic policy (the ASE).
    for rule in ("mv", "bc", "ap"):
        c[f"cartpole/single/barto_ac/{rule}"] = cartpole(ensemble([barto()], rule), max_episodes=30)
    c["cartpole/single/barto_ac/wap-proportional"] = cartpole(
        ensemble([barto()], "wap", exploration=ExplorationSpec("proportional")), max_episodes=30)

    # Every aggregation rule in a three-learner ensemble, with the weight methods spread over the weighted ones.
    assert set(ENSEMBLE_RULES) == set(RULES), "ENSEMBLE_RULES must name every rule of amrls.aggregation.RULES"
    for rule, (learners, weights) in ENSEMBLE_RULES.items():
        c[f"maze/ensemble/{rule}/{weights.method}"] = maze(ensemble(learners, rule, weights))

    # Every exploration kind and schedule.
    for label, (rule, exploration) in EXPLORATIONS.items():
        c[f"maze/explore/{label}/{rule}"] = maze(ensemble(HET_A, rule, exploration=exploration))
    # Learners with policies of their own under a probability rule.
    own_policies = (learner("sarsa_lambda", 0.5, policy="boltzmann", policy_param=0.5),
                    learner("q_lambda", 0.5, policy="semi_uniform", policy_param=0.8),
                    learner("q", policy="epsilon_greedy", policy_param=0.2))
    c["maze/explore/learner-policies/ap"] = maze(ensemble(own_policies, "ap"))

    # Replacing traces (the rest accumulate), and a trace cutoff other than 1e-4.
    c["maze/traces/replacing/sarsa_lambda"] = maze(ensemble([learner("sarsa_lambda", 0.9, traces="replacing")], "mv"))
    c["maze/traces/replacing/q_lambda"] = maze(ensemble([learner("q_lambda", 0.9, traces="replacing")], "bc"))
    c["maze/traces/mixed/wmv"] = maze(ensemble(
        (learner("ac_lambda", 0.8, traces="replacing"), learner("r_learning", 0.6, alpha=0.3, traces="replacing"),
         learner("sarsa_lambda", 0.95, traces="accumulating", trace_cutoff=1e-2)), "wmv"))

    # Maze options.
    sarsa = ensemble([learner("sarsa_lambda", 0.5)], "wmv")
    c["maze/option/random_start"] = maze(sarsa, random_start=True)
    c["maze/option/noise"] = maze(sarsa, noise=(3, 5))
    c["maze/option/random_start+noise/wbc"] = maze(ensemble(HET_B, "wbc"), random_start=True, noise=(2, 8))
    c["maze/option/dyna6x9+rewards"] = maze(ensemble(HOMOGENEOUS, "wqv"), name="dyna6x9", rewards=(0.0, 1.0))
    c["maze/option/stream+first_run+cut"] = maze(ensemble(HET_A, "wbc"), stream=3, first_run=2, max_steps=60)

    # Continuous control.
    cp_exploration = ExplorationSpec("epsilon_greedy", start=0.0)
    c["cartpole/sarsa_lambda/boxes"] = cartpole(
        ensemble([learner("sarsa_lambda", 0.5, alpha=0.5, gamma=0.95)], "wbc", exploration=cp_exploration))
    c["cartpole/q_lambda/random_start"] = cartpole(
        ensemble([learner("q_lambda", 0.7, alpha=0.3)], "mv", exploration=ExplorationSpec("epsilon_greedy", 0.05)),
        random_start=True)
    c["cartpole/ensemble/barto+q+sarsa/wmv"] = cartpole(
        ensemble((barto(), learner("q_lambda", 0.7, alpha=0.5), learner("sarsa_lambda", 0.7, alpha=0.5)), "wmv",
                 exploration=cp_exploration))
    c["cartpole/ensemble/per-learner-maps/wbc"] = cartpole(
        ensemble(HOMOGENEOUS, "wbc", weights=WeightSpec("hill_climber"), exploration=cp_exploration),
        (FeatureMap.boxes(), FeatureMap.grid(CP_LOW, CP_HIGH, 4), FeatureMap.tiles(CP_LOW, CP_HIGH, 3, 4)),
        random_start=True)
    mc = ExplorationSpec("epsilon_greedy", start=0.0)
    c["mountain_car/sarsa_lambda/tiles"] = mountain_car(
        ensemble([learner("sarsa_lambda", 0.8, alpha=0.05, gamma=1.0)], "wbc", exploration=mc), episode_cap=500)
    c["mountain_car/q_lambda/replacing+random_start"] = mountain_car(
        ensemble([learner("q_lambda", 0.9, alpha=0.1, gamma=1.0, traces="replacing")], "mv",
                 exploration=ExplorationSpec("epsilon_greedy", 0.05)), episode_cap=500, random_start=True)
    c["mountain_car/ensemble/tilings/wmv"] = mountain_car(
        ensemble([learner("sarsa_lambda", lam, alpha=0.05, gamma=1.0) for lam in (0.3, 0.5, 0.8)], "wmv",
                 exploration=mc),
        tuple(FeatureMap.tiles(MC_LOW, MC_HIGH, p, t) for t, p in ((10, 9), (10, 5), (5, 9))), episode_cap=500)
    c["mountain_car/ensemble/grid+tiles+hashed/wqv"] = mountain_car(
        ensemble([learner("sarsa_lambda", 0.8, alpha=a, gamma=1.0) for a in (0.05, 0.1, 0.02)], "wqv",
                 weights=WeightSpec("performance"), exploration=mc),
        (FeatureMap.grid(MC_LOW, MC_HIGH, 12), FeatureMap.tiles(MC_LOW, MC_HIGH, 7, 8),
         FeatureMap.hashed_tiles((8 / 1.7, 8 / 0.14), 8, 2048)), episode_cap=500)
    c["mountain_car/ensemble/ac+r+q/bc"] = mountain_car(
        ensemble((learner("ac_lambda", 0.5, alpha=0.05, gamma=1.0), learner("r_learning", 0.5, alpha=0.05),
                  learner("q_lambda", 0.5, alpha=0.05, gamma=1.0)), "bc",
                 exploration=ExplorationSpec("boltzmann", start=0.5)), max_episodes=6, episode_cap=300)

    # Pursuit: every cooperation mode, one mixed ensemble, other codings and rules, and the random baseline.
    q3 = ensemble([learner("q_lambda", lam, alpha=0.1) for lam in (0.1, 0.5, 0.8)], "mv",
                  exploration=PURSUIT_EXPLORATION)
    c["pursuit/independent/mv"] = pursuit(q3, "independent")
    c["pursuit/sensation/wbc"] = pursuit(ensemble(q3.learners, "wbc", exploration=PURSUIT_EXPLORATION), "sensation")
    c["pursuit/policy/wmv-hill_climber"] = pursuit(
        ensemble(q3.learners, "wmv", WeightSpec("hill_climber"), PURSUIT_EXPLORATION), "policy")
    c["pursuit/mixed/independent+policy+sensation/mv"] = pursuit(q3, ("independent", "policy", "sensation"))
    c["pursuit/single/sarsa/policy"] = pursuit(
        ensemble([learner("sarsa", alpha=0.1)], "mv", exploration=PURSUIT_EXPLORATION), "policy")
    c["pursuit/absolute-3-predators/wirv"] = pursuit(
        ensemble(HET_A, "wirv", exploration=PURSUIT_EXPLORATION), ("policy", "independent", "sensation"),
        config=PursuitConfig(width=5, height=5, n_predators=3, coding="absolute"), episodes=6)
    c["pursuit/relative_joint+walk_in+seen/ap"] = pursuit(
        ensemble(HET_B, "ap", exploration=PURSUIT_EXPLORATION), "independent",
        config=PursuitConfig(coding="relative_joint", walk_in_capture=True), random_when_unseen=False)
    c["pursuit/random"] = random_pursuit()
    c["pursuit/random/3-predators+stream"] = random_pursuit(config=PursuitConfig(n_predators=3), stream=2,
                                                            first_run=1)

    # The same runs on one and on two threads (self-checked: each pair must agree).
    for jobs in (1, 2):
        c[f"jobs/maze/jobs={jobs}"] = maze(ensemble(HET_A, "wbc"), runs=4, jobs=jobs, random_start=True)
        c[f"jobs/control/jobs={jobs}"] = mountain_car(
            ensemble(HOMOGENEOUS, "wmv", exploration=ExplorationSpec("epsilon_greedy", 0.02)), runs=4, jobs=jobs,
            max_episodes=4, episode_cap=400)
        c[f"jobs/pursuit/jobs={jobs}"] = pursuit(q3, ("independent", "policy", "sensation"), runs=4, jobs=jobs,
                                                 episodes=6)

    # The step-at-a-time agent on the Gymnasium environments.
    c["agent/maze/sarsa_lambda"] = agent(ensemble([learner("sarsa_lambda", 0.5)], "wmv"), "amrls/Maze-v0",
                                         max_steps=400)
    c["agent/maze/ensemble/wbc-performance+random_start"] = agent(
        ensemble(HET_A, "wbc", WeightSpec("performance")), "amrls/Maze-v0", max_steps=400,
        env_kwargs={"random_start": True})
    c["agent/cartpole/boxes/barto+q+sarsa/wmv"] = agent(
        ensemble((barto(), learner("q_lambda", 0.7), learner("sarsa_lambda", 0.7)), "wmv",
                 exploration=cp_exploration), "amrls/CartPole-v0", features=FeatureMap.boxes(), episodes=8,
        max_steps=500)
    c["agent/mountain_car/tiles/sarsa_lambda"] = agent(
        ensemble([learner("sarsa_lambda", 0.8, alpha=0.05, gamma=1.0)], "wbc", exploration=mc),
        "amrls/MountainCar-v0", features=FeatureMap.tiles(MC_LOW, MC_HIGH, 9, 10), episodes=3, max_steps=300)

    # GARL (chapter 4): the compiled evaluator of each policy kind, and short GARL runs.
    for kind in ("lcbp", "pcbp", "ebp"):
        c[f"garl/evaluate/{kind}"] = garl_evaluation(kind)
        c[f"garl/run/{kind}"] = garl_run(kind)
    c["garl/evaluate/ebp-100"] = garl_evaluation("ebp", n_exemplars=100, n_policies=4)
    c["garl/evaluate/bench-policies"] = garl_bench_policies()
    return c


# Configurations that must have the same fingerprint as each other.
MUST_AGREE = (("jobs/maze/jobs=1", "jobs/maze/jobs=2"), ("jobs/control/jobs=1", "jobs/control/jobs=2"),
              ("jobs/pursuit/jobs=1", "jobs/pursuit/jobs=2"))


# --------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------


def compute(selected: dict, show_fields: bool) -> tuple[dict[str, str], list[str]]:
    """Run ``selected`` configurations; ``(name -> sha256, names that failed)``."""
    hashes, failed = {}, []
    for name, run in selected.items():
        try:
            fields = run()
        except Exception:  # a refactor that breaks an entry point must show as a missing fingerprint
            failed.append(name)
            print(f"ERROR {name}:\n{traceback.format_exc()}", file=sys.stderr)
            continue
        hashes[name] = digest(fields)
        if show_fields:
            print(f"{name}  {hashes[name]}")
            for field, h in field_digests(fields).items():
                print(f"    {field:<20} {h}")
    return hashes, failed


def self_check(hashes: dict[str, str]) -> list[str]:
    problems = []
    for a, b in MUST_AGREE:
        if a in hashes and b in hashes and hashes[a] != hashes[b]:
            problems.append(f"SELF-CHECK FAILED: {a} and {b} must agree but differ ({hashes[a][:16]} vs {hashes[b][:16]})")
    return problems


def compare(baseline: dict[str, str], hashes: dict[str, str], failed: list[str]) -> bool:
    """Print the differences; return whether everything in ``baseline`` is identical."""
    identical = differ = missing = 0
    for name, expected in baseline.items():
        if name not in hashes:
            missing += 1
            print(f"MISSING {name}" + (" (failed to run)" if name in failed else ""))
        elif hashes[name] != expected:
            differ += 1
            print(f"DIFFERS {name}: {expected[:16]} -> {hashes[name][:16]}")
        else:
            identical += 1
    new = [name for name in hashes if name not in baseline]
    for name in new:
        print(f"NEW {name} (not in the baseline)")
    print(f"{identical} identical, {differ} differ, {missing} missing")
    return differ == 0 and missing == 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tree", type=Path, default=TREE,
                        help="the checkout to measure (default: the one holding this script)")
    parser.add_argument("--out", type=Path, help="write the JSON mapping name -> sha256 to this file")
    parser.add_argument("--compare", type=Path, help="compare against a JSON file written by --out")
    parser.add_argument("--only", metavar="TEXT", help="only the configurations whose name contains TEXT")
    parser.add_argument("--list", action="store_true", help="print the configuration names and exit")
    parser.add_argument("--fields", action="store_true", help="print each field's own hash as well")
    args = parser.parse_args(argv)

    configs = configurations()
    if args.only:
        configs = {name: run for name, run in configs.items() if args.only in name}
    if args.list:
        print("\n".join(configs))
        return 0
    baseline = None
    if args.compare:
        baseline = json.loads(args.compare.read_text())
        if args.only:
            baseline = {name: h for name, h in baseline.items() if args.only in name}

    print(f"amrls from {Path(amrls.__file__).parent}; {len(configs)} configurations; "
          f"{os.cpu_count()} cores", file=sys.stderr)
    t0 = time.perf_counter()
    hashes, failed = compute(configs, args.fields)
    print(f"computed {len(hashes)} fingerprints in {time.perf_counter() - t0:.1f} s", file=sys.stderr)

    ok = not failed
    for problem in self_check(hashes):
        print(problem)
        ok = False
    if args.out:
        args.out.write_text(json.dumps(hashes, indent=2) + "\n")
        print(f"wrote {len(hashes)} fingerprints to {args.out}", file=sys.stderr)
    if baseline is not None:
        ok = compare(baseline, hashes, failed) and ok
    elif not args.out and not args.fields:
        print(json.dumps(hashes, indent=2))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
