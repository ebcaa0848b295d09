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

from amrls.features.encoders import boxes_162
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
    so both find the same exemplar.
    """
    d = obs.shape[0]
    width = d + 1
    best = 0
    best_dist = np.inf
    for i in range(n_exemplars):
        base = i * width
        dist = 0.0
        for j in range(d):
            diff = genome[base + j] * scale[j] - obs[j] * scale[j]
            dist += diff * diff
        if dist < best_dist:
            best_dist = dist
            best = i
    return best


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
def _row_decision(genome, values, n_values, n_actions):
    """Two actions: 1 iff ``genome · values > 0`` (the ``sign`` of Eqs. 4.2–4.3); more: argmax over the rows."""
    if n_actions == 2:
        acc = 0.0
        for j in range(n_values):
            acc += genome[j] * values[j]
        return 1 if acc > 0.0 else 0
    best = 0
    best_value = -np.inf
    for a in range(n_actions):
        acc = 0.0
        for j in range(n_values):
            acc += genome[a * n_values + j] * values[j]
        if acc > best_value:
            best_value = acc
            best = a
    return best


@kernel(inline="always")
def lcbp_action(genome, obs, scale, prep, n_actions, work):
    """Eq. (4.2): the evaluator's LCBP step (``prep`` unused)."""
    return _row_decision(genome, obs, obs.shape[0], n_actions)


@kernel(inline="always")
def pcbp_action(genome, obs, scale, prep, n_actions, work):
    """Eq. (4.3): the evaluator's PCBP step; the terms go into ``work``."""
    count = polynomial_terms(obs, work)
    return _row_decision(genome, work, count, n_actions)


@kernel(inline="always")
def ebp_action(genome, obs, scale, prep, n_actions, work):
    """The evaluator's EBP step over exemplars laid out by :func:`prepare_ebp` (``prep``, ``d + 1`` rows):
    the squared distances go into ``work[:N_g]``, then the first nearest exemplar gives the action — the
    same exemplar as :func:`nearest_exemplar` (the same sums, in the same order).

    Four variables (the cart-pole) have their own loop with the variables in registers, about three
    times faster than the general one here.
    """
    d = prep.shape[0] - 1
    n = prep.shape[1]
    if d == 4:
        o0, o1, o2, o3 = obs[0] * scale[0], obs[1] * scale[1], obs[2] * scale[2], obs[3] * scale[3]
        for i in range(n):
            a = prep[0, i] - o0
            b = prep[1, i] - o1
            c = prep[2, i] - o2
            e = prep[3, i] - o3
            work[i] = a * a + b * b + c * c + e * e
    else:
        for i in range(n):
            work[i] = 0.0
        for j in range(d):
            o = obs[j] * scale[j]
            for i in range(n):
                diff = prep[j, i] - o
                work[i] += diff * diff
    best = 0
    best_dist = work[0]
    for i in range(1, n):
        if work[i] < best_dist:
            best_dist = work[i]
            best = i
    return int(prep[d, best])


@kernel(inline="always")
def boxes_action(genome, obs, scale, prep, n_actions, work):
    """Barto's boxes: push right iff the weight of ``obs``'s box is positive (none: left; the episode has failed)."""
    count = boxes_162(obs[0], obs[1], obs[2], obs[3], work)
    if count < 1:
        return 0
    return 1 if genome[int(work[0])] > 0.0 else 0


ACTIONS = {EBP: ebp_action, LCBP: lcbp_action, PCBP: pcbp_action, BOXES: boxes_action}
"""The evaluator's step function of each policy kind, ``action(genome, obs, scale, prep, n_actions, work)``."""


@kernel(inline="always")
def policy_action(kind, genome, obs, scale, n_actions, work):
    """The action of the policy ``(kind, genome)`` in observation ``obs`` (module docstring).

    ``scale`` is the EBP's per-variable distance scaling (unused by the
    others); ``work`` a scratch array of at least :func:`n_terms` numbers
    (PCBP's terms).
    """
    if kind == LCBP:
        return _row_decision(genome, obs, obs.shape[0], n_actions)
    if kind == PCBP:
        count = polynomial_terms(obs, work)
        return _row_decision(genome, work, count, n_actions)
    if kind == EBP:
        n_exemplars = genome.shape[0] // (obs.shape[0] + 1)
        i = nearest_exemplar(genome, n_exemplars, obs, scale)
        return int(genome[i * (obs.shape[0] + 1) + obs.shape[0]])
    # BOXES: no box (out of bounds: the episode has failed already) pushes left
    count = boxes_162(obs[0], obs[1], obs[2], obs[3], work)
    if count < 1:
        return 0
    return 1 if genome[int(work[0])] > 0.0 else 0
