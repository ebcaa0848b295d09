"""The slippery grid (amrls.envs.slippery_grid): a stochastic tabular task in the compiled loop, learned optimally.

The model the test solves is written here again from the module's docstring (value iteration needs the
transition probabilities, the task only samples them), and the task's own samples are checked against it.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from amrls import EnsembleSpec, LearnerSpec
from amrls.envs import TaskEnv, check_task, get_task
from amrls.envs import slippery_grid as grid
from amrls.exploration import ExplorationSpec
from amrls.runner.control import run_control
from amrls.training import make_agent, train
from amrls.utils.rng import make_states

GAMMA = 0.9
P = grid.DEFAULT_PARAMS
ROWS, COLUMNS = grid.LAYOUT.shape
N = ROWS * COLUMNS


def neighbour(cell: int, direction: int) -> int:
    row, column = divmod(cell, COLUMNS)
    row += (-1, 0, 1, 0)[direction]
    column += (0, 1, 0, -1)[direction]
    if not (0 <= row < ROWS and 0 <= column < COLUMNS) or grid.LAYOUT[row, column] == grid.WALL:
        return cell
    return row * COLUMNS + column


def model(success: float = 2 / 3) -> np.ndarray:
    """``T[s, a, s']``: the chosen move with probability ``success``, each perpendicular one (1 − success)/2."""
    T = np.zeros((N, 4, N))
    for s in range(N):
        for a in range(4):
            for direction, p in ((a, success), ((a + 3) % 4, (1 - success) / 2), ((a + 1) % 4, (1 - success) / 2)):
                T[s, a, neighbour(s, direction)] += p
    return T


GOAL = np.flatnonzero(grid.LAYOUT.ravel() == grid.GOAL)
STARTS = np.flatnonzero(grid.LAYOUT.ravel() == grid.FREE)  # the cells a policy acts in


def rewards() -> np.ndarray:
    """``R[s']`` of a step into ``s'``: 0 into the goal, −1 otherwise."""
    R = np.full(N, -1.0)
    R[GOAL] = 0.0
    return R


def value_iteration(T, R, tol=1e-12) -> np.ndarray:
    """``Q*[s, a]`` (the goal absorbing and worth 0)."""
    V = np.zeros(N)
    while True:
        cont = np.where(np.isin(np.arange(N), GOAL), 0.0, V)
        Q = T @ (R + GAMMA * cont)
        V_new = Q.max(axis=1)
        V_new[GOAL] = 0.0
        if np.abs(V_new - V).max() < tol:
            return Q
        V = V_new


def policy_value(T, R, policy) -> np.ndarray:
    """``V^π`` of a deterministic policy, exactly (a linear solve; the goal worth 0)."""
    P_pi = T[np.arange(N), policy]
    r = P_pi @ R
    P_pi[:, GOAL] = 0.0  # the episode ends there
    return np.linalg.solve(np.eye(N) - GAMMA * P_pi, r)


@njit
def _sample(params, rng, cell, action, n, counts):
    state, nxt = np.array([float(cell)]), np.zeros(1)
    for _ in range(n):
        grid.transition(params, rng, state, action, nxt)
        counts[int(nxt[0])] += 1


def test_the_task_follows_the_protocol():
    assert check_task(grid) == []
    info = get_task("slippery_grid")
    assert info.discrete and info.random_start == "random_start"


@pytest.mark.parametrize("cell, action", [(12, grid.UP), (0, grid.RIGHT), (24, grid.LEFT)])
def test_the_slip_has_the_documented_frequencies(cell, action):
    n = 60_000
    counts = np.zeros(N, dtype=np.int64)
    _sample(P, make_states(1, 1)[0], cell, action, n, counts)
    expected = model()[cell, action] * n
    # Binomial standard deviation ≤ sqrt(n/4) ≈ 122: 5σ.
    assert np.abs(counts - expected).max() < 5 * np.sqrt(n / 4), (counts, expected)


def test_greedy_policy_of_sarsa_lambda_is_optimal_by_value_iteration():
    T, R = model(), rewards()
    Q_star = value_iteration(T, R)
    V_star = Q_star.max(axis=1)
    spec = EnsembleSpec((LearnerSpec("sarsa_lambda", alpha=0.1, gamma=GAMMA, lam=0.5),),
                        exploration=ExplorationSpec("epsilon_greedy", start=0.3, end=0.0, rate=0.995,
                                                    schedule="exponential"))
    records = run_control(spec, "slippery_grid", runs=3, max_episodes=3000, episode_cap=200, seed=0,
                          random_start=True, keep_state=True)
    assert records.terminated[:, -100:].all()
    for run in range(3):
        Q = records.state.W[run, 0, :4, :N].T  # W[a, s] → Q[s, a]
        policy = Q.argmax(axis=1)
        V = policy_value(T, R, policy)
        # Optimal: the greedy policy's own value is V* in every cell it acts in (ties between optimal
        # actions are fine), far inside the gap to the next-best policy.
        assert np.abs(V[STARTS] - V_star[STARTS]).max() < 1e-9, (run, V[STARTS] - V_star[STARTS])


def test_train_runs_the_tabular_agent_in_the_compiled_loop():
    env = TaskEnv("slippery_grid", random_start=1.0)
    assert env.observation_space.n == N
    spec = EnsembleSpec((LearnerSpec("sarsa_lambda", alpha=0.1, gamma=GAMMA, lam=0.5),),
                        exploration=ExplorationSpec(start=0.1))
    agent = make_agent(spec, env, seed=0)
    history = train(agent, env, episodes=300, max_steps=200, compiled=True)
    steps = np.array([h.steps for h in history])
    assert steps[:30].mean() > 2 * steps[-30:].mean(), (steps[:30].mean(), steps[-30:].mean())
    obs, _ = env.reset(seed=0)
    assert isinstance(obs, int) and 0 <= obs < N


def test_the_gymnasium_env_is_reproducible_from_its_seed():
    a, b = TaskEnv("slippery_grid"), TaskEnv("slippery_grid")
    for env in (a, b):
        env.reset(seed=5)
    moves = [env.step(grid.UP)[0] for env in (a,) for _ in range(20)]
    assert moves == [b.step(grid.UP)[0] for _ in range(20)]
    assert len(set(moves)) > 1  # it slips
