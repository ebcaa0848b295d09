"""Policies of GARL (dissertation §4.1.2) as compiled functions over a flat float64 genome.

A chromosome is a flat float64 array (a *genome*); its policy kind says how
an observation ``obs`` (``d = len(obs)`` numbers) becomes an action:

``EBP`` — the exemplar-based policy (§4.1.2, after Ikeda): ``N_g`` exemplars
    ``(s, a)``, stored as ``N_g`` rows of ``d + 1`` numbers (the state, then
    the action as a float). A state takes the action of its *nearest*
    exemplar. Distance scaling (the text gives none): each variable is divided
    by the width of its range ``R_limit`` (the ranges the exemplars are drawn
    in), so that metres, m/s and radians weigh alike; the distance is the
    Euclidean one on the scaled variables, ties go to the first exemplar.
``LCBP`` — the linear coefficient-based policy, Eq. (4.2):
    ``sign(k_1 x + k_2 ẋ + k_3 θ + k_4 θ̇)``, generally ``sign(k · obs)``.
``PCBP`` — the third-order polynomial, Eq. (4.3), its 15 terms in the order
    written: ``1, x, x², ẋ, ẋ², x ẋ, x² ẋ, x ẋ², θ, θ², θ̇, θ̇², θ θ̇, θ² θ̇,
    θ θ̇²``. Generalised (our reading) to any ``d``: the constant, then for
    each consecutive pair ``(a, b)`` of observation variables (position and
    its rate, as in the cart-pole) the seven terms ``a, a², b, b², ab, a²b,
    ab²``; an odd last variable ``a`` alone contributes ``a, a²``.
``BOXES`` — not in Chapter 4: one weight per box of Barto et al.'s 162
    boxes (push right iff the box's weight is positive). It is how a trained
    AC(λ) (``barto_ac``) actor is evaluated on the same start states as the
    GARL policies (Table 4.1).

Two actions (the cart-pole): ``sign(·) > 0`` is action 1 (push right), else
action 0 (push left); ``sign(0)`` is read as push left. More actions: the CBP
genome holds one coefficient row per action and the action is the row of the
largest value (the first on ties); with two actions this is not used, the
genome is the dissertation's single row.
"""

from __future__ import annotations

import numpy as np

from amrls.features.encoders import boxes_162, nearest_point
from amrls.utils.jit import kernel

EBP, LCBP, PCBP, BOXES = 0, 1, 2, 3
POLICY_KINDS = {"ebp": EBP, "lcbp": LCBP, "pcbp": PCBP, "boxes": BOXES}
"""Policy kind names (CLI, saved files) → codes of the compiled functions."""
KIND_NAMES = {code: name for name, code in POLICY_KINDS.items()}
N_BOXES = 162


def kind_code(kind) -> int:
    """The code of a policy kind given by name or code; a ``ValueError`` names the known ones."""
    if isinstance(kind, str) and kind.lower() in POLICY_KINDS:
        return POLICY_KINDS[kind.lower()]
    if isinstance(kind, (int, np.integer)) and not isinstance(kind, bool) and kind in KIND_NAMES:
        return int(kind)
    raise ValueError(f"unknown policy kind {kind!r}; known: {', '.join(POLICY_KINDS)}")


def n_terms(obs_size: int) -> int:
    """How many terms the generalised Eq. (4.3) has for ``obs_size`` variables (15 for the cart-pole's 4)."""
    return 1 + 7 * (obs_size // 2) + 2 * (obs_size % 2)


def linear_terms(obs_size: int, n_actions: int) -> np.ndarray:
    """Positions, in a PCBP genome, of the coefficients of the first-order terms of Eq. (4.3) (x, ẋ, θ, θ̇
    for the cart-pole: 1, 3, 8, 10), in every coefficient row."""
    row = [1 + 7 * k + off for k in range(obs_size // 2) for off in (0, 2)]
    if obs_size % 2:
        row.append(1 + 7 * (obs_size // 2))
    rows = 1 if n_actions == 2 else n_actions
    width = n_terms(obs_size)
    return np.array([r * width + j for r in range(rows) for j in row], dtype=np.int64)


def genome_size(kind, obs_size: int, n_actions: int, n_exemplars: int = 0) -> int:
    """The length of a genome of ``kind`` for a task of ``obs_size`` observed variables and ``n_actions`` actions."""
    code = kind_code(kind)
    if n_actions < 2:
        raise ValueError(f"a policy needs at least 2 actions, got {n_actions}")
    rows = 1 if n_actions == 2 else n_actions
    if code == EBP:
        if isinstance(n_exemplars, bool) or not isinstance(n_exemplars, (int, np.integer)) or n_exemplars < 1:
            raise ValueError(f"an EBP needs N_g ≥ 1 exemplars, got {n_exemplars!r}")
        return int(n_exemplars) * (obs_size + 1)
    if code == LCBP:
        return rows * obs_size
    if code == PCBP:
        return rows * n_terms(obs_size)
    if obs_size != 4 or n_actions != 2:
        raise ValueError("the boxes policy is the cart-pole's (4 observed variables, 2 actions)")
    return N_BOXES


@kernel(inline="always")
def polynomial_terms(obs, out):
    """The terms of the generalised Eq. (4.3) of ``obs`` into ``out`` (module docstring); returns their number."""
    d = obs.shape[0]
    out[0] = 1.0
    n = 1
    for j in range(0, d - 1, 2):
        a = obs[j]
        b = obs[j + 1]
        out[n] = a
        out[n + 1] = a * a
        out[n + 2] = b
        out[n + 3] = b * b
        out[n + 4] = a * b
        out[n + 5] = a * a * b
        out[n + 6] = a * b * b
        n += 7
    if d % 2 == 1:
        a = obs[d - 1]
        out[n] = a
        out[n + 1] = a * a
        n += 2
    return n


@kernel(inline="always")
def nearest_exemplar(genome, n_exemplars, obs, scale):
    """Index of the exemplar of an EBP genome nearest to ``obs`` (Euclidean after multiplying by ``scale``).

    Ties go to the lowest index. Squared distances are compared, each one
    summed over the variables in order as ``(s_j·scale_j − obs_j·scale_j)²``,
    the arithmetic of the evaluator's prepared exemplars (:func:`prepare_ebp`),
    so both find the same exemplar. The search is
    :func:`amrls.features.encoders.nearest_point` over the genome's rows (the
    prototype feature map's, so a map over the exemplars finds the same one).
    """
    return nearest_point(genome, obs.shape[0] + 1, n_exemplars, obs, scale)


@kernel
def prepare_ebp(genome, scale, prep):
    """An EBP genome laid out for the evaluator: ``prep[j, i]`` = variable ``j`` of exemplar ``i`` times
    ``scale[j]``, ``prep[d, i]`` its action. Variable by variable, the distances to every exemplar are then
    one contiguous loop that the compiler vectorises (:func:`ebp_action`)."""
    d = scale.shape[0]
    n = prep.shape[1]
    for i in range(n):
        for j in range(d):
            prep[j, i] = genome[i * (d + 1) + j] * scale[j]
        prep[d, i] = genome[i * (d + 1) + d]


@kernel(inline="always")
def linear_value(genome, offset, obs):
    """``Σ_j genome[offset + j]·obs_j``, summed in order from 0.0: Eq. (4.2)'s ``k · obs``."""
    acc = 0.0
    for j in range(obs.shape[0]):
        acc += genome[offset + j] * obs[j]
    return acc


@kernel(inline="always")
def decide(value, genome, obs, n_actions):
    """A coefficient policy's action from ``value(genome, offset, obs)`` of each coefficient row: two actions,
    1 iff the one row's value is > 0 (the ``sign`` of Eqs. 4.2–4.3, ``sign(0)`` read as 0); more, the row of
    the largest value (the first on ties), the rows ``len(genome) / n_actions`` numbers apart."""
    if n_actions == 2:
        return 1 if value(genome, 0, obs) > 0.0 else 0
    width = genome.shape[0] // n_actions
    best = 0
    best_value = -np.inf
    for a in range(n_actions):
        row_value = value(genome, a * width, obs)
        if row_value > best_value:
            best_value = row_value
            best = a
    return best


@kernel(inline="always")
def lcbp_action(genome, obs, scale, prep, n_actions, work):
    """Eq. (4.2): the evaluator's LCBP step (``scale``, ``prep``, ``work`` unused)."""
    return decide(linear_value, genome, obs, n_actions)


@kernel(inline="always")
def polynomial_value(genome, offset, obs):
    """``Σ_k genome[offset + k]·term_k(obs)`` over the terms of the generalised Eq. (4.3) (module docstring),
    summed in the order of :func:`polynomial_terms` from 0.0 — the same number as the dot product of a
    coefficient row with those terms, without storing them."""
    d = obs.shape[0]
    acc = 0.0
    acc += genome[offset] * 1.0
    n = offset + 1
    for j in range(0, d - 1, 2):
        a = obs[j]
        b = obs[j + 1]
        acc += genome[n] * a
        acc += genome[n + 1] * (a * a)
        acc += genome[n + 2] * b
        acc += genome[n + 3] * (b * b)
        acc += genome[n + 4] * (a * b)
        acc += genome[n + 5] * (a * a * b)
        acc += genome[n + 6] * (a * b * b)
        n += 7
    if d % 2 == 1:
        a = obs[d - 1]
        acc += genome[n] * a
        acc += genome[n + 1] * (a * a)
    return acc


@kernel(inline="always")
def polynomial_value4(genome, offset, obs):
    """:func:`polynomial_value` of four variables, Eq. (4.3) as printed (x, ẋ, θ, θ̇), its 15 terms written out
    so that they and the coefficients stay in registers: the same sums in the same order."""
    x, x_dot, theta, theta_dot = obs[0], obs[1], obs[2], obs[3]
    acc = 0.0
    acc += genome[offset] * 1.0
    acc += genome[offset + 1] * x
    acc += genome[offset + 2] * (x * x)
    acc += genome[offset + 3] * x_dot
    acc += genome[offset + 4] * (x_dot * x_dot)
    acc += genome[offset + 5] * (x * x_dot)
    acc += genome[offset + 6] * (x * x * x_dot)
    acc += genome[offset + 7] * (x * x_dot * x_dot)
    acc += genome[offset + 8] * theta
    acc += genome[offset + 9] * (theta * theta)
    acc += genome[offset + 10] * theta_dot
    acc += genome[offset + 11] * (theta_dot * theta_dot)
    acc += genome[offset + 12] * (theta * theta_dot)
    acc += genome[offset + 13] * (theta * theta * theta_dot)
    acc += genome[offset + 14] * (theta * theta_dot * theta_dot)
    return acc


@kernel(inline="always")
def pcbp_action(genome, obs, scale, prep, n_actions, work):
    """Eq. (4.3): the evaluator's PCBP step, :func:`decide` over :func:`polynomial_value` (``scale``,
    ``prep``, ``work`` unused)."""
    return decide(polynomial_value, genome, obs, n_actions)


@kernel(inline="always")
def pcbp4_action(genome, obs, scale, prep, n_actions, work):
    """:func:`pcbp_action` for four observed variables (the cart-pole), over :func:`polynomial_value4`:
    about 1.6× the evaluator's steps per second of the loop over pairs, whose trip count the compiler
    does not see there."""
    return decide(polynomial_value4, genome, obs, n_actions)


LARGEST_INT64 = np.int64(0x7FFFFFFFFFFFFFFF)


@kernel(inline="always")
def ebp_action(genome, obs, scale, prep, n_actions, work):
    """The evaluator's EBP step over exemplars laid out by :func:`prepare_ebp` (``prep``, ``d + 1`` rows):
    the squared distances go into ``work[:N_g]``, then the first nearest exemplar gives the action — the
    same exemplar as :func:`nearest_exemplar` (the same sums, in the same order).

    The search is two passes the compiler vectorises, not one compare-and-branch per exemplar: the least
    distance, then the first exemplar at it. The least is taken over the distances' bit patterns read as
    integers (``work.view(int64)``), which for the non-negative numbers that squared distances are order
    exactly as the numbers do; a float minimum does not vectorise without fast-math flags, which would
    reach every other operation of the inlined episode loop. A NaN observation (every distance NaN)
    takes exemplar 0, as the scalar search does. Four variables (the cart-pole) have their own loop with
    the variables in registers, which also takes the least in the same pass: 1.5× the steps per second
    of a compare per exemplar, and about three times the general loop.
    """
    d = prep.shape[0] - 1
    n = prep.shape[1]
    bits = work.view(np.int64)
    least = LARGEST_INT64
    if d == 4:
        o0, o1, o2, o3 = obs[0] * scale[0], obs[1] * scale[1], obs[2] * scale[2], obs[3] * scale[3]
        for i in range(n):
            a = prep[0, i] - o0
            b = prep[1, i] - o1
            c = prep[2, i] - o2
            e = prep[3, i] - o3
            work[i] = a * a + b * b + c * c + e * e
            least = min(least, bits[i])
    else:
        for i in range(n):
            work[i] = 0.0
        for j in range(d):
            o = obs[j] * scale[j]
            for i in range(n):
                diff = prep[j, i] - o
                work[i] += diff * diff
        for i in range(n):
            least = min(least, bits[i])
    best = n
    for i in range(n):  # the first index at the least: a minimum over indices, which vectorises too
        best = min(best, i if bits[i] == least else n)
    return int(prep[d, best if best < n else 0])


@kernel(inline="always")
def boxes_action(genome, obs, scale, prep, n_actions, work):
    """Barto's boxes: push right iff the weight of ``obs``'s box is positive (none: left; the episode has failed)."""
    count = boxes_162(obs[0], obs[1], obs[2], obs[3], work)
    if count < 1:
        return 0
    return 1 if genome[int(work[0])] > 0.0 else 0


ACTIONS = {EBP: ebp_action, LCBP: lcbp_action, PCBP: pcbp_action, BOXES: boxes_action}
"""The evaluator's step function of each policy kind, ``action(genome, obs, scale, prep, n_actions, work)``."""


def evaluator_action(code: int, obs_size: int):
    """The step function the evaluator runs for policies of kind ``code`` on ``obs_size`` observed variables:
    :data:`ACTIONS`'s, except PCBP on four variables (the cart-pole), which has its terms written out
    (:func:`pcbp4_action`). The choice is made here, once, because a test of the observation's size inside
    the compiled step is not folded away and costs the written-out form most of its gain."""
    if code == PCBP and obs_size == 4:
        return pcbp4_action
    return ACTIONS[code]


@kernel(inline="always")
def policy_action(kind, genome, obs, scale, n_actions, work):
    """The action of the policy ``(kind, genome)`` in observation ``obs`` (module docstring).

    ``scale`` is the EBP's per-variable distance scaling (unused by the
    others); ``work`` a scratch array of at least one number (the boxes'
    index; callers size it by :func:`n_terms`).
    """
    if kind == LCBP:
        return decide(linear_value, genome, obs, n_actions)
    if kind == PCBP:
        return decide(polynomial_value, genome, obs, n_actions)
    if kind == EBP:
        n_exemplars = genome.shape[0] // (obs.shape[0] + 1)
        i = nearest_exemplar(genome, n_exemplars, obs, scale)
        return int(genome[i * (obs.shape[0] + 1) + obs.shape[0]])
    # BOXES: no box (out of bounds: the episode has failed already) pushes left
    count = boxes_162(obs[0], obs[1], obs[2], obs[3], work)
    if count < 1:
        return 0
    return 1 if genome[int(work[0])] > 0.0 else 0
