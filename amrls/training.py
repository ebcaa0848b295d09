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

from amrls.ensemble import AMRLSAgent, EnsembleSpec
from amrls.features.maps import FeatureMap


@dataclass
class EpisodeRecord:
    episode: int
    steps: int
    total_reward: float
    terminated: bool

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


def discrete_sizes(env: gym.Env) -> tuple[int, int]:
    """``(n_states, n_actions)`` of an environment with discrete observations and actions."""
    obs, act = env.observation_space, env.action_space
    if not isinstance(act, gym.spaces.Discrete):
        raise ValueError(f"AMRLS needs a Discrete action space, got {act}")
    if not isinstance(obs, gym.spaces.Discrete):
        raise ValueError(f"tabular learners need a Discrete observation space, got {obs}; "
                         "continuous observations need a feature map")
    return int(obs.n), int(act.n)


def _offset_featurizer(env: gym.Env):
    """Discrete spaces may start at ``start`` ≠ 0; features are 0-based."""
    start = int(env.observation_space.start)
    return (lambda obs: np.array([int(obs) - start])) if start else None


def make_agent(spec: EnsembleSpec, env: gym.Env, seed: int = 0, features: FeatureMap | None = None) -> AMRLSAgent:
    """An agent for ``env``: tabular on a Discrete observation space, else over ``features``.

    A ``Box`` observation space needs a feature map (a kind of
    ``amrls.features.FEATURE_KINDS``: Barto's boxes, a uniform grid, tile
    coding §3.4.9, hashed tiles §2.2.3); the map is kept
    as ``agent.feature_map`` so that a saved agent can be evaluated again.
    """
    if features is None:
        n_states, n_actions = discrete_sizes(env)
        agent = AMRLSAgent(spec, n_states, n_actions, seed=seed, featurize=_offset_featurizer(env))
        agent.feature_map = None
        return agent
    act, obs = env.action_space, env.observation_space
    if not isinstance(act, gym.spaces.Discrete):
        raise ValueError(f"AMRLS needs a Discrete action space, got {act}")
    if isinstance(obs, gym.spaces.Box) and features.kind != "tabular" and features.dim != int(np.prod(obs.shape)):
        raise ValueError(f"feature map {features.label} reads {features.dim} numbers but observations have shape "
                         f"{obs.shape}")
    agent = AMRLSAgent(spec, features.n_features, int(act.n), seed=seed, featurize=features.encode,
                       n_active=features.n_active)
    agent.feature_map = features
    return agent


def _episode(env, agent: AMRLSAgent | None, seed, max_steps, learn: bool, act: Callable | None = None):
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
            action = agent.step(reward, obs, terminated, truncated)
            if action is None:
                break
        else:
            if terminated or truncated:
                break
            action = act(obs)
    return steps, total, bool(terminated)


def train(agent: AMRLSAgent, env: gym.Env, episodes: int, *, seed: int = 0, max_steps: int = 10_000,
          on_episode: Callable[[EpisodeRecord], None] | None = None) -> list[EpisodeRecord]:
    """Train for ``episodes`` episodes; episode k resets the environment with seed ``seed + k``."""
    if episodes < 1 or max_steps < 1:
        raise ValueError(f"episodes and max_steps must be ≥ 1, got {episodes} and {max_steps}")
    records = []
    for k in range(episodes):
        steps, total, terminated = _episode(env, agent, seed + k, max_steps, learn=True)
        records.append(EpisodeRecord(agent.episode, steps, total, terminated))
        if on_episode:
            on_episode(records[-1])
    return records


def evaluate(agent: AMRLSAgent, env: gym.Env, episodes: int, *, seed: int = 0, max_steps: int = 10_000) -> dict:
    """Run the exploration-free policy for ``episodes`` episodes without learning; a summary dict.

    ``terminated_rate`` is the share of episodes that ended in a terminal state
    rather than by truncation. In the maze that means reaching the goal; in
    other environments a terminal state may be a failure (a FrozenLake hole),
    so judge success there by the returns.
    """
    if episodes < 1 or max_steps < 1:
        raise ValueError(f"episodes and max_steps must be ≥ 1, got {episodes} and {max_steps}")
    rows = [_episode(env, None, seed + k, max_steps, learn=False, act=agent.greedy_action) for k in range(episodes)]
    steps = np.array([r[0] for r in rows])
    rewards = np.array([r[1] for r in rows])
    return {
        "episodes": episodes,
        "mean_return": float(rewards.mean()),
        "std_return": float(rewards.std()),
        "mean_steps": float(steps.mean()),
        "terminated_rate": float(np.mean([r[2] for r in rows])),
    }
