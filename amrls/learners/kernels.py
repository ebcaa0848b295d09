"""TD update kernels of §3.3 for learners that are linear over sparse binary features.

Every learner keeps a weight matrix ``W`` of shape ``(n_actions + 1, n_features)``:
``Q(s, a) = Σ_{f ∈ active(s)} W[a, f]`` (Eq. 2.9 with binary features), and the
extra last row holds the critic ``V(s) = Σ_f W[n_actions, f]`` of the
actor–critic. Tabular learning is one active feature per state.

Eligibility traces are sparse: a list of ``(slot, value)`` entries,
where ``slot = row · n_features + feature`` is the pair's index into the
flattened ``W``, plus a dense map ``pos[row, feature]`` from a pair to its list
entry (−1 when absent). An entry is dropped once it decays below ``cutoff``, so
a step costs O(active traces), not O(table). Slots are unsigned 32-bit: one
load per trace instead of a (row, feature) pair, and no negative-index
wraparound in the per-trace loop, which is where a step spends its time.

One step, in the order of Sutton & Barto's backward-view algorithms:
1. compute the TD error δ from Q(s_t, ·) (fresh) and the bootstrap values at
   s_{t+1} computed *before* this update (the Q_{k−1} of Eqs. 3.1–3.8);
2. mark (a_t, f) for the active features f of s_t: +1 (accumulating, Eq. 2.3)
   or set to 1 (replacing, Eq. 2.4);
3. ``W += step · δ · e`` over the live traces (Eq. 2.11), and in the same
   pass decay every trace by γλ (Eq. 2.13); Watkins Q(λ) instead zeroes all
   traces when a_{t+1} is not greedy (Eq. 3.6).
With λ = 0 step 3 empties the list, which makes one-step Q-learning (Eq. 3.2)
and SARSA (Eq. 3.1) the λ = 0 cases of the same kernel.

``BARTO_AC`` is Barto, Sutton & Anderson's (1983) adaptive critic (ASE/ACE) as
in Sutton & Anderson's ``pole.c``, for two actions (0 = left, 1 = right); it
has its own kernel, :func:`barto_ac_update`; :func:`td_update` and the
ensemble's :func:`learner_update` dispatch on the algorithm's code to the
kernel its registration names (:data:`LEARNER_KERNELS`, filled from
``amrls.learners.spec.ALGORITHMS``).
Its actor is one weight ``w`` per feature, stored in row 1 (the push-right
row) while row 0 stays 0, so the action values are ``(0, w)``: the decision
(argmax) is "right iff w > 0" and Boltzmann with T = 1 gives exactly the ASE's
``(1 − σ(w), σ(w))``. Its actor traces are signed, so it drops traces on
``|e| < cutoff``.
"""

from __future__ import annotations

from amrls.utils.jit import CodeTable, flat_view, kernel

SARSA = 0  # SARSA and SARSA(λ), Eqs. (3.1), (3.3)–(3.4)
Q_LEARNING = 1  # Q-learning and Watkins Q(λ), Eqs. (3.2), (3.5)–(3.6)
ACTOR_CRITIC = 2  # AC(λ), §3.3 "Actor Critic"
R_LEARNING = 3  # R-learning, Eqs. (3.7)–(3.8)
BARTO_AC = 4  # AC(λ) in the style of Barto et al.'s adaptive critic (ASE/ACE, pole.c)

ACCUMULATING = 0
REPLACING = 1

# Columns of the float parameter row of one learner. P_LAMBDA_CRITIC (the critic's
# λ_v) is read only by BARTO_AC.
P_ALPHA, P_BETA, P_GAMMA, P_LAMBDA, P_CUTOFF, P_POLICY_PARAM, P_LAMBDA_CRITIC = range(7)
N_FLOAT_PARAMS = 7
# Columns of the integer parameter row of one learner. I_FAULT: an injected fault (LearnerSpec.fault),
# for measuring the fault tolerance the dissertation claims (§3.2; amrls.ensemble.ensemble_select).
I_ALGORITHM, I_TRACE, I_POLICY, I_FAULT = range(4)
N_INT_PARAMS = 4
# Fault codes (I_FAULT). FROZEN and NAN need no kernel branch: a frozen learner has α = β = 0 (its TD
# error is still measured), a NaN learner starts with NaN weights (amrls.ensemble.allocate_state).
HEALTHY, FAULT_RANDOM, FAULT_ARGMIN, FAULT_FROZEN, FAULT_NAN = range(5)

# BARTO_AC: the actor weight w of a feature lives in row BARTO_ACTOR_ROW (push
# right); the ASE needs exactly BARTO_N_ACTIONS actions. pole.c clips only the
# sigmoid's argument, to ±SIGMOID_CLIP (prob_push_right), never w itself.
SIGMOID_CLIP = 50.0
BARTO_ACTOR_ROW = 1
BARTO_N_ACTIONS = 2


@kernel
def state_values(W, features, n_active, n_rows, out):
    """``out[row] = Σ_k W[row, features[k]]`` over the ``n_active`` active features, for every row (Q, then V)."""
    if n_active == 1:  # tabular: a column read, without the inner loop's setup
        feature = features[0]
        for row in range(n_rows):
            out[row] = W[row, feature]
        return
    for row in range(n_rows):
        acc = 0.0
        for k in range(n_active):
            acc += W[row, features[k]]
        out[row] = acc


@kernel
def clear_traces(trace_slot, trace_count, pos, learner):
    """Forget every trace of ``learner`` (start of an episode, or Watkins' cut)."""
    flat_pos = flat_view(pos)
    for j in range(trace_count[learner]):
        flat_pos[trace_slot[j]] = -1
    trace_count[learner] = 0


@kernel
def _drop_trace(trace_slot, trace_value, flat_pos, j, n):
    """Remove list entry ``j`` of ``n`` by moving the last entry into it; returns the new length."""
    flat_pos[trace_slot[j]] = -1
    n -= 1
    if j != n:
        trace_slot[j] = trace_slot[n]
        trace_value[j] = trace_value[n]
        flat_pos[trace_slot[j]] = j
    return n


@kernel(inline='always')
def _apply_trace(flat_W, trace_slot, trace_value, flat_pos, j, n, step, decay, cutoff):
    """Eq. (2.11) for list entry ``j`` (``W += step · e``), then decay it (Eq. 2.13); returns the list length.

    The entry is dropped once ``|e|`` falls below ``cutoff`` (only the ASE's
    actor traces are signed; every other trace is positive).
    """
    slot = trace_slot[j]
    e = trace_value[j]
    flat_W[slot] += step * e
    e *= decay
    trace_value[j] = e
    if abs(e) < cutoff:
        n = _drop_trace(trace_slot, trace_value, flat_pos, j, n)
    return n


@kernel
def _add_trace(trace_slot, trace_value, trace_count, flat_pos, learner, slot, amount, replacing):
    """Add ``amount`` (any sign) to the trace of ``slot``, or set it to ``amount`` when ``replacing`` (Eq. 2.4).

    A new trace goes at the end of the list; when the list is full, the
    weakest trace (smallest ``|e|``) makes room.
    """
    j = flat_pos[slot]
    if j >= 0:
        trace_value[j] = amount if replacing else trace_value[j] + amount
        return
    n = trace_count[learner]
    if n == trace_value.shape[0]:
        weakest = 0
        for k in range(1, n):
            if abs(trace_value[k]) < abs(trace_value[weakest]):
                weakest = k
        n = _drop_trace(trace_slot, trace_value, flat_pos, weakest, n)
    trace_slot[n] = slot
    trace_value[n] = amount
    flat_pos[slot] = n
    trace_count[learner] = n + 1


@kernel
def barto_ac_update(
    learner,
    float_params,
    W,
    trace_slot,
    trace_value,
    trace_count,
    pos,
    features_t,
    n_active_t,
    a_t,
    r_t1,
    values_t1,
    terminal,
    n_actions,
):
    """One step of Barto, Sutton & Anderson's ASE/ACE (``pole.c``) for the executed action ``a_t``.

    With y = 1 if a_t = 1 (right) else 0, for the active features f of s_t:
    ``e[f] += (1 − λ_w)(y − ½)`` and ``x̄[f] += (1 − λ_v)``; then
    ``r̂ = r + γ·p(t) − p(t−1)`` with ``p(t−1) = V(s_t)`` and ``p(t) = V(s_t1)``
    taken before this update (0 at a terminal s_t1); then over every live trace
    ``w += α·r̂·e``, ``v += β·r̂·x̄``, ``e *= λ_w``, ``x̄ *= λ_v`` — or zeroed
    when s_t1 is terminal. ``w`` is row ``BARTO_ACTOR_ROW``, ``v`` row
    ``n_actions``. Returns r̂.

    As in pole.c, ``w`` itself is not bounded: pole.c clips only the argument
    of its sigmoid to ±``SIGMOID_CLIP`` so that ``exp`` stays finite. Here the
    policy is Boltzmann over ``(0, w)``, which is finite for any ``w`` and equals
    σ(clip(w, ±50)) to within σ(−50) ≈ 2e−22. (Clipping ``w`` itself to ±50 is
    a different learner: with α = 1000 one step then undoes all a box has
    learned, and on cart-pole it no longer learns to balance in 1,000 failures.)
    """
    alpha = float_params[P_ALPHA]
    beta = float_params[P_BETA]
    gamma = float_params[P_GAMMA]
    lam_w = float_params[P_LAMBDA]
    lam_v = float_params[P_LAMBDA_CRITIC]
    cutoff = float_params[P_CUTOFF]

    p_old = 0.0
    for k in range(n_active_t):
        p_old += W[n_actions, features_t[k]]
    p_new = 0.0 if terminal else values_t1[n_actions]
    delta = r_t1 + gamma * p_new - p_old

    y = 1.0 if a_t == 1 else 0.0  # the executed action: 1 pushes right
    actor_mark = (1.0 - lam_w) * (y - 0.5)
    critic_mark = 1.0 - lam_v
    n_columns = W.shape[1]
    flat_W = flat_view(W)
    flat_pos = flat_view(pos)
    critic_start = n_actions * n_columns  # slots of row n_actions (v) start here
    for k in range(n_active_t):
        _add_trace(trace_slot, trace_value, trace_count, flat_pos, learner,
                   BARTO_ACTOR_ROW * n_columns + features_t[k], actor_mark, False)
        _add_trace(trace_slot, trace_value, trace_count, flat_pos, learner, critic_start + features_t[k],
                   critic_mark, False)

    decay_w = 0.0 if terminal else lam_w
    decay_v = 0.0 if terminal else lam_v
    n = trace_count[learner]
    for j in range(n - 1, -1, -1):
        critic = trace_slot[j] >= critic_start  # v moves with β and decays by λ_v; w with α and λ_w
        n = _apply_trace(flat_W, trace_slot, trace_value, flat_pos, j, n, (beta if critic else alpha) * delta,
                         decay_v if critic else decay_w, cutoff)
    trace_count[learner] = n
    return delta


@kernel(inline='always')
def linear_td_update(  # noqa: C901  (one compiled kernel: the TD updates share the trace loop)
    learner,
    int_params,
    float_params,
    W,
    rho,
    trace_slot,
    trace_value,
    trace_count,
    pos,
    features_t,
    n_active_t,
    a_t,
    r_t1,
    values_t1,
    a_t1,
    terminal,
    n_actions,
):
    """One TD(λ) update of a SARSA, Q, AC or R learner ``learner`` for the transition (s_t, a_t, r_t1, s_t1, a_t1).

    ``values_t1`` holds Q(s_t1, ·) and, at index ``n_actions``, V(s_t1), taken
    before this update; at a terminal s_t1 the bootstrap is 0. ``rho`` is the
    per-learner array of R-learning's average rewards. Returns δ.
    """
    algorithm = int_params[I_ALGORITHM]
    replacing = int_params[I_TRACE] == REPLACING
    alpha = float_params[P_ALPHA]
    beta = float_params[P_BETA]
    gamma = float_params[P_GAMMA]
    lam = float_params[P_LAMBDA]
    cutoff = float_params[P_CUTOFF]

    q_sa = 0.0
    for k in range(n_active_t):
        q_sa += W[a_t, features_t[k]]

    max_t1 = 0.0
    greedy_t1 = True
    if not terminal and (algorithm == Q_LEARNING or algorithm == R_LEARNING):  # the greedy targets
        max_t1 = values_t1[0]
        for a in range(1, n_actions):
            max_t1 = max(max_t1, values_t1[a])
        greedy_t1 = values_t1[a_t1] >= max_t1 - 1e-12

    if algorithm == SARSA:
        bootstrap = 0.0 if terminal else values_t1[a_t1]
        delta = r_t1 + gamma * bootstrap - q_sa
    elif algorithm == Q_LEARNING:
        delta = r_t1 + gamma * max_t1 - q_sa
    elif algorithm == ACTOR_CRITIC:
        v_t = 0.0
        for k in range(n_active_t):
            v_t += W[n_actions, features_t[k]]
        bootstrap = 0.0 if terminal else values_t1[n_actions]
        delta = r_t1 + gamma * bootstrap - v_t
    elif algorithm == R_LEARNING:  # Eq. (3.8): undiscounted, relative to the average reward ρ
        delta = r_t1 - rho[learner] + max_t1 - q_sa
    else:
        raise ValueError("amrls: linear_td_update runs SARSA, Q, AC and R learners only")

    n_columns = W.shape[1]
    flat_W = flat_view(W)
    flat_pos = flat_view(pos)
    critic_start = n_actions * n_columns  # slots of the critic row start here
    # Visit (a_t, f): add 1 (accumulating, Eq. 2.3) or set it to 1 (replacing, Eq. 2.4).
    for k in range(n_active_t):
        _add_trace(trace_slot, trace_value, trace_count, flat_pos, learner, a_t * n_columns + features_t[k], 1.0,
                   replacing)
        if algorithm == ACTOR_CRITIC:
            _add_trace(trace_slot, trace_value, trace_count, flat_pos, learner, critic_start + features_t[k], 1.0,
                       replacing)

    # Eq. (3.6): after a non-greedy action the history no longer informs the greedy
    # target, so Watkins' Q(λ) cuts every trace; so does the end of an episode.
    cut = terminal or (algorithm == Q_LEARNING and not greedy_t1)
    decay = 0.0 if cut else (lam if algorithm == R_LEARNING else gamma * lam)
    # One pass, last entry first: apply Eq. (2.11), decay (Eq. 2.13), and drop the
    # entries below the cutoff by moving the last live entry (already visited) in.
    n = trace_count[learner]
    if algorithm == ACTOR_CRITIC:  # the actor's preferences move with α, the critic's values with β
        for j in range(n - 1, -1, -1):
            step = beta * delta if trace_slot[j] >= critic_start else alpha * delta
            n = _apply_trace(flat_W, trace_slot, trace_value, flat_pos, j, n, step, decay, cutoff)
    else:  # one step size: a loop without the per-trace test is a quarter faster
        for j in range(n - 1, -1, -1):
            n = _apply_trace(flat_W, trace_slot, trace_value, flat_pos, j, n, alpha * delta, decay, cutoff)
    trace_count[learner] = n

    if algorithm == R_LEARNING:
        # ρ moves only when a_t is (after the update) greedy in s_t, Eq. (3.8).
        best_t = -1e300
        q_sa_new = 0.0
        for a in range(n_actions):
            acc = 0.0
            for k in range(n_active_t):
                acc += W[a, features_t[k]]
            best_t = max(best_t, acc)
            if a == a_t:
                q_sa_new = acc
        if q_sa_new >= best_t - 1e-12:
            rho[learner] += beta * (r_t1 - rho[learner] + max_t1 - best_t)
    return delta


#: The learners' kernels by algorithm code, filled by the algorithms' registration
#: (:data:`amrls.learners.spec.ALGORITHMS`).
LEARNER_KERNELS = CodeTable("learner", "learner algorithm")
#: The arguments a learner's kernel may read (each algorithm's registration names the ones it reads).
TD_ARGUMENTS = ("learner, int_params, float_params, W, rho, trace_slot, trace_value, trace_count, pos, features_t, "
                "n_active_t, a_t, r_t1, values_t1, a_t1, terminal, n_actions")
learner_update = LEARNER_KERNELS.dispatcher("learner_update", TD_ARGUMENTS)
"""``learner_update(kernels, algorithm, <TD_ARGUMENTS>)``: the TD update of a learner of code ``algorithm``,
compiled for the learner codes of ``kernels`` (a :class:`~amrls.utils.jit.KernelSet`) only; returns δ."""
#: Every registered algorithm (set by amrls.learners.spec): what :func:`td_update` compiles.
ALL_LEARNERS = None


@kernel(inline='always')
def td_update(learner, int_params, float_params, W, rho, trace_slot, trace_value, trace_count, pos, features_t,
              n_active_t, a_t, r_t1, values_t1, a_t1, terminal, n_actions):
    """One TD(λ) update of learner ``learner`` for the transition (s_t, a_t, r_t1, s_t1, a_t1), any algorithm.

    The kernel of the algorithm ``int_params[I_ALGORITHM]``: :func:`linear_td_update`, or for
    ``BARTO_AC`` :func:`barto_ac_update` (which returns the internal reinforcement r̂). Every registered
    algorithm is compiled in; the ensemble's kernels use :func:`learner_update`, which compiles only the
    algorithms of its ensemble.
    """
    return learner_update(ALL_LEARNERS, int_params[I_ALGORITHM], learner, int_params, float_params, W, rho,
                          trace_slot, trace_value, trace_count, pos, features_t, n_active_t, a_t, r_t1, values_t1,
                          a_t1, terminal, n_actions)
