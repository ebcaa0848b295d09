"""Tests of the compiled pursuit loop (``amrls.runner.pursuit``, dissertation §5.2).

Determinism (seed, jobs, batching), the random baseline, the state layout,
the sharing of one value function by both predators (checked against a
step-by-step Python replay of the loop built from the same kernels), and
learning. Learning thresholds keep a wide margin over what the loop produces
(observed values in the comments).
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from amrls.runner.records import concatenate_records
from amrls.ensemble import (
    AgentState,
    EnsembleSpec,
    StepBuffers,
    begin_episode,
    end_episode,
    ensemble_learn,
    ensemble_reward,
    ensemble_select,
)
from amrls.envs.pursuit import (
    CAPTURE_REWARD,
    MOVE_REWARD,
    NO_CAPTURE,
    NOT_SEEN,
    PursuitConfig,
    observe,
    pursuit_reset,
    pursuit_step,
    random_baseline,
)
from amrls.experiments.pursuit import EXPLORATION, ensemble, q_lambda
from amrls.learners import LearnerSpec
from amrls.exploration.rules import exploration_parameter
from amrls.runner.pursuit import (
    PursuitRecords,
    allocate_pursuit_state,
    bench_pursuit,
    pursuit_layout,
    run_pursuit,
    run_random_pursuit,
)
from amrls.utils.rng import randint
from amrls.weights import WeightSpec

RECORD_FIELDS = ("steps", "returns", "captured", "run_index")
MIXED = ("independent", "policy", "sensation")


def single(rule: str = "mv", lam: float = 0.5) -> EnsembleSpec:
    return ensemble([q_lambda(lam)], rule)


def three(rule: str = "mv") -> EnsembleSpec:
    return ensemble([q_lambda(lam) for lam in (0.1, 0.5, 0.8)], rule)


def assert_same_records(a: PursuitRecords, b: PursuitRecords) -> None:
    for name in RECORD_FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


# --------------------------------------------------------------------------- records


@pytest.mark.parametrize("cooperation", ["independent", "sensation", "policy"])
def test_records_have_the_documented_shapes(cooperation):
    rec = run_pursuit(single(), cooperation=cooperation, runs=3, episodes=7, seed=0)
    assert rec.steps.shape == rec.captured.shape == (3, 7)
    assert rec.returns.shape == (3, 7, 2)
    assert rec.cpu_seconds.shape == rec.run_index.shape == (3,)
    assert rec.steps.dtype.kind == "i" and rec.captured.dtype == np.bool_
    np.testing.assert_array_equal(rec.run_index, [0, 1, 2])
    assert rec.cooperation == (cooperation,)
    assert rec.state is None
    assert rec.captured.all() and (rec.steps >= 1).all()
    assert np.isfinite(rec.cpu_seconds).all() and (rec.cpu_seconds > 0).all()
    np.testing.assert_allclose(rec.team_returns, rec.returns.sum(axis=2))
    rows = list(rec.episode_rows())
    assert len(rows) == 21
    assert rows[0][:5] == (0, 1, int(rec.steps[0, 0]), pytest.approx(float(rec.team_returns[0, 0])), True)
    assert rows[-1][:2] == (2, 7)


def test_returns_follow_the_rewards_of_section_5_2_1():
    """Each predator pays −0.1 a move; a capturing predator gets +1 instead on the last step; someone captures."""
    rec = run_pursuit(single(), cooperation="independent", runs=4, episodes=50, seed=2)
    steps = rec.steps[:, :, None].astype(float)
    capturer = MOVE_REWARD * (steps - 1) + CAPTURE_REWARD
    other = MOVE_REWARD * steps
    is_capturer = np.isclose(rec.returns, capturer)
    assert (is_capturer | np.isclose(rec.returns, other)).all()
    assert is_capturer.any(axis=2).all()


def test_max_steps_cuts_episodes():
    rec = run_pursuit(single(), runs=3, episodes=20, seed=0, max_steps=3)
    assert (rec.steps <= 3).all()
    assert (rec.steps[~rec.captured] == 3).all()
    assert (~rec.captured).any()  # most episodes need more than three steps


def test_steps_after_convergence():
    rec = run_pursuit(single(), runs=2, episodes=10, seed=0)
    np.testing.assert_allclose(rec.steps_after_convergence(4), rec.steps[:, -4:].mean(axis=1))
    with pytest.raises(ValueError):
        rec.steps_after_convergence(11)


@pytest.mark.parametrize("kwargs", [dict(runs=0, episodes=5), dict(runs=2, episodes=0), dict(runs=2, episodes=5,
                                    max_steps=0), dict(runs=2, episodes=5, first_run=-1), dict(runs=2, episodes=5, jobs=0)])
def test_invalid_sizes_raise(kwargs):
    with pytest.raises(ValueError):
        run_pursuit(single(), **kwargs)
    with pytest.raises(ValueError):
        run_random_pursuit(**kwargs)


def test_invalid_cooperation_raises():
    with pytest.raises(ValueError, match="cooperation"):
        run_pursuit(single(), cooperation="telepathy", runs=1, episodes=1)
    with pytest.raises(ValueError, match="one per learner"):
        run_pursuit(three(), cooperation=("independent", "policy"), runs=1, episodes=1)
    with pytest.raises(ValueError, match="PursuitConfig"):
        run_pursuit(single(), config=PursuitConfig(cooperation="sensation"), runs=1, episodes=1)


# --------------------------------------------------------------------------- state layout


@pytest.mark.parametrize("cooperation, spec, n_blocks, block", [
    ("independent", single(), 2, 26), ("policy", single(), 1, 26), ("sensation", single(), 2, 362),
    ("policy", three(), 1, 26), (MIXED, three(), 2, 362)])
def test_state_layout(cooperation, spec, n_blocks, block):
    """W: one (m, 5, B·K) array per run; everything else one slot per (run, predator)."""
    rec = run_pursuit(spec, cooperation=cooperation, runs=3, episodes=30, seed=0, keep_state=True)
    s, layout = rec.state, rec.layout
    m = spec.m
    assert (layout.n_blocks, layout.block_size) == (n_blocks, block)
    assert s.W.shape == (3, m, 5, n_blocks * block)
    assert s.weights.shape == (6, m) and s.trace_count.shape == (6, m) and s.rng.shape == (6, 4)
    assert s.pos.shape == (6, m, 5, n_blocks * block)
    for i, mode in enumerate((cooperation,) * m if isinstance(cooperation, str) else cooperation):
        expected = [0, 0] if mode == "policy" else [0, block]
        np.testing.assert_array_equal(layout.offsets[:, i], expected)
        n_states = layout.n_states[i]
        assert n_states == (362 if mode == "sensation" else 26)
        if mode != "policy":
            # Both predators learned in their own blocks, and nothing beyond a learner's states.
            assert (s.W[:, i, :, :n_states] != 0).any() and (s.W[:, i, :, block:block + n_states] != 0).any()
            assert not s.W[:, i, :, n_states:block].any()
        else:
            assert (s.W[:, i, :, :n_states] != 0).any()
            assert not s.W[:, i, :, block:].any()


def test_allocate_pursuit_state_streams_are_per_run():
    spec = single()
    layout = pursuit_layout("independent", 1, PursuitConfig())
    whole, env_whole = allocate_pursuit_state(spec.compile(), layout, 2, 5, seed=3)
    part, env_part = allocate_pursuit_state(spec.compile(), layout, 2, 2, seed=3, first_run=3)
    np.testing.assert_array_equal(whole.rng[6:10], part.rng)
    np.testing.assert_array_equal(env_whole[3:5], env_part)
    streams = np.concatenate([env_whole, whole.rng])
    assert len({tuple(row) for row in streams}) == 15  # 5 runs x (1 env + 2 predators), all distinct


# --------------------------------------------------------------------------- determinism


@pytest.mark.parametrize("cooperation, spec", [("independent", single()), ("policy", three("bc")),
                                               (MIXED, three("mv"))])
def test_same_seed_and_any_jobs_give_identical_records(cooperation, spec):
    before = numba.get_num_threads()
    a = run_pursuit(spec, cooperation=cooperation, runs=5, episodes=40, seed=7, jobs=1, keep_state=True)
    b = run_pursuit(spec, cooperation=cooperation, runs=5, episodes=40, seed=7, jobs=2, keep_state=True)
    assert_same_records(a, b)
    np.testing.assert_array_equal(a.state.W, b.state.W)
    assert numba.get_num_threads() == before  # the thread count is restored
    c = run_pursuit(spec, cooperation=cooperation, runs=5, episodes=40, seed=7)
    assert_same_records(a, c)


def test_runs_do_not_depend_on_batching():
    spec = three("mv")
    whole = run_pursuit(spec, cooperation="policy", runs=6, episodes=30, seed=3)
    first = run_pursuit(spec, cooperation="policy", runs=4, episodes=30, seed=3, first_run=0)
    second = run_pursuit(spec, cooperation="policy", runs=2, episodes=30, seed=3, first_run=4)
    np.testing.assert_array_equal(second.run_index, [4, 5])
    assert_same_records(whole, concatenate_records([first, second]))


def test_seed_and_stream_change_records():
    a = run_pursuit(single(), runs=4, episodes=30, seed=3)
    b = run_pursuit(single(), runs=4, episodes=30, seed=4)
    c = run_pursuit(single(), runs=4, episodes=30, seed=3, stream=1)
    assert not np.array_equal(a.steps, b.steps)
    assert not np.array_equal(a.steps, c.steps)
    assert len({tuple(row) for row in a.steps}) == 4


# --------------------------------------------------------------------------- random baseline


def test_random_mode_is_random_baseline_draw_for_draw():
    rec = run_random_pursuit(runs=3, episodes=200, seed=5)
    np.testing.assert_array_equal(rec.steps[0], random_baseline(200, seed=5))
    assert rec.cooperation == ("random",)
    assert rec.captured.all()
    one = run_random_pursuit(runs=3, episodes=200, seed=5, jobs=1)
    assert_same_records(rec, one)


def test_random_baseline_level():
    """§5.2.2: 101.06 steps per capture; the env's rules give about 102.5 (module docstring of amrls.envs.pursuit)."""
    rec = run_random_pursuit(runs=20, episodes=500, seed=0)
    # 10,000 episodes, standard error about 1 step.
    assert 95 < rec.steps.mean() < 110


# --------------------------------------------------------------------------- the shared value function


def replay(spec, cooperation, episodes, seed, updating, config=PursuitConfig(), random_when_unseen=True):
    """The pursuit loop re-stated in Python from the same kernels, for one run.

    ``updating`` lists the predators whose transitions update the learners
    each step (the loop: every predator).
    """
    n_pred, n_actions = config.n_predators, 4
    c = spec.compile()
    layout = pursuit_layout(cooperation, spec.m, config)
    s, env = allocate_pursuit_state(c, layout, n_pred, 1, seed)
    W, env_rng = s.W[0], env[0]
    m = spec.m
    px, py, qx, qy = config.new_state_arrays()
    features = np.zeros((n_pred, 2, m, 1), dtype=np.int64)
    values = np.zeros((n_pred, 2, m, n_actions + 1))
    votes = np.zeros((n_pred, m), dtype=np.int64)
    probs, scores, ones, work = np.zeros((m, n_actions)), np.zeros(n_actions), np.ones(m), np.zeros((3, n_actions))
    counts = np.ones((n_pred, 2, m), dtype=np.int64)
    actions = np.zeros(n_pred, dtype=np.int64)
    rewards = np.zeros(n_pred)

    def predator(p):
        return (AgentState(W, s.rho[p], s.trace_slot[p], s.trace_value[p], s.trace_count[p], s.pos[p], s.weights[p],
                           s.weight_memory[p], s.rng[p]),
                StepBuffers(values[p], features[p], counts[p], votes[p], probs, scores, ones, work))

    def decide(p, now, epsilon):
        located = False
        for i in range(m):
            state = observe(px, py, qx, qy, p, config.width, config.height, config.visual_depth,
                            int(layout.views[i]), config.coding_code)
            features[p, now, i, 0] = layout.offsets[p, i] + state
            located |= state != NOT_SEEN
        a = ensemble_select(c, *predator(p), now, int(c.explore[0]), epsilon, n_actions)
        if random_when_unseen and not located:
            a = randint(s.rng[p], n_actions)
        return a

    all_steps, all_returns = [], []
    for episode in range(episodes):
        pursuit_reset(px, py, qx, qy, config.width, config.height, env_rng)
        epsilon = exploration_parameter(c.explore, episode)
        totals = np.zeros(n_pred)
        now = 0
        for p in range(n_pred):
            begin_episode(c, predator(p)[0], episode)
            actions[p] = decide(p, now, epsilon)
        steps = 0
        while True:
            captured = pursuit_step(px, py, qx, qy, actions, rewards, config.width, config.height, MOVE_REWARD,
                                    CAPTURE_REWARD, config.walk_in_capture, env_rng) != NO_CAPTURE
            steps += 1
            totals += rewards
            for p in range(n_pred):
                ensemble_reward(c, *predator(p), actions[p], rewards[p])
            after = 1 - now
            next_actions = [0 if captured else decide(p, after, epsilon) for p in range(n_pred)]
            for p in updating:
                ensemble_learn(c, *predator(p), now, actions[p], rewards[p], next_actions[p], captured, n_actions)
            if captured:
                break
            actions[:] = next_actions
            now = after
        for p in range(n_pred):
            end_episode(c, predator(p)[0], totals[p])
        all_steps.append(steps)
        all_returns.append(totals.copy())
    return np.array(all_steps), np.array(all_returns), W


@pytest.mark.parametrize("cooperation, spec", [("policy", single()), ("policy", three("bc")),
                                               ("independent", single()), (MIXED, three("mv"))])
def test_loop_matches_the_python_replay(cooperation, spec):
    rec = run_pursuit(spec, cooperation=cooperation, runs=1, episodes=25, seed=4, keep_state=True)
    steps, returns, W = replay(spec, cooperation, 25, 4, updating=(0, 1))
    np.testing.assert_array_equal(rec.steps[0], steps)
    np.testing.assert_array_equal(rec.returns[0], returns)
    np.testing.assert_array_equal(rec.state.W[0], W)


def test_shared_value_function_learns_from_both_predators():
    """Sharing policies: the one value function is updated once per predator's transition, twice a step."""
    spec = single()
    rec = run_pursuit(spec, cooperation="policy", runs=1, episodes=25, seed=4, keep_state=True)
    W = rec.state.W[0]
    assert W.shape == (1, 5, 26)  # one value function for both predators
    _, _, W_both = replay(spec, "policy", 25, 4, updating=(0, 1))
    _, _, W_first = replay(spec, "policy", 25, 4, updating=(0,))
    np.testing.assert_array_equal(W, W_both)
    assert not np.array_equal(W, W_first)


def test_shared_value_function_one_step_counts():
    """With one-step Q-learning (α = 1, γ = 0) every update sets Q(s, a) to its reward, so the entries the shared
    table holds are exactly the (state, action) pairs the two predators visited — both predators', not one's."""
    spec = EnsembleSpec((LearnerSpec("q", alpha=1.0, gamma=0.0),), rule="mv", exploration=EXPLORATION)
    rec = run_pursuit(spec, cooperation="policy", runs=1, episodes=30, seed=9, keep_state=True)
    W = rec.state.W[0, 0, :4]
    touched_both = replay(spec, "policy", 30, 9, updating=(0, 1))[2][0, :4] != 0
    touched_first = replay(spec, "policy", 30, 9, updating=(0,))[2][0, :4] != 0
    np.testing.assert_array_equal(W != 0, touched_both)
    assert touched_both.sum() > touched_first.sum()
    assert set(np.unique(W[W != 0])) <= {MOVE_REWARD, CAPTURE_REWARD}


def test_independent_predators_do_not_share():
    """Independent learners: predator 1's block is not touched when only predator 0 learns."""
    _, _, W = replay(single(), "independent", 20, 4, updating=(0,))
    assert W[:, :, :26].any() and not W[:, :, 26:].any()


# --------------------------------------------------------------------------- learning (§5.2 settings)


@pytest.fixture(scope="module")
def learned():
    conditions = {"independent": (single(), "independent"), "sensation": (single(), "sensation"),
                  "policy": (single(), "policy"), "AMRLS policy": (three("mv"), "policy"),
                  "AMRLS mixed": (three("bc"), MIXED)}
    return {label: run_pursuit(spec, cooperation=coop, runs=10, episodes=400, seed=21)
            for label, (spec, coop) in conditions.items()}


@pytest.mark.parametrize("label", ["independent", "sensation", "policy", "AMRLS policy", "AMRLS mixed"])
def test_learning_beats_the_random_baseline_by_far(learned, label):
    rec = learned[label]
    first, last = rec.steps[:, :10].mean(), rec.steps[:, -100:].mean()
    # Observed over 5 seeds: first ten episodes 46-69 steps, last hundred 25-30; random predators about 102.
    assert last < 40
    assert first > 1.3 * last
    assert rec.captured.all()


def test_sharing_policies_learns_faster_early(learned):
    """Twice the updates per step: shorter early episodes than independent learners (Fig. 5.6's claim)."""
    # Observed over 5 seeds, first 50 episodes: 33-38 steps (policy) against 36-45 (independent); seed 21: 33.5, 42.1.
    assert learned["policy"].steps[:, :50].mean() < learned["independent"].steps[:, :50].mean()


def test_random_when_unseen_switch():
    on = run_pursuit(single(), runs=3, episodes=30, seed=1)
    off = run_pursuit(single(), runs=3, episodes=30, seed=1, random_when_unseen=False)
    assert not np.array_equal(on.steps, off.steps)
    assert off.captured.all()


def test_every_rule_runs_with_weights():
    for rule in ("wmv", "wbc", "wap", "qv"):
        spec = EnsembleSpec(tuple(q_lambda(lam) for lam in (0.1, 0.5, 0.8)), rule=rule,
                            weights=WeightSpec("accumulative"), exploration=EXPLORATION)
        rec = run_pursuit(spec, cooperation="independent", runs=2, episodes=40, seed=0, keep_state=True)
        assert rec.captured.all()
        w = rec.state.weights
        assert (w >= 1).all() and (w == np.round(w)).all()
        # Accumulative weights count a predator's own agreements: at most one per step.
        assert (w - 1 <= rec.steps.sum(axis=1).repeat(2)[:, None]).all()


def test_other_codings_and_sizes_run():
    config = PursuitConfig(width=6, height=5, n_predators=3, visual_depth=1, coding="relative_joint")
    rec = run_pursuit(single(), cooperation="sensation", config=config, runs=2, episodes=20, seed=0, keep_state=True)
    assert rec.returns.shape == (2, 20, 3) and rec.captured.all()
    assert rec.state.W.shape[-1] == 3 * ((2 * 5 + 1) ** 2 + 1) ** 2
    rec = run_pursuit(single(), config=PursuitConfig(coding="absolute"), runs=1, episodes=5, seed=0)
    assert rec.captured.all()


def test_bench_pursuit_returns_rates():
    rates = bench_pursuit(episodes=5)
    assert np.isfinite(rates.best) and rates.best >= rates.median > 0
