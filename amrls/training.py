"""Training and evaluating an :class:`~amrls.ensemble.AMRLSAgent` on a Gymnasium environment, step by step.

Each step is the learning procedure of §3.2.2 (select, act, weight, learn),
run through :meth:`AMRLSAgent.step`. This is the general path for any
environment with discrete actions; the dissertation's experiments use the
compiled loops of ``amrls.runner``, which run the same kernels without Python
between steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import gymnasium as gym
import numpy as np

from amrls.ensemble import GREEDY_STREAM, AMRLSAgent, EnsembleSpec
from amrls.features.maps import FeatureMap
from amrls.utils.rng import make_states


@dataclass
class EpisodeRecord:
    """One finished training episode: its number (episodes done so far, from 1), steps, return, and whether it
    ended in a terminal state; ``mean_abs_td_error`` when :func:`train` measured it (``td_errors=True``)."""

    episode: int
    steps: int
    total_reward: float
    terminated: bool
    mean_abs_td_error: float | None = None

    def as_row(self) -> tuple:
        return self.episode, self.steps, self.total_reward, self.terminated


def make_env(env_id: str, **kwargs) -> gym.Env:
    """``gymnasium.make`` with a one-line error for an unknown id."""
    import amrls.envs  # noqa: F401  (registers amrls/* ids)

    if not isinstance(env_id, str):
        raise ValueError(f"an environment id is a string, got {env_id!r}")
    try:
        return gym.make(env_id, **kwargs)
    except (gym.error.Error, ImportError) as exc:
        # ImportError: a ``module:Env-v0`` id whose module is missing.
        raise ValueError(f"cannot make environment {env_id!r}: {exc}") from None
    except TypeError as exc:  # keyword arguments the environment does not take
        raise ValueError(f"cannot make environment {env_id!r} with {kwargs!r}: {exc}") from exc


def recorded_env_id(env_id, source, allow_import: bool = False) -> str:
    """An environment id read from a saved file ``source``, safe to make.

    ``gym.make("module:Env-v0")`` imports ``module`` first, so an id written
    in a file could run any code beside it. An id from a file must therefore
    be registered already (Gymnasium's registry, which importing amrls fills,
    or an amrls task name); ``allow_import`` (``--allow-import``) lifts that
    for ``module:Env`` ids the user trusts.
    """
    import amrls.envs  # noqa: F401  (registers amrls/* ids)
    from amrls.envs import TASKS

    if not isinstance(env_id, str) or not env_id:
        raise ValueError(f"{source}: the recorded environment {env_id!r} is not an id; pass --env")
    if env_id in gym.registry or env_id in TASKS:
        return env_id
    if ":" in env_id and not allow_import:
        raise ValueError(f"{source}: the recorded environment {env_id!r} would import the module "
                         f"{env_id.split(':')[0]!r}; pass --env, or --allow-import if you trust it")
    if ":" not in env_id:
        raise ValueError(f"{source}: the recorded environment {env_id!r} is not registered; pass --env")
    return env_id


def check_actions(env, name: str = "the environment") -> None:
    """Refuse what amrls cannot act in, first of all: a vector env, or actions that are not ``Discrete``.

    Checked before anything about the observations, so that an environment
    with continuous actions (Pendulum) hears that first, not a complaint
    about the feature map it would need.
    """
    if isinstance(env, gym.vector.VectorEnv) or getattr(env, "num_envs", 1) != 1:
        raise ValueError(f"vector environments are not supported ({name} runs {getattr(env, 'num_envs', '?')} "
                         "copies at once): pass a single environment, gymnasium.make(id) rather than make_vec")
    act = env.action_space
    if isinstance(act, gym.spaces.Box):
        raise ValueError(f"{name}'s actions are continuous ({act}); AMRLS needs a Discrete action space: "
                         "choose among a few fixed actions with a gymnasium ActionWrapper, or pick an "
                         "environment with discrete actions")
    if not isinstance(act, gym.spaces.Discrete):
        raise ValueError(f"AMRLS needs a Discrete action space, got {act}")


def box_features_hint(space, option: str = "features=") -> str:
    """What to pass for ``Box`` observations, for an error line; ``option`` is ``features=`` or ``--features``.

    Kinds that take their box from the space (tiles, grid) fail on an
    infinite bound (CartPole's velocities), so there the hint asks for the
    bounds instead of suggesting a kind that cannot work.
    """
    cli = option.startswith("--")
    low, high = np.asarray(space.low, dtype=float).ravel(), np.asarray(space.high, dtype=float).ravel()
    unbounded = [i for i in range(low.size) if not (np.isfinite(low[i]) and np.isfinite(high[i]))]
    settings = {"n_partitions": 9, "n_tilings": 10}
    if unbounded:
        settings.update(low="…", high="…")

    def example(kind, settings):
        if cli:
            return f"{option} {kind}" + (":" if settings else "") + ",".join(f"{k}={v}" for k, v in settings.items())
        if not settings:
            return f"{option}{kind!r}"
        text = ", ".join(f"{k!r}: {v!r}" for k, v in {"kind": kind, **settings}.items())
        return option + "{" + text.replace("'…'", "[…]") + "}"

    if not unbounded:
        return f"pass a feature map, e.g. {example('tiles', settings)} (bounds from the space)"
    text = (f"pass a feature map with finite bounds: the space is unbounded in dimension(s) "
            f"{', '.join(map(str, unbounded))}, so tiles or grid need the range the state visits, e.g. "
            f"{example('tiles', settings)} (a bound per dimension{', / between them' if cli else ''})")
    if space.shape == (4,):
        text += f", or {example('boxes', {})} (Barto's 162 cart-pole boxes)"
    return text


def discrete_sizes(env: gym.Env, option: str = "features=") -> tuple[int, int]:
    """``(n_states, n_actions)`` of an environment with discrete observations and actions.

    ``option`` (``features=`` or ``--features``) is how the error line tells a
    user with continuous observations to give a feature map.
    """
    check_actions(env)
    obs, act = env.observation_space, env.action_space
    if isinstance(obs, gym.spaces.Box):
        raise ValueError(f"observations {obs} are continuous; {box_features_hint(obs, option)}")
    if not isinstance(obs, gym.spaces.Discrete):
        raise ValueError(f"tabular learners need a Discrete observation space (or a Tuple/Dict of them), got {obs}")
    return int(obs.n), int(act.n)


def make_agent(spec: EnsembleSpec, env: gym.Env, seed: int = 0, features: FeatureMap | None = None,
               option: str = "features=") -> AMRLSAgent:
    """An agent for ``env``: tabular on a Discrete observation space, else over ``features``.

    A ``Box`` observation space needs a feature map (a kind of
    ``amrls.features.FEATURE_KINDS``: Barto's boxes, a uniform grid, tile
    coding §3.4.9, hashed tiles §2.2.3). A ``Tuple``/``Dict`` of ``Discrete``
    parts (Blackjack-v1) is numbered as one tabular index
    (:class:`amrls.spaces.DiscreteProduct`). The map, the product or, for a
    plain tabular agent, the space's first index travels with the agent
    (``agent.feature_map``, ``agent.observation_product``,
    ``agent.observation_start``), so a saved agent is evaluated as it was
    trained. ``option`` names the feature-map argument in error lines.
    """
    from amrls.spaces import DiscreteProduct, is_composite

    check_actions(env)
    act, obs = env.action_space, env.observation_space
    if features is None and is_composite(obs):
        product = DiscreteProduct.from_space(obs, option)
        return AMRLSAgent(spec, product.n, int(act.n), seed=seed, observation_product=product)
    if features is None:
        n_states, n_actions = discrete_sizes(env, option)
        return AMRLSAgent(spec, n_states, n_actions, seed=seed, observation_start=int(obs.start))
    check_features_fit(features, env)
    return AMRLSAgent(spec, n_actions=int(act.n), seed=seed, feature_map=features)


def check_features_fit(features: FeatureMap, env: gym.Env) -> None:
    """Refuse a feature map that reads another number of observation components than ``env`` shows."""
    obs = env.observation_space
    if isinstance(obs, gym.spaces.Box) and features.kind != "tabular" and features.dim != int(np.prod(obs.shape)):
        raise ValueError(f"feature map {features.label} reads {features.dim} numbers but observations have shape "
                         f"{obs.shape}")
    if isinstance(obs, gym.spaces.Discrete) and features.kind == "tabular" and features.n_states != int(obs.n):
        raise ValueError(f"feature map {features.label} has {features.n_states} states but the environment "
                         f"{int(obs.n)}")


def check_agent_fits(agent: AMRLSAgent, env: gym.Env, name: str = "the environment") -> None:
    """Refuse an agent whose actions or observations do not fit ``env`` (one line that says which)."""
    act = env.action_space
    if not isinstance(act, gym.spaces.Discrete) or int(act.n) != agent.n_actions:
        raise ValueError(f"the agent has {agent.n_actions} actions but {name} has action space {act}")
    if agent.feature_map is not None:
        check_features_fit(agent.feature_map, env)
    elif agent.observation_product is not None:
        from amrls.spaces import DiscreteProduct, is_composite

        if not is_composite(env.observation_space) or \
                DiscreteProduct.from_space(env.observation_space) != agent.observation_product:
            raise ValueError(f"the agent reads observations of the parts {agent.observation_product.sizes} but "
                             f"{name} has {env.observation_space}")
    elif isinstance(env.observation_space, gym.spaces.Discrete):
        n_states = int(env.observation_space.n)
        if (n_states, int(env.observation_space.start)) != (agent.n_features, agent.observation_start):
            raise ValueError(f"the agent has {agent.n_features} states but {name} has {n_states}")
    elif not agent._custom_features:
        raise ValueError(f"a tabular agent needs a Discrete observation space; {name} has "
                         f"{env.observation_space}")


class TDErrors:
    """The mean |δ_i| of the learners' TD updates over an episode, for the training curves (TensorBoard).

    The kernels use δ_i and keep it only for the hedge weights, so this
    recomputes it around each :meth:`AMRLSAgent.step` from what the step
    reads, as :func:`amrls.learners.kernels.td_update` does: Q_i(s_t, a_t) (for
    actor-critic V_i(s_t)) and ρ_i before the step, and the values of s_t+1
    that the step's selection left in the agent's buffers. δ_i is the SARSA
    error (Eq. 3.1), the Q-learning one (Eq. 3.2), the critic's for AC(λ), or
    R-learning's (Eq. 3.8); Barto's adaptive critic (whose δ is its internal
    reinforcement) is left out. Costs a few numpy operations per learner and step.
    """

    def __init__(self, agent: AMRLSAgent):
        from amrls.learners import kernels as lk

        self.lk = lk
        self.algorithm = agent.compiled.int_params[:, lk.I_ALGORITHM].copy()
        self.gamma = agent.compiled.float_params[:, lk.P_GAMMA].copy()
        self.read = np.flatnonzero(self.algorithm != lk.BARTO_AC)
        self.total, self.count = 0.0, 0

    def before(self, agent: AMRLSAgent) -> None:
        run, buffers, now, a = agent._run, agent._buffers, agent._now, agent._action
        self.now, self.rho = now, run.rho.copy()
        self.q = np.zeros(len(self.algorithm))
        for i in self.read:
            active = buffers.features[now, i, :buffers.counts[now, i]]
            row = agent.n_actions if self.algorithm[i] == self.lk.ACTOR_CRITIC else a
            self.q[i] = run.W[i, row, active].sum()

    def after(self, agent: AMRLSAgent, reward: float, terminated: bool, next_action: int | None) -> None:
        lk, values = self.lk, agent._buffers.values[1 - self.now]
        for i in self.read:
            algorithm, n = self.algorithm[i], agent.n_actions
            if terminated:
                target = 0.0
            elif algorithm == lk.SARSA:
                target = values[i, next_action]
            elif algorithm == lk.ACTOR_CRITIC:
                target = values[i, n]
            else:
                target = values[i, :n].max()
            if algorithm == lk.R_LEARNING:
                delta = reward - self.rho[i] + target - self.q[i]
            else:
                delta = reward + self.gamma[i] * target - self.q[i]
            self.total += abs(delta)
            self.count += 1

    def mean(self) -> float | None:
        """The mean |δ| since the last call (``None`` when no learner's δ was read); starts over."""
        mean = self.total / self.count if self.count else None
        self.total, self.count = 0.0, 0
        return mean


def play_episode(env, agent: AMRLSAgent | None, seed, max_steps, learn: bool, act: Callable | None = None,
                 td: TDErrors | None = None):
    """One episode of ``env`` reset with ``seed``, at most ``max_steps`` steps; returns ``(steps, return,
    terminated)``. ``learn``: ``agent`` acts and learns (§3.2.2's step); else ``act(obs)`` chooses every action."""
    # The agent's actions are 0-based; a Discrete(n, start=s) action space wants s .. s + n - 1.
    first_action = int(getattr(env.action_space, "start", 0))
    obs, _ = env.reset(seed=seed)
    action = agent.begin_episode(obs) if learn else act(obs)
    steps, total, terminated = 0, 0.0, False
    while True:
        obs, reward, terminated, truncated, _ = env.step(first_action + action)
        steps += 1
        total += float(reward)
        if not math.isfinite(float(reward)):
            raise ValueError(f"the environment returned a non-finite reward {reward!r} at step {steps}")
        truncated = truncated or steps >= max_steps
        if learn:
            if td is not None:
                td.before(agent)
            action = agent.step(reward, obs, terminated, truncated)
            if td is not None:
                td.after(agent, float(reward), bool(terminated), agent._selected)
            if action is None:
                break
        else:
            if terminated or truncated:
                break
            action = act(obs)
    return steps, total, bool(terminated)


# Wrappers that gymnasium.make adds and that change nothing the compiled loop would not do itself.
_PLAIN_WRAPPERS = ("TimeLimit", "OrderEnforcing", "PassiveEnvChecker")


def compiled_task(agent: AMRLSAgent, env: gym.Env):
    """``(task, step cap)`` when ``env`` is one of amrls's own tasks that the compiled loop can run, else ``None``.

    That is a :class:`~amrls.envs.classic_gym.TaskEnv` (``amrls/CartPole-v0``,
    ``amrls/MountainCar-v0``, a registered task of your own) under no wrapper
    but gymnasium's plain ones, and an agent over a saved feature map that
    reads the task's observation — or a tabular agent over the cells of a task
    with discrete observations (``observation_cells``).
    """
    from amrls.envs.classic_gym import TaskEnv

    layer, cap = env, None
    while not isinstance(layer, TaskEnv):
        if type(layer).__name__ not in _PLAIN_WRAPPERS or not hasattr(layer, "env"):
            return None
        if type(layer).__name__ == "TimeLimit":
            limit = layer._max_episode_steps
            cap = limit if cap is None else min(cap, limit)
        layer = layer.env
    if _compiled_features(agent, layer.task) is None:
        return None
    if layer.max_episode_steps is not None:
        cap = layer.max_episode_steps if cap is None else min(cap, layer.max_episode_steps)
    return layer.task, cap


def _compiled_features(agent: AMRLSAgent, task) -> FeatureMap | None:
    """The feature map the compiled loop runs ``agent`` with on ``task`` (a Task), or None when it cannot."""
    if agent._custom_features or agent.observation_product is not None:
        return None
    cells = task.info.observation_cells(task)
    fmap = agent.feature_map
    if fmap is None:  # a tabular agent: its states must be the task's cells, numbered from 0
        if cells is None or agent.n_features != cells or agent.observation_start != 0:
            return None
        return FeatureMap.tabular(cells)
    if fmap.kind == "tabular":
        return fmap if cells is not None and fmap.n_states >= cells else None
    return fmap if fmap.dim == task.info.obs_size else None


def _train_compiled(agent: AMRLSAgent, task, cap: int, episodes: int, chunk: int, on_episode) -> list[EpisodeRecord]:
    """``episodes`` episodes of ``agent`` in the compiled loop, in chunks (``on_episode`` runs after each chunk)."""
    from amrls.runner.control import run_control

    features = _compiled_features(agent, task)

    records = []
    while len(records) < episodes:
        n = min(chunk, episodes - len(records))
        rec = run_control(agent.spec, task, features, runs=1, max_episodes=n, episode_cap=cap, jobs=1,
                          state=agent.state, first_episode=agent.episode)
        for k in range(n):
            agent.episode += 1
            records.append(EpisodeRecord(agent.episode, int(rec.steps[0, k]), float(rec.returns[0, k]),
                                         bool(rec.terminated[0, k])))
        if on_episode:
            for record in records[-n:]:
                on_episode(record)
    return records


def train(agent: AMRLSAgent, env: gym.Env, episodes: int, *, seed: int = 0, max_steps: int = 10_000,
          on_episode: Callable[[EpisodeRecord], None] | None = None, compiled: bool | None = None,
          chunk: int | None = None, td_errors: bool = False) -> list[EpisodeRecord]:
    """Train for ``episodes`` episodes; episode k resets the environment with seed ``seed + k``.

    On amrls's own tasks (:func:`compiled_task`) the episodes run in the
    compiled loop of :func:`amrls.runner.control.run_control` on the agent's
    own state — the same kernels, millions of steps per second instead of
    tens of thousands — unless ``compiled=False``. The agent then holds what
    the step-at-a-time path would hold, exactly, when the task's start is
    fixed (cart-pole); a random start (mountain car) is drawn from the
    agent's stream rather than from ``env`` and ``seed``, so the runs differ
    from the step path's (not in distribution). ``on_episode`` then runs
    after every ``chunk`` episodes (default: all), for each of them, with the
    agent as it is at the chunk's end. ``compiled=True`` insists.
    ``td_errors=True``: each record's ``mean_abs_td_error`` (:class:`TDErrors`)
    on the step-at-a-time path; the compiled loop does not report it (``None``).
    """
    if episodes < 1 or max_steps < 1:
        raise ValueError(f"episodes and max_steps must be ≥ 1, got {episodes} and {max_steps}")
    fast = compiled_task(agent, env) if compiled is not False else None
    if compiled and fast is None:
        raise ValueError("the compiled loop runs amrls's own tasks (TaskEnv under gymnasium's plain wrappers) "
                         "with an agent over a feature map")
    if fast is not None:
        task, cap = fast
        return _train_compiled(agent, task, max_steps if cap is None else min(cap, max_steps), episodes,
                               chunk or episodes, on_episode)
    records = []
    td = TDErrors(agent) if td_errors else None
    for k in range(episodes):
        steps, total, terminated = play_episode(env, agent, seed + k, max_steps, learn=True, td=td)
        records.append(EpisodeRecord(agent.episode, steps, total, terminated, td and td.mean()))
        if on_episode:
            on_episode(records[-1])
    return records


def rollouts(env: gym.Env, act: Callable, episodes: int, *, seed: int = 0, max_steps: int = 10_000) -> list[tuple]:
    """``(steps, return, terminated)`` of ``episodes`` episodes of the policy ``act(obs) -> action``, no learning.

    Episode k resets ``env`` with seed ``seed + k``.
    """
    if episodes < 1 or max_steps < 1:
        raise ValueError(f"episodes and max_steps must be ≥ 1, got {episodes} and {max_steps}")
    return [play_episode(env, None, seed + k, max_steps, learn=False, act=act) for k in range(episodes)]


def evaluation_stream(seed: int) -> np.ndarray:
    """The tie-break stream of an evaluation with ``seed`` (never the agent's training stream)."""
    return make_states(seed, 1, stream=GREEDY_STREAM)[0]


def evaluate(agent: AMRLSAgent, env: gym.Env, episodes: int, *, seed: int = 0, max_steps: int = 10_000) -> dict:
    """Run the exploration-free policy for ``episodes`` episodes without learning; a summary dict.

    Repeatable: episode k resets the environment with seed ``seed + k``, and
    greedy ties are broken from a stream of ``seed`` alone
    (:func:`evaluation_stream`), so the same agent and seed give the same
    numbers, and the agent's training stream is not touched.
    ``terminated_rate`` is the share of episodes that ended in a terminal state
    rather than by truncation. In the maze that means reaching the goal; in
    other environments a terminal state may be a failure (a FrozenLake hole),
    so judge success there by the returns.
    """
    rng = evaluation_stream(seed)
    rows = rollouts(env, lambda obs: agent.greedy_action(obs, rng), episodes, seed=seed, max_steps=max_steps)
    steps = np.array([r[0] for r in rows])
    rewards = np.array([r[1] for r in rows])
    return {
        "episodes": episodes,
        "mean_return": float(rewards.mean()),
        "std_return": float(rewards.std()),
        "mean_steps": float(steps.mean()),
        "terminated_rate": float(np.mean([r[2] for r in rows])),
    }
