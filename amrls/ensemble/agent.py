"""The step-at-a-time AMRLS agent, :class:`AMRLSAgent`, for any environment with discrete actions.

It runs the compiled step of :mod:`amrls.ensemble.core` one call per
environment step; :mod:`amrls.ensemble.persistence` saves and loads it (never
a pickle).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from amrls.ensemble import persistence
from amrls.ensemble.core import (
    AgentState,
    StepBuffers,
    agent_observe_select,
    agent_observe_step,
    agent_step,
    allocate_buffers,
    allocate_state,
    begin_episode,
    end_episode,
    select_action,
)
from amrls.ensemble.spec import EnsembleSpec
from amrls.exploration.rules import (
    EPSILON_GREEDY,
    TIE_TOLERANCE,
    action_probabilities,
    argmax_random,
    exploration_parameter,
)
from amrls.learners import kernels as lk
from amrls.utils.jit import direct_entry
from amrls.utils.rng import make_states

# The stream (amrls.utils.rng.make_states) of an agent's greedy tie-breaks outside training, and of
# amrls.training.evaluate: never the training stream, so looking at the policy does not change what it learns.
GREEDY_STREAM = 0x6772656564  # "greed"


def _tabular_indices(n_features: int, start: int):
    """The default featurize: observation ``start + i`` is state index i (a Gymnasium ``Discrete(n, start)``)."""
    def featurize(obs) -> np.ndarray:
        try:
            index = int(obs)
        except (TypeError, ValueError):
            index = None
        if index is None or index != obs or not 0 <= index - start < n_features:
            raise ValueError(f"observation {obs!r} is not a state index in {start}..{start + n_features - 1}")
        return np.array([index - start])
    return featurize


class AMRLSAgent:
    """An AMRLS ensemble driven one step at a time, for any environment with discrete actions.

    Observations become active feature indices in one of three ways:

    * ``feature_map`` (a :class:`~amrls.features.FeatureMap`: boxes, grid,
      tiles, hashed tiles, tabular): the map is saved with the agent and
      rebuilt by :meth:`load`, so a saved agent is evaluated as it was trained;
    * nothing: the observation is the tabular state index (minus
      ``observation_start``, Gymnasium's ``Discrete(n, start=...)``), also saved;
    * ``featurize``, any callable ``obs -> int array``: it cannot be saved, so
      :meth:`load` asks for it again.

    Use it like this::

        action = agent.begin_episode(obs)
        while True:
            obs, reward, terminated, truncated, _ = env.step(action)
            action = agent.step(reward, obs, terminated, truncated)
            if action is None:
                break

    The compiled experiment loops run the same kernels without Python between
    steps; this class is the slower path for arbitrary environments.
    ``metadata`` is a dict of your own, saved with the agent (``env`` names
    the environment for ``amrls evaluate``).
    """

    def __init__(self, spec: EnsembleSpec, n_features: int | None = None, n_actions: int = 0, seed: int = 0,
                 featurize=None, n_active: int = 1, *, feature_map=None, observation_start: int = 0,
                 metadata: dict | None = None, observation_product=None):
        if feature_map is not None:
            if featurize is not None:
                raise ValueError("give a feature_map or a featurize function, not both")
            n_features = feature_map.n_features if n_features is None else n_features
            if (n_features, max(n_active, feature_map.n_active)) != (feature_map.n_features, feature_map.n_active):
                raise ValueError(f"feature map {feature_map.label} has {feature_map.n_features} features and "
                                 f"{feature_map.n_active} active; got n_features={n_features}, n_active={n_active}")
            n_active = feature_map.n_active
        for name, value in (("n_features", n_features), ("n_actions", n_actions), ("n_active", n_active)):
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, np.integer))):
                raise ValueError(f"{name} must be an integer, got {value!r}")  # 1.5 would be truncated to 1
        if n_features is None or n_features < 1 or n_actions < 1:
            raise ValueError(f"need n_features ≥ 1 and n_actions ≥ 1, got {n_features} and {n_actions}")
        self.spec = spec
        self.compiled = spec.compile()
        self.n_features = int(n_features)
        self.n_actions = int(n_actions)
        self.n_active = int(n_active)
        self.seed = seed
        self.feature_map = feature_map
        self.observation_start = int(observation_start)
        # A Tuple/Dict of Discrete parts numbered as one state index (amrls.spaces.DiscreteProduct).
        self.observation_product = observation_product
        if observation_product is not None and (feature_map is not None or featurize is not None
                                                or observation_product.n != self.n_features):
            raise ValueError(f"an observation product of {observation_product.n} states is the tabular state "
                             f"index itself: no feature map, and n_features = {observation_product.n}")
        self.metadata = dict(metadata or {})
        self._custom_features = featurize is not None
        if observation_product is not None:
            featurize = lambda obs: np.array([observation_product.index(obs)])  # noqa: E731
        elif featurize is None:
            featurize = feature_map.encode if feature_map is not None else _tabular_indices(self.n_features,
                                                                                           self.observation_start)
        self.featurize = featurize
        self.state = allocate_state(self.compiled, 1, self.n_features, self.n_actions, seed)
        self._run = AgentState(*(field[0] for field in self.state))  # run 0's slice, what the kernels take
        # Greedy selections outside training break ties from a stream of their own (GREEDY_STREAM).
        self._greedy_run = self._run._replace(rng=make_states(seed, 1, stream=GREEDY_STREAM)[0])
        self._buffers = allocate_buffers(spec.m, self.n_actions, self.n_active)
        self._greedy_buffers = allocate_buffers(spec.m, self.n_actions, self.n_active)
        self._now = 0
        self.episode = 0
        self._action = -1
        self._explore_param = 0.0
        self._explore_kind = int(self.compiled.explore[0])
        # The step's featurization runs compiled (one call per step, agent_observe_step) unless the
        # features come from a Python function of the caller's.
        self._fast_step = self._fast_select = None
        if not self._custom_features:
            from amrls.features.maps import FeatureMap, compile_feature_maps

            fmap = feature_map if feature_map is not None else FeatureMap.tabular(self.n_features)
            self._features = compile_feature_maps((fmap,))  # one map, every learner's
            self._obs = np.zeros(fmap.dim)
            self._vector_obs = fmap.kind != "tabular"

    # -- features -----------------------------------------------------------------------------
    def _load_features(self, obs, buffers: StepBuffers, now: int) -> None:
        raw = np.asarray(self.featurize(obs)).ravel()
        active = raw.astype(np.int64)
        if raw.dtype.kind not in "iub" and not np.array_equal(raw, active):  # 3.7 must not become feature 3
            raise ValueError(f"featurize must return whole feature indices, got {raw!r}")
        if active.size > self.n_active or (active.size and (active.min() < 0 or active.max() >= self.n_features)):
            raise ValueError(f"feature map returned invalid indices {active!r} for {self.n_features} features")
        buffers.features[now, :, : active.size] = active
        buffers.counts[now] = active.size

    # -- acting -------------------------------------------------------------------------------
    def greedy_action(self, obs, rng: np.ndarray | None = None) -> int:
        """The ensemble's action with exploration off: the best aggregated score, ties at random.

        Ties are broken from ``rng`` (a stream of :func:`amrls.utils.rng.make_states`,
        advanced in place) or else from the agent's own greedy stream — never
        from the training stream, so looking at the policy changes nothing it
        learns. Uses its own buffers, so it can be called mid-episode without
        disturbing what the next :meth:`step` learns from.
        """
        return self._select(obs, self._greedy(rng), self._greedy_buffers, EPSILON_GREEDY, 0.0)

    def explore_action(self, obs, rng: np.ndarray | None = None) -> int:
        """The action the exploration rule would take at ``obs`` at the current episode, without learning.

        Draws from ``rng`` or the agent's greedy stream, as :meth:`greedy_action`.
        """
        explore_param = float(exploration_parameter(self.compiled.explore, self.episode))
        return self._select(obs, self._greedy(rng), self._greedy_buffers, self._explore_kind, explore_param)

    def _greedy(self, rng) -> AgentState:
        """Run 0's learners with the stream ``rng`` (checked: the compiled call takes exactly this type)."""
        if rng is None:
            return self._greedy_run
        if not (isinstance(rng, np.ndarray) and rng.dtype == np.uint64 and rng.shape == (4,)
                and rng.flags.c_contiguous and rng.flags.writeable):
            raise ValueError("rng must be a stream of amrls.utils.rng.make_states: a writeable C-contiguous "
                             f"uint64 array of 4 words, got {rng!r}")
        return self._run._replace(rng=rng)

    def _select(self, obs, run, buffers, explore_kind: int, explore_param: float) -> int:
        """Step (1) of §3.2.2 at ``obs`` in slice 0 of ``buffers``: featurize and select, compiled in one call
        (:func:`agent_observe_select`) unless the features come from a Python function of the caller's."""
        if self._custom_features:
            self._load_features(obs, buffers, 0)
            return int(select_action(self.compiled, run, buffers, 0, explore_kind, explore_param, self.n_actions))
        x = self._observation(obs)
        select = self._fast_select or self._compile_select(x)
        action = select(self.compiled, self._features, run, buffers, x, explore_kind, explore_param, self.n_actions)
        if action < 0:
            self._load_features(obs, self._greedy_buffers, 0)  # raises the map's own message
            raise ValueError(f"observation {obs!r} is not one the feature map encodes")
        return action

    def begin_episode(self, obs) -> int:
        """Start an episode in ``obs``; returns the first action."""
        c = self.compiled
        begin_episode(c, self._run, self.episode)
        self._explore_param = float(exploration_parameter(c.explore, self.episode))
        self._return = 0.0
        self._now = 0
        self._action = self._select(obs, self._run, self._buffers, self._explore_kind, self._explore_param)
        return self._action

    def step(self, reward, obs, terminated: bool, truncated: bool = False) -> int | None:
        """Learn from the reward of the last action; return the next action, or ``None`` when the episode ended."""
        if self._action < 0:
            raise RuntimeError("call begin_episode(obs) before step()")
        reward = float(reward)
        if not math.isfinite(reward):
            raise ValueError(f"reward must be a finite number, got {reward!r}")
        c = self.compiled
        terminated = bool(terminated)
        if self._custom_features:
            if not terminated:
                self._load_features(obs, self._buffers, 1 - self._now)
            next_action = int(agent_step(c, self._run, self._buffers, self._now, self._action, reward, terminated,
                                          self._explore_kind, self._explore_param, self.n_actions))
        else:
            x = self._obs if terminated else self._observation(obs)
            step = self._fast_step or self._compile_step(x)
            next_action = step(c, self._features, self._run, self._buffers, x, self._now, self._action, reward,
                               terminated, self._explore_kind, self._explore_param, self.n_actions)
            if next_action < 0:
                self._load_features(obs, self._greedy_buffers, 0)  # raises the map's own message
                raise ValueError(f"observation {obs!r} is not one the feature map encodes")
        self._return += reward
        self._selected = next_action  # a_t1, which the update bootstrapped from even when the episode was cut
        self._now = 1 - self._now
        if terminated or truncated:
            end_episode(c, self._run, self._return)
            self.episode += 1
            self._action = -1
            return None
        self._action = next_action
        return next_action

    def _observation(self, obs) -> np.ndarray:
        """``obs`` as the float64 array the compiled step reads (for tabular: the index minus the start)."""
        x = self._obs
        if self._vector_obs:
            if type(obs) is np.ndarray and obs.dtype == np.float64 and obs.shape == x.shape and obs.flags.c_contiguous:
                return obs
            try:
                array = np.asarray(obs, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"observation must be numbers, got {obs!r}") from None
            if array.size != x.size:
                raise ValueError(f"observation has {array.size} components, the feature map expects {x.size}")
            x[:] = array.ravel()
            return x
        if self.observation_product is not None:
            x[0] = self.observation_product.index(obs)
            return x
        try:
            x[0] = obs - self.observation_start
        except (TypeError, ValueError):
            raise ValueError(f"observation {obs!r} is not a state index") from None
        return x

    def _compile_step(self, x) -> object:
        """The compiled step's entry point for this agent's argument types (:func:`direct_entry`)."""
        self._fast_step = direct_entry(agent_observe_step, self.compiled, self._features, self._run, self._buffers, x,
                                       self._now, self._action, 0.0, False, self._explore_kind, self._explore_param,
                                       self.n_actions)
        return self._fast_step

    def _compile_select(self, x) -> object:
        """The compiled selection's entry point for this agent's argument types (:func:`direct_entry`)."""
        self._fast_select = direct_entry(agent_observe_select, self.compiled, self._features, self._run,
                                         self._buffers, x, self._explore_kind, 0.0, self.n_actions)
        return self._fast_select

    def q_values(self, obs) -> np.ndarray:
        """Each learner's action values at ``obs``, shape ``(m, n_actions)`` (AC: actor preferences)."""
        buffers = self._greedy_buffers
        self._load_features(obs, buffers, 0)
        out = np.zeros((self.spec.m, self.n_actions + 1))
        for i in range(self.spec.m):
            lk.state_values(self.state.W[0, i], buffers.features[0, i], buffers.counts[0, i], self.n_actions + 1,
                            out[i])
        return out[:, : self.n_actions]

    def outputs(self, obs) -> dict[str, np.ndarray]:
        """The four information types of §3.4.1 for every learner at ``obs``.

        ``decision (m,)``: each learner's greedy action (ties at random, from
        the greedy stream); ``ranks (m, n)``: B_i(a), the number of actions the
        learner values strictly below a (Eq. 2.17); ``probabilities (m, n)``:
        the learner's probability vector (its own policy, or the agent's
        exploration rule at the current episode's parameter); ``values (m,
        n)``: its Q-values (AC: actor preferences).
        """
        values = self.q_values(obs)
        m, n = values.shape
        rng = self._greedy_run.rng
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

    # -- persistence (amrls.ensemble.persistence) ------------------------------------------------
    def save(self, path, metadata: dict | None = None) -> Path:
        """Write ``PATH.npz`` (the learned arrays) and ``PATH.json`` (spec, features, metadata). Never a pickle.

        Saves what learns and the training stream (``W``, ρ, the weights and
        their memory, ``rng``), so a loaded agent acts and goes on learning
        exactly as this one would. Traces are not saved: they are cleared at
        every episode's start, so save between episodes. ``metadata`` is
        merged into :attr:`metadata` and saved with it. Files are replaced
        atomically (:mod:`amrls.saved`). Returns the npz path.
        """
        return persistence.save_agent(self, path, metadata)

    @classmethod
    def load(cls, path, featurize=None) -> "AMRLSAgent":
        """Read an agent written by :meth:`save`; its metadata is ``agent.metadata``. Errors say what is wrong.

        The feature map (or tabular offset) comes back with the agent; an agent
        saved with a ``featurize`` function of its own needs it again here.
        """
        return persistence.load_agent(cls, path, featurize)
