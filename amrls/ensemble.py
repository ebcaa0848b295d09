"""The AMRLS agent of §3.2.2: learners + aggregation + on-line weights + exploration.

The "Learning Procedure of AMRLS" (§3.2.2), one step:

1. every learner gives its outputs for s_t (values, decision, ranks and
   probabilities, §3.4.1); the aggregation rule turns them into scores; the
   exploration rule picks a_t from the scores;
2. the environment returns r_{t+1} and s_{t+1};
3. the weights learn from who agreed with a_t (§3.4.2);
4. every learner updates from the *executed* transition (s_t, a_t, r_{t+1},
   s_{t+1}, a_{t+1}), where a_{t+1} is the ensemble's next action.

The two kernels :func:`ensemble_select` and :func:`ensemble_learn` are shared by
the compiled experiment loops (``amrls.runner``) and by the step-at-a-time
:class:`AMRLSAgent` that drives any Gymnasium environment, so there is one copy
of the logic. A single learner is the case m = 1.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
from amrls.utils.jit import kernel

from amrls.aggregation.registry import RULES, resolve_rule
from amrls.aggregation.rules import AVERAGE_PROBABILITY, MAJORITY, MAXIMAL_PROBABILITY, PLURALITY, aggregate
from amrls.learners import kernels as lk
from amrls.learners.spec import LearnerSpec
from amrls.exploration.rules import (
    EPSILON_GREEDY,
    TIE_TOLERANCE,
    ExplorationSpec,
    action_probabilities,
    argmax_random,
    exploration_parameter,
    sample_action,
)
from amrls.utils.rng import make_states, randint, uniform
from amrls.weights.online import (
    STAGED,
    WeightSpec,
    end_episode_weights,
    memory_size,
    staged_weights,
    update_weights,
)

SAVE_FORMAT = "amrls-agent/1"


@dataclass(frozen=True)
class EnsembleSpec:
    """An AMRLS ensemble: its learners, how they are aggregated and weighted, and how it explores.

    Attributes
    ----------
    learners:
        One :class:`LearnerSpec` per learner (m ≥ 1).
    rule:
        An aggregation rule name (see ``amrls.aggregation.RULES``), e.g.
        ``wmv``, ``wbc``, ``wap``, ``qv``.
    weights:
        The on-line weight method (§3.4.2).
    exploration:
        The exploration rule applied to the aggregated scores (§2.1.6).
    """

    learners: tuple[LearnerSpec, ...]
    rule: str = "wmv"
    weights: WeightSpec = field(default_factory=WeightSpec)
    exploration: ExplorationSpec = field(default_factory=ExplorationSpec)

    def __post_init__(self) -> None:
        learners = tuple(self.learners)
        if not learners:
            raise ValueError("an ensemble needs at least one learner")
        if not all(isinstance(spec, LearnerSpec) for spec in learners):
            raise ValueError("learners must be LearnerSpec instances")
        object.__setattr__(self, "learners", learners)
        object.__setattr__(self, "rule", resolve_rule(self.rule))
        if RULES[self.rule].information == "value" and len({s.algorithm for s in learners}) > 1:
            raise ValueError(
                f"rule {self.rule!r} averages Q-values, which needs homogeneous learners (§3.4.5); "
                f"got {', '.join(sorted({s.algorithm for s in learners}))}"
            )
        self.weights.arrays(len(learners))  # validates initial weights and stages against m

    @property
    def m(self) -> int:
        return len(self.learners)

    @property
    def label(self) -> str:
        if self.m == 1:
            return self.learners[0].label
        return f"AMRLS[{self.rule.upper()}]({', '.join(s.label for s in self.learners)})"

    def compile(self) -> "CompiledEnsemble":
        ints, floats = zip(*(spec.param_rows() for spec in self.learners))
        method, wparams, initial, starts, stage_w = self.weights.arrays(self.m)
        info = RULES[self.rule]
        return CompiledEnsemble(
            int_params=np.stack(ints),
            float_params=np.stack(floats),
            rule=info.code,
            weighted=info.weighted,
            explore=self.exploration.as_array(),
            weight_method=method,
            weight_params=wparams,
            initial_weights=initial,
            stage_starts=starts,
            stage_weights=stage_w,
        )

    def to_dict(self) -> dict:
        return {
            "learners": [spec.to_dict() for spec in self.learners],
            "rule": self.rule,
            "weights": {**self.weights.__dict__, "stages": [list(s) for s in self.weights.stages]},
            "exploration": dict(self.exploration.__dict__),
        }

    @classmethod
    def from_dict(cls, data: dict) -> "EnsembleSpec":
        """Build a spec from plain data (a TOML or JSON document); unknown keys are errors."""
        if not isinstance(data, dict) or "learners" not in data:
            raise ValueError("an ensemble description needs a 'learners' list")
        unknown = set(data) - {"learners", "rule", "weights", "exploration"}
        if unknown:
            raise ValueError(f"unknown ensemble keys: {', '.join(sorted(unknown))}")
        learners = tuple(_from_fields(LearnerSpec, entry, "learner") for entry in data["learners"])
        weights = dict(data.get("weights", {}))
        if "initial" in weights and weights["initial"] is not None:
            weights["initial"] = tuple(weights["initial"])
        weights["stages"] = tuple((int(s), tuple(w)) for s, w in weights.get("stages", ()))
        return cls(
            learners=learners,
            rule=data.get("rule", "wmv"),
            weights=_from_fields(WeightSpec, weights, "weights"),
            exploration=_from_fields(ExplorationSpec, data.get("exploration", {}), "exploration"),
        )


def _from_fields(cls, data, what):
    if not isinstance(data, dict):
        raise ValueError(f"{what} must be a table of settings, got {data!r}")
    allowed = set(cls.__dataclass_fields__)
    unknown = set(data) - allowed
    if unknown:
        raise ValueError(f"unknown {what} setting(s): {', '.join(sorted(unknown))}; allowed: {', '.join(sorted(allowed))}")
    try:
        return cls(**data)
    except TypeError as exc:
        raise ValueError(f"invalid {what}: {exc}") from None


class CompiledEnsemble(NamedTuple):
    """An :class:`EnsembleSpec` as the arrays and codes the kernels read."""

    int_params: np.ndarray
    float_params: np.ndarray
    rule: int
    weighted: bool
    explore: np.ndarray
    weight_method: int
    weight_params: np.ndarray
    initial_weights: np.ndarray
    stage_starts: np.ndarray
    stage_weights: np.ndarray


class AgentState(NamedTuple):
    """Everything that learns, for ``R`` independent runs of an ensemble of ``m`` learners.

    Shapes: ``W (R, m, n_actions + 1, n_features)``, traces ``(R, m, capacity)``,
    ``pos (R, m, n_actions + 1, n_features)``, ``weights (R, m)``,
    ``weight_memory (R, m + 3)`` (the performance method's episode statistics), ``rng (R, 4)``.
    """

    W: np.ndarray
    rho: np.ndarray
    trace_slot: np.ndarray
    trace_value: np.ndarray
    trace_count: np.ndarray
    pos: np.ndarray
    weights: np.ndarray
    weight_memory: np.ndarray
    rng: np.ndarray


def allocate_state(
    compiled: CompiledEnsemble, n_runs: int, n_features: int, n_actions: int, seed: int, first_run: int = 0,
    trace_capacity: int | None = None, stream: int | None = None,
) -> AgentState:
    """Fresh learners (Q = 0, no traces, initial weights) for runs ``first_run .. first_run + n_runs - 1``.

    Every runner and :class:`AMRLSAgent` allocate here, so this is where a
    ``barto_ac`` learner (Barto et al.'s two-action ASE) meets ``n_actions``.
    """
    if n_actions != lk.BARTO_N_ACTIONS and (compiled.int_params[:, lk.I_ALGORITHM] == lk.BARTO_AC).any():
        raise ValueError(f"barto_ac (Barto et al.'s adaptive critic) needs exactly {lk.BARTO_N_ACTIONS} actions "
                         f"(0 = left, 1 = right); this task has {n_actions}")
    m = compiled.int_params.shape[0]
    rows = n_actions + 1
    capacity = trace_capacity or min(rows * n_features, 1 << 16)
    return AgentState(
        W=np.zeros((n_runs, m, rows, n_features)),
        rho=np.zeros((n_runs, m)),
        trace_slot=np.zeros((n_runs, m, capacity), dtype=np.uint32),
        trace_value=np.zeros((n_runs, m, capacity)),
        trace_count=np.zeros((n_runs, m), dtype=np.int64),
        pos=np.full((n_runs, m, rows, n_features), -1, dtype=np.int32),
        weights=np.tile(compiled.initial_weights, (n_runs, 1)),
        weight_memory=np.zeros((n_runs, memory_size(m))),
        rng=make_states(seed, n_runs, first_run, stream),
    )


@kernel(inline='always')
def ensemble_select(
    int_params, float_params, rule, weighted, weights, explore_kind, explore_param,
    W, features, n_features, n_actions, rng, values, probs, votes, scores, ones, work,
):
    """Step (1) of §3.2.2: every learner's outputs for one state, aggregated, explored; returns a_t.

    Leaves each learner's values (``values[i]``, with V last) and decision
    (``votes[i]``) in the buffers: the weights and the TD updates read them.
    ``work`` is a ``(3, n_actions)`` scratch array.
    """
    m = int_params.shape[0]
    for i in range(m):
        lk.state_values(W[i], features[i], n_features[i], n_actions + 1, values[i])
        votes[i] = argmax_random(values[i], n_actions, rng)
    if m == 1 and explore_kind == EPSILON_GREEDY and (rule == MAJORITY or rule == PLURALITY) and (
            not weighted or weights[0] > 0.0):
        # A lone voter's decision wins either vote, so the scores would be one-hot on
        # it and ε-greedy on them makes the same draws as this (the individual-learner
        # columns of every table take this path).
        if explore_param > 0.0 and uniform(rng) < explore_param:
            return randint(rng, n_actions)
        return votes[0]
    if rule == AVERAGE_PROBABILITY or rule == MAXIMAL_PROBABILITY:
        for i in range(m):
            kind = int_params[i, lk.I_POLICY]
            param = float_params[i, lk.P_POLICY_PARAM]
            action_probabilities(
                explore_kind if kind < 0 else kind, explore_param if param < 0 else param,
                values[i], n_actions, probs[i],
            )
    aggregate(rule, values, probs, votes, weights if weighted else ones, m, n_actions, rng, scores, work)
    return sample_action(explore_kind, explore_param, scores, n_actions, rng, work[0])


@kernel(inline='always')
def ensemble_learn(
    int_params, float_params, W, rho, trace_slot, trace_value, trace_count, pos,
    features_t, n_features_t, a_t, r_t1, values_t1, a_t1, terminal, n_actions,
):
    """Step (4) of §3.2.2: every learner updates from the executed transition."""
    for i in range(int_params.shape[0]):
        lk.td_update(
            i, int_params[i], float_params[i], W[i], rho, trace_slot[i], trace_value[i],
            trace_count, pos[i], features_t[i], n_features_t[i], a_t, r_t1, values_t1[i], a_t1, terminal, n_actions,
        )


@kernel
def begin_episode(int_params, trace_slot, trace_count, pos, weight_method, stage_starts, stage_weights,
                  weights, episode):
    """Clear every learner's traces; apply the weight stage of ``episode``."""
    for i in range(int_params.shape[0]):
        lk.clear_traces(trace_slot[i], trace_count, pos[i], i)
    if weight_method == STAGED:
        staged_weights(stage_starts, stage_weights, episode, weights, int_params.shape[0])


def _agent_paths(path) -> tuple[Path, Path]:
    """``PATH.npz`` and ``PATH.json`` for a saved agent; ``PATH`` may already end in either suffix.

    Only those two suffixes are replaced, so ``agent-lam0.5`` saves as ``agent-lam0.5.npz``.
    """
    path = Path(path)
    if path.suffix in (".npz", ".json"):
        path = path.with_suffix("")
    return Path(f"{path}.npz"), Path(f"{path}.json")


class AMRLSAgent:
    """An AMRLS ensemble driven one step at a time, for any environment with discrete actions.

    Observations are mapped to active feature indices by ``featurize`` (a
    callable ``obs -> int array``; default: the observation itself is the
    tabular index). Use it like this::

        action = agent.begin_episode(obs)
        while True:
            obs, reward, terminated, truncated, _ = env.step(action)
            action = agent.step(reward, obs, terminated, truncated)
            if action is None:
                break

    The compiled experiment loops run the same kernels without Python between
    steps; this class is the slower path for arbitrary environments.
    """

    def __init__(self, spec: EnsembleSpec, n_features: int, n_actions: int, seed: int = 0, featurize=None,
                 n_active: int = 1):
        if n_features < 1 or n_actions < 1:
            raise ValueError(f"need n_features ≥ 1 and n_actions ≥ 1, got {n_features} and {n_actions}")
        self.spec = spec
        self.compiled = spec.compile()
        self.n_features = int(n_features)
        self.n_actions = int(n_actions)
        self.n_active = int(n_active)
        self.seed = seed
        self.featurize = featurize or self._tabular
        self.state = allocate_state(self.compiled, 1, self.n_features, self.n_actions, seed)
        m = spec.m
        self._values = np.zeros((m, n_actions + 1))
        self._values_next = np.zeros((m, n_actions + 1))
        self._probs = np.zeros((m, n_actions))
        self._votes = np.zeros(m, dtype=np.int64)
        self._scores = np.zeros(n_actions)
        self._ones = np.ones(m)
        self._work = np.zeros((3, n_actions))
        self._features = np.zeros((m, self.n_active), dtype=np.int64)
        self._features_next = np.zeros((m, self.n_active), dtype=np.int64)
        self._counts = np.zeros(m, dtype=np.int64)
        self._counts_next = np.zeros(m, dtype=np.int64)
        self.episode = 0
        self._action = -1
        self._explore_param = 0.0

    # -- features -----------------------------------------------------------------------------
    def _tabular(self, obs) -> np.ndarray:
        index = int(obs)
        if index != obs or not 0 <= index < self.n_features:
            raise ValueError(f"observation {obs!r} is not a state index in 0..{self.n_features - 1}")
        return np.array([index])

    def _load_features(self, obs, features, counts) -> None:
        active = np.asarray(self.featurize(obs), dtype=np.int64).ravel()
        if active.size > self.n_active or (active.size and (active.min() < 0 or active.max() >= self.n_features)):
            raise ValueError(f"feature map returned invalid indices {active!r} for {self.n_features} features")
        features[:, : active.size] = active
        counts[:] = active.size

    # -- acting -------------------------------------------------------------------------------
    def _select(self, obs, explore_param, values, features, counts, votes=None, explore_kind=None) -> int:
        self._load_features(obs, features, counts)
        c, s = self.compiled, self.state
        return int(ensemble_select(
            c.int_params, c.float_params, c.rule, c.weighted, s.weights[0],
            int(c.explore[0]) if explore_kind is None else explore_kind, explore_param,
            s.W[0], features, counts, self.n_actions, s.rng[0], values, self._probs,
            self._votes if votes is None else votes, self._scores, self._ones, self._work,
        ))

    def greedy_action(self, obs) -> int:
        """The ensemble's action with exploration off: the best aggregated score, ties at random.

        Uses its own buffers, so it can be called mid-episode without disturbing
        what the next :meth:`step` learns from.
        """
        return self._select(obs, 0.0, np.zeros_like(self._values), np.zeros_like(self._features),
                            np.zeros_like(self._counts), votes=np.zeros_like(self._votes), explore_kind=EPSILON_GREEDY)

    def begin_episode(self, obs) -> int:
        """Start an episode in ``obs``; returns the first action."""
        c, s = self.compiled, self.state
        begin_episode(c.int_params, s.trace_slot[0], s.trace_count[0], s.pos[0], c.weight_method,
                      c.stage_starts, c.stage_weights, s.weights[0], self.episode)
        self._explore_param = float(exploration_parameter(c.explore, self.episode))
        self._return = 0.0
        self._action = self._select(obs, self._explore_param, self._values, self._features, self._counts)
        return self._action

    def step(self, reward, obs, terminated: bool, truncated: bool = False) -> int | None:
        """Learn from the reward of the last action; return the next action, or ``None`` when the episode ended."""
        if self._action < 0:
            raise RuntimeError("call begin_episode(obs) before step()")
        reward = float(reward)
        if not math.isfinite(reward):
            raise ValueError(f"reward must be a finite number, got {reward!r}")
        c, s = self.compiled, self.state
        update_weights(c.weight_method, c.weight_params, s.weights[0], self._votes, self._action, reward,
                       s.weight_memory[0], self.spec.m)
        self._return += reward
        done = bool(terminated or truncated)
        next_action = 0
        if not terminated:
            next_action = self._select(obs, self._explore_param, self._values_next, self._features_next,
                                       self._counts_next)
        ensemble_learn(c.int_params, c.float_params, s.W[0], s.rho[0], s.trace_slot[0],
                       s.trace_value[0], s.trace_count[0], s.pos[0], self._features, self._counts, self._action,
                       reward, self._values_next, next_action, bool(terminated), self.n_actions)
        self._features, self._features_next = self._features_next, self._features
        self._counts, self._counts_next = self._counts_next, self._counts
        self._values, self._values_next = self._values_next, self._values
        if done:
            end_episode_weights(c.weight_method, c.weight_params, s.weights[0], s.weight_memory[0], self._return,
                                self.spec.m)
            self.episode += 1
            self._action = -1
            return None
        self._action = next_action
        return next_action

    def q_values(self, obs) -> np.ndarray:
        """Each learner's action values at ``obs``, shape ``(m, n_actions)`` (AC: actor preferences)."""
        features = np.zeros_like(self._features)
        counts = np.zeros_like(self._counts)
        self._load_features(obs, features, counts)
        out = np.zeros((self.spec.m, self.n_actions + 1))
        for i in range(self.spec.m):
            lk.state_values(self.state.W[0, i], features[i], counts[i], self.n_actions + 1, out[i])
        return out[:, : self.n_actions]

    def outputs(self, obs) -> dict[str, np.ndarray]:
        """The four information types of §3.4.1 for every learner at ``obs``.

        ``decision (m,)``: each learner's greedy action (ties at random);
        ``ranks (m, n)``: B_i(a), the number of actions the learner values
        strictly below a (Eq. 2.17); ``probabilities (m, n)``: the learner's
        probability vector (its own policy, or the agent's exploration rule at
        the current episode's parameter); ``values (m, n)``: its Q-values (AC:
        actor preferences).
        """
        values = self.q_values(obs)
        m, n = values.shape
        rng = self.state.rng[0]
        decision = np.array([argmax_random(values[i], n, rng) for i in range(m)], dtype=np.int64)
        ranks = (values[:, None, :] < values[:, :, None] - TIE_TOLERANCE).sum(axis=2)
        probabilities = np.zeros((m, n))
        c = self.compiled
        explore_param = float(exploration_parameter(c.explore, self.episode))
        for i in range(m):
            kind = int(c.int_params[i, lk.I_POLICY])
            param = float(c.float_params[i, lk.P_POLICY_PARAM])
            action_probabilities(int(c.explore[0]) if kind < 0 else kind, explore_param if param < 0 else param,
                                 values[i], n, probabilities[i])
        return {"decision": decision, "ranks": ranks, "probabilities": probabilities, "values": values}

    @property
    def weights(self) -> np.ndarray:
        return self.state.weights[0].copy()

    # -- persistence --------------------------------------------------------------------------
    def save(self, path, metadata: dict | None = None) -> Path:
        """Write ``path`` (.npz arrays) and ``path`` with .json (spec and metadata). Never a pickle."""
        path = _agent_paths(path)[0]
        meta = {
            "format": SAVE_FORMAT,
            "spec": self.spec.to_dict(),
            "n_features": self.n_features,
            "n_actions": self.n_actions,
            "n_active": self.n_active,
            "episodes_trained": self.episode,
            "seed": int(self.seed),
            **(metadata or {}),
        }
        text = json.dumps(meta, indent=2, ensure_ascii=False)  # fails before anything is written
        path.parent.mkdir(parents=True, exist_ok=True)
        s = self.state
        np.savez_compressed(path, W=s.W[0], rho=s.rho[0], weights=s.weights[0], weight_memory=s.weight_memory[0])
        _agent_paths(path)[1].write_text(text)
        return path

    @classmethod
    def load(cls, path, featurize=None) -> tuple["AMRLSAgent", dict]:
        """Read an agent written by :meth:`save`; returns ``(agent, metadata)``. Errors say what is wrong."""
        path = Path(path)
        npz_path, json_path = _agent_paths(path)
        for p in (npz_path, json_path):
            if not p.is_file():
                raise ValueError(f"saved agent incomplete: {p} not found")
        try:
            meta = json.loads(json_path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"corrupt agent metadata {json_path}: {exc}") from None
        if not isinstance(meta, dict) or meta.get("format") != SAVE_FORMAT:
            raise ValueError(f"{json_path} is not an amrls agent (format {SAVE_FORMAT!r} expected)")
        try:
            with np.load(npz_path, allow_pickle=False) as data:
                arrays = {key: data[key] for key in ("W", "rho", "weights", "weight_memory")}
        except KeyError as exc:
            raise ValueError(f"corrupt saved agent {npz_path}: {exc.args[0] if exc.args else exc}") from None
        except Exception as exc:  # truncated or foreign files raise BadZipFile, EOFError, zlib.error, ...
            raise ValueError(f"corrupt saved agent {npz_path}: cannot read its arrays "
                             f"({type(exc).__name__}: {exc})") from None

        def count(key, default=None, low=1):
            value = meta.get(key, default)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"corrupt agent metadata {json_path}: {key} must be an integer ≥ {low}, got {value!r}")
            return value

        n_features, n_actions, n_active = count("n_features"), count("n_actions"), count("n_active", 1)
        seed, episodes = count("seed", 0, 0), count("episodes_trained", 0, 0)
        try:
            spec = EnsembleSpec.from_dict(meta.get("spec"))
        except (ValueError, TypeError, AttributeError, KeyError) as exc:
            raise ValueError(f"corrupt agent metadata {json_path}: invalid spec: {exc}") from None
        # Check the arrays against the metadata before allocating anything of that size.
        expected = {"W": (spec.m, n_actions + 1, n_features), "rho": (spec.m,), "weights": (spec.m,), "weight_memory": (memory_size(spec.m),)}
        for key, shape in expected.items():
            if arrays[key].shape != shape:
                raise ValueError(f"corrupt saved agent {npz_path}: array {key} has shape {arrays[key].shape}, "
                                 f"expected {shape}")
            if arrays[key].dtype.kind not in "fiu" or not np.isfinite(arrays[key]).all():
                raise ValueError(f"corrupt saved agent {npz_path}: array {key} must hold finite real numbers "
                                 f"(dtype {arrays[key].dtype})")
        agent = cls(spec, n_features, n_actions, seed=seed, featurize=featurize, n_active=n_active)
        s = agent.state
        for key, target in (("W", s.W[0]), ("rho", s.rho[0]), ("weights", s.weights[0]), ("weight_memory", s.weight_memory[0])):
            target[...] = arrays[key]
        agent.episode = episodes
        return agent, meta
