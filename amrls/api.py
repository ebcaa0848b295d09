"""A Stable-Baselines3-style front door to :class:`~amrls.ensemble.AMRLSAgent`, for people who come from there.

::

    from amrls import AMRLS, evaluate_policy

    model = AMRLS("FrozenLake-v1", learners=["q", "sarsa", "sarsa_lambda"], rule="wmv", seed=0)
    model.learn(total_timesteps=100_000)
    action, _ = model.predict(obs, deterministic=True)
    mean, std = evaluate_policy(model, model.env, n_eval_episodes=100)
    model.save("lake")
    model = AMRLS.load("lake")

It wraps the one implementation — :class:`AMRLSAgent` trained by
:func:`amrls.training.train`, each step the learning procedure of §3.2.2 — and
adds nothing to what is learned. Differences from SB3: ``learn`` trains whole
episodes (the last one is truncated at the step budget), ``predict`` takes one
observation (no vectorised envs), and the saved model is the agent's ``.npz`` +
``.json`` (never a zip of pickles).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import gymnasium as gym
import numpy as np

from amrls.ensemble import DEFAULT_RULE, AMRLSAgent, EnsembleSpec
from amrls.exploration.rules import ExplorationSpec
from amrls.features.maps import FeatureMap, feature_map_for_space
from amrls.learners.spec import LearnerSpec
from amrls.training import EpisodeRecord, evaluation_stream, make_agent, make_env, rollouts, train
from amrls.weights.online import WeightSpec

__all__ = ["AMRLS", "evaluate_policy"]


def _learner(item) -> LearnerSpec:
    """A :class:`LearnerSpec` from a spec, an algorithm name, or a dict of its settings."""
    if isinstance(item, LearnerSpec):
        return item
    if isinstance(item, str):
        return LearnerSpec(item)
    if isinstance(item, dict):
        return EnsembleSpec.from_dict({"learners": [item]}).learners[0]
    raise ValueError(f"a learner is a LearnerSpec, an algorithm name or a dict of settings, got {item!r}")


def _features(env: gym.Env, features) -> FeatureMap | None:
    """The feature map for ``env``: given, a kind name (bounds from the space), or the task's default."""
    if features is None or isinstance(features, FeatureMap):
        if features is None and isinstance(env.observation_space, gym.spaces.Box):
            task = getattr(env.unwrapped, "task", None)  # amrls's own tasks know their features
            if task is None:
                raise ValueError(f"observations {env.observation_space} need a feature map: features='tiles' "
                                 "(bounds from the space), a FeatureMap, or a dict")
            return task.info.default_features()
        return features
    if isinstance(features, str):
        return feature_map_for_space(env.observation_space, features)
    if isinstance(features, dict) and "kind" in features:
        settings = dict(features)
        return feature_map_for_space(env.observation_space, settings.pop("kind"), **settings)
    raise ValueError(f"features must be a FeatureMap, a kind name or a dict with a 'kind', got {features!r}")


class AMRLS:
    """An AMRLS ensemble on one environment, SB3-style: ``learn``, ``predict``, ``save``, ``load``.

    Parameters
    ----------
    env:
        A Gymnasium environment or id (discrete actions).
    learners:
        The ensemble's learners (m ≥ 1): :class:`LearnerSpec`, algorithm names
        (``"q"``, ``"sarsa_lambda"``, …) or dicts of settings.
    rule:
        The aggregation rule (§2.3.2, §3.4; ``amrls.aggregation.RULES``).
    weights, exploration:
        :class:`WeightSpec` / :class:`ExplorationSpec` or their names; default
        those of :class:`EnsembleSpec` (the CLI's defaults too).
    features:
        For ``Box`` observations: a :class:`FeatureMap`, or a dict of a kind
        and its settings (``{"kind": "tiles", "n_partitions": 9,
        "n_tilings": 10}``: bounds from the space unless given; a kind name
        alone for ``"boxes"``); amrls's own tasks default to their own map.
    seed:
        The agent's stream; episode k of training resets the env with ``seed + k``.
    max_episode_steps:
        Step cap per episode (on top of the env's own ``TimeLimit``).
    csv_log, tensorboard_log:
        A CSV file / TensorBoard directory for the training curve
        (:mod:`amrls.curves`); TensorBoard needs ``tensorboardX`` or torch.
    """

    def __init__(self, env, learners=("sarsa_lambda",), rule: str = DEFAULT_RULE, *, weights=None, exploration=None,
                 features=None, seed: int = 0, max_episode_steps: int = 10_000, csv_log=None, tensorboard_log=None,
                 agent: AMRLSAgent | None = None):
        self.env_id = env if isinstance(env, str) else getattr(getattr(env, "spec", None), "id", None)
        self.env = make_env(env) if isinstance(env, str) else env
        self.seed = int(seed)
        self.max_episode_steps = int(max_episode_steps)
        if self.max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be ≥ 1, got {max_episode_steps}")
        if agent is None:
            if isinstance(learners, (str, LearnerSpec, dict)):
                learners = [learners]
            spec = EnsembleSpec(
                tuple(_learner(item) for item in learners), rule=rule,
                weights=WeightSpec(weights) if isinstance(weights, str) else (weights or WeightSpec()),
                exploration=(ExplorationSpec(exploration) if isinstance(exploration, str)
                             else (exploration or ExplorationSpec())),
            )
            agent = make_agent(spec, self.env, seed=self.seed, features=_features(self.env, features))
        self.agent = agent
        self.num_timesteps = int(agent.metadata.get("num_timesteps", 0))
        self._loggers: list[Callable] = []
        self._log_paths = (csv_log, tensorboard_log)

    @property
    def spec(self) -> EnsembleSpec:
        return self.agent.spec

    # -- training -----------------------------------------------------------------------------
    def _open_loggers(self) -> None:
        from amrls.curves import CSVLogger, TensorBoardLogger

        csv_log, tensorboard_log = self._log_paths
        if csv_log:
            self._loggers.append(CSVLogger(csv_log))
        if tensorboard_log:
            self._loggers.append(TensorBoardLogger(tensorboard_log))
        self._log_paths = (None, None)

    def learn(self, total_timesteps: int, callback: Callable[[EpisodeRecord], bool | None] | None = None) -> "AMRLS":
        """Train for ``total_timesteps`` environment steps (whole episodes, the last one cut at the budget).

        ``callback(record)`` runs after every episode; returning ``False`` stops
        training. Returns ``self``, as SB3 does.
        """
        if isinstance(total_timesteps, bool) or not isinstance(total_timesteps, (int, np.integer)) or total_timesteps < 1:
            raise ValueError(f"total_timesteps must be an integer ≥ 1, got {total_timesteps!r}")
        self._open_loggers()
        done = 0
        while done < total_timesteps:
            cap = min(self.max_episode_steps, total_timesteps - done)
            (record,) = train(self.agent, self.env, 1, seed=self.seed + self.agent.episode, max_steps=cap)
            done += record.steps
            self.num_timesteps += record.steps
            for log in self._loggers:
                log(record)
            if callback is not None and callback(record) is False:
                break
        return self

    # -- acting -------------------------------------------------------------------------------
    def _action(self, observation, deterministic: bool, rng: np.ndarray | None) -> int:
        if deterministic:
            return self.agent.greedy_action(observation, rng)
        return self.agent.explore_action(observation, rng)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """``(action, None)`` for one observation, as SB3's ``predict`` (the second item is its RNN state).

        ``deterministic=True``: the greedy ensemble action; ``False``: the
        exploration rule's choice at the current episode. Ties and draws come
        from the agent's own stream for looking at the policy, never the
        training stream: predicting changes nothing that is learned.
        """
        return np.int64(self._action(observation, deterministic, None)), None

    # -- persistence --------------------------------------------------------------------------
    def save(self, path) -> Path:
        """Write ``PATH.npz`` + ``PATH.json`` (:meth:`AMRLSAgent.save`, with the env id and step count)."""
        meta = {"num_timesteps": self.num_timesteps, "max_episode_steps": self.max_episode_steps}
        if self.env_id:
            meta["env"] = self.env_id
        return self.agent.save(path, meta)

    @classmethod
    def load(cls, path, env=None, **kwargs) -> "AMRLS":
        """A model from :meth:`save` (or any saved :class:`AMRLSAgent`); ``env`` defaults to the recorded id."""
        agent = AMRLSAgent.load(path)
        env = env if env is not None else agent.metadata.get("env")
        if env is None:
            raise ValueError(f"{path}: no environment recorded; pass env=")
        kwargs.setdefault("max_episode_steps", int(agent.metadata.get("max_episode_steps", 10_000)))
        model = cls(env, agent=agent, seed=agent.seed, **kwargs)
        from amrls.training import check_agent_fits

        check_agent_fits(agent, model.env)
        return model


def evaluate_policy(model, env=None, n_eval_episodes: int = 10, deterministic: bool = True,
                    return_episode_rewards: bool = False, *, seed: int = 0, max_steps: int = 10_000):
    """``(mean_reward, std_reward)`` over ``n_eval_episodes`` episodes, like SB3's ``evaluate_policy``.

    ``model`` is an :class:`AMRLS` or an :class:`AMRLSAgent`; ``env`` defaults
    to the model's. Repeatable: episode k resets with ``seed + k`` and the
    ties and exploration draws come from a stream of ``seed`` alone
    (:func:`amrls.training.evaluation_stream`). With
    ``return_episode_rewards=True``: ``(rewards, lengths)``, one per episode.
    """
    if isinstance(model, AMRLSAgent):
        if env is None:
            raise ValueError("evaluating an AMRLSAgent needs an env")
        model = AMRLS(env, agent=model, seed=model.seed)
    env = model.env if env is None else (make_env(env) if isinstance(env, str) else env)
    rng = evaluation_stream(seed)
    rows = rollouts(env, lambda obs: model._action(obs, deterministic, rng), n_eval_episodes, seed=seed,
                    max_steps=max_steps)
    rewards = [r[1] for r in rows]
    if return_episode_rewards:
        return rewards, [r[0] for r in rows]
    return float(np.mean(rewards)), float(np.std(rewards))

