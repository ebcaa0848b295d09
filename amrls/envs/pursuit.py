"""Pursuit domain of dissertation §5.2 (Fig. 5.5): predators, one prey, compiled dynamics and state codings.

Two predators and one prey move on a 10x10 grid; each has four moves (up,
down, left, right); a move into the border leaves the agent where it is; the
prey moves at random; the prey is captured when a predator moves onto its
cell; the capturing predator(s) get +1 and every other move costs -0.1; the
episode ends at the capture (§5.2.1). The predators see the prey only within
a visual depth ``d`` and code what they see with Eq. (5.1). Tan (1993), the
dissertation's [85], is the source of the set-up and of the two cooperation
methods of §5.2.2.

Everything that runs per step is a numba :func:`~amrls.utils.jit.kernel`
(no allocation, all buffers from the caller); the PettingZoo wrapper
(:mod:`amrls.envs.pursuit_pz`) calls the same kernels.

Conventions
-----------
Coordinates: ``x`` is the column (0 = left, grows to the right), ``y`` the row
(0 = bottom, grows upwards), so "the prey is on the right of / above the
predator" means ``dx > 0`` / ``dy > 0``, the signs of Eq. (5.1).

Actions, as in the maze (:mod:`amrls.envs.maze`, Gymnasium's FrozenLake):
``0 = left (x-1), 1 = down (y-1), 2 = right (x+1), 3 = up (y+1)``. Any other
value is treated as "stay" by :func:`move` (no caller in this package uses
that; it only keeps the kernel total).

State arrays (one episode's whole state; int64, mutated in place):
``pred_x, pred_y`` of shape ``(n_predators,)`` and ``prey_x, prey_y`` of
shape ``(1,)`` (length-1 arrays so that kernels can move the prey in place).
The per-run random stream is a length-4 uint64 xoshiro256** state
(:mod:`amrls.utils.rng`).

Decisions the text leaves open
------------------------------
* **Initial placement** (:func:`pursuit_reset`): every agent on a distinct
  cell, uniformly over all such placements (rejection sampling: predator 0,
  ..., predator n-1, then the prey, each redrawn until its cell is free).
* **Prey moves**: uniformly among the same four moves as the predators
  ("Both predators and prey have four possible actions", §5.2.1); the prey
  never chooses to stay, it stays only when its move bumps into the border.
* **Order within a step** (:func:`pursuit_step`):

  1. every predator moves, simultaneously and independently (predators may
     share a cell; they do not block each other, as in Tan 1993: "more than
     one agent can occupy the same cell");
  2. capture check: every predator whose move ends on the prey's cell has
     captured it (a predator already standing on the prey's cell whose move
     bumps into the border ends there too, and counts); if any did, the
     episode ends here and the prey does not move (:data:`PREDATOR_CAPTURE`);
  3. otherwise the prey moves;
  4. only if ``walk_in_capture`` is set: capture check again, so that a prey
     walking onto a predator's cell is captured too, credited to the
     predator(s) on that cell (:data:`PREY_CAPTURE`).

  By default ``walk_in_capture`` is False, the literal text: "A prey is
  captured when one of the predators moves to the same cell that is occupied
  by the prey" (§5.2.1). A prey that walks onto a predator then shares its
  cell until the next step, where the predators' moves decide (this is the
  only way the centre state of Eq. (5.1), offset (0, 0), is ever observed).
  Since predators move first, a predator and the prey never pass through
  each other: a predator stepping onto the prey's cell catches it before the
  prey moves.

* **Reward** of a step: ``capture_reward`` (+1) to each capturing predator,
  ``move_reward`` (-0.1) to every other predator — including the others on a
  capture step, and including a move that bumped into the border ("-0.1
  reward for each movement"). The prey is not a learner and gets no reward.
* **One random number per step**: :func:`pursuit_step` always draws the prey's
  move (``randint(rng, 4)``) before resolving the step, even when the prey is
  captured before moving, so a stream advances by exactly one draw per step.
* **Visual depth**: :data:`DEFAULT_VISUAL_DEPTH` = 2 (the text does not give
  ``d``; 2 is one of the depths of Tan's experiments, and gives the 26
  relative states of a 5x5 view). "Sees" means Chebyshev distance ``<= d``:
  ``|dx| <= d and |dy| <= d`` (a square ``(2d+1) x (2d+1)`` view, Fig. 5.5).

State codings (``coding``)
--------------------------
:data:`RELATIVE` — Eq. (5.1), used literally:
``s = dx * (2d + 1) + dy + (2d * (d + 1) + 1)`` for a prey at offset
``(dx, dy) = (prey - predator)`` inside the view. This maps the lower-left
cell ``(-d, -d)`` to 1 and the upper-right ``(d, d)`` to ``(2d+1)^2``
(``dx`` is the major index). The one "beyond the visual depth" state is
:data:`NOT_SEEN` = 0, the one value Eq. (5.1) leaves free, so states are
``0 .. (2d+1)^2``: ``(2d+1)^2 + 1`` of them, as in the text (26 for d = 2).

:data:`RELATIVE_JOINT` — "When the state of another predator is taken into
account, there are ((2d+1)^2+1)^2 states" (§5.2.1). We read "the state of
another predator" as its position relative to this predator, coded like the
prey with Eq. (5.1) (0 when it is beyond the view): ``s = s_prey * K +
s_partner`` with ``K = (2d+1)^2 + 1``. The partner of predator ``i`` is
predator ``(i + 1) % n_predators`` (for two predators: the other one).
(Another reading, the partner's own Eq. (5.1) state of the prey, has the same
count but is not implemented.)

:data:`ABSOLUTE` — the predator's cell times the prey's cell, fully observed
whatever ``d``: ``s = (y * W + x) * (W * H) + (prey_y * W + prey_x)``,
``(W * H)^2`` states (10 000 on 10x10); the cooperation mode does not change
it. Note that the dissertation's "absolute state" is something else: an
occupied/free bit per cell of the view, ``2^((2d+1)^2)`` codes. With a single
prey only ``(2d+1)^2 + 1`` of those bit patterns can occur, each in one-to-one
correspondence with a relative state, so that coding is a relabelling of
:data:`RELATIVE` with a huge, mostly unused table; the text reports no
results for it and it is not implemented.

Cooperation modes (``cooperation``, §5.2.2 after Tan 1993)
-----------------------------------------------------------
:data:`INDEPENDENT` — each predator codes only what it sees itself.

:data:`SENSATION` (sharing sensation) — "predators exchange their sensations
and calculate the position of the prey based on the sensations and the
relative position of the predators" (§5.2.2). Positions are shared along with
sensations ("Learners share their position information and the sensations of
the environment", §3.4.6), at any distance. A predator that sees the prey
uses its own offset; one that does not, but whose partner ``j`` (the
lowest-index other predator that sees the prey) does, uses
``(prey - pred_j) + (pred_j - pred_i)``: the partner's sensation plus the
partner's relative position. That offset can reach ``W - 1`` columns and
``H - 1`` rows, beyond ``d``, so under sharing the offset is coded with
Eq. (5.1) over the window of the whole grid, depth ``D = max(W, H) - 1``
(:func:`sensation_depth`): ``(2D + 1)^2 + 1 = (2 max(W, H) - 1)^2 + 1``
states (362 on 10x10), own and shared sightings alike (a prey at the same
offset is the same state whoever saw it); 0 still means nobody sees it. With
:data:`RELATIVE_JOINT` the partner's (always known) offset is coded in the
same window: ``((2D+1)^2 + 1)^2`` states.

*Sharing policies* (the other method of §5.2.2) is a learner-level matter:
every predator observes its independent relative state and all predators
read and update one value function, so it is updated ``n_predators`` times per
step. The environment does not need to know about it.

Random baseline
---------------
:func:`random_baseline` runs episodes with uniformly random predators (one
draw per predator per step, then the prey's) and returns the steps of each
episode up to and including the capture. The dissertation reports 101.06 mean
steps for two random predators on 10x10 (§5.2.2); the number depends on rules
the text does not fix. Measured here (40 000 episodes, standard error about
0.5 for two predators): 102.5 with the default rules, 60.3 with
``walk_in_capture``; with one predator, 209 and 124.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from amrls.envs.maze import ACTION_NAMES, DOWN, LEFT, RIGHT, UP  # the same four moves
from amrls.utils.jit import kernel
from amrls.utils.rng import make_states, randint

__all__ = [
    "ABSOLUTE",
    "ACTION_NAMES",
    "CAPTURE_REWARD",
    "CODINGS",
    "COOPERATIONS",
    "DOWN",
    "LEFT",
    "RIGHT",
    "UP",
    "DEFAULT_HEIGHT",
    "DEFAULT_N_PREDATORS",
    "DEFAULT_VISUAL_DEPTH",
    "DEFAULT_WIDTH",
    "INDEPENDENT",
    "MOVE_REWARD",
    "NOT_SEEN",
    "NO_CAPTURE",
    "PREDATOR_CAPTURE",
    "PREY_CAPTURE",
    "PursuitConfig",
    "RELATIVE",
    "RELATIVE_JOINT",
    "SENSATION",
    "move",
    "n_observations",
    "n_relative_states",
    "observe",
    "observe_all",
    "pursuit_reset",
    "pursuit_step",
    "pursuit_step_given",
    "random_baseline",
    "random_baseline_kernel",
    "relative_state",
    "sensation_depth",
    "shared_prey_offset",
]


DEFAULT_WIDTH = 10
DEFAULT_HEIGHT = 10
DEFAULT_N_PREDATORS = 2
DEFAULT_VISUAL_DEPTH = 2
"""Visual depth ``d`` (not given in the text; see the module docstring)."""

CAPTURE_REWARD = 1.0
"""Reward of a predator involved in a capture (§5.2.1)."""

MOVE_REWARD = -0.1
"""Reward of every other predator move (§5.2.1)."""

NOT_SEEN = 0
"""The relative state "prey beyond the visual depth" (the value Eq. (5.1) never takes)."""

# Cooperation modes and codings as the integers the kernels take.
INDEPENDENT, SENSATION = 0, 1
COOPERATIONS = ("independent", "sensation")
RELATIVE, RELATIVE_JOINT, ABSOLUTE = 0, 1, 2
CODINGS = ("relative", "relative_joint", "absolute")

# What pursuit_step returns.
NO_CAPTURE, PREDATOR_CAPTURE, PREY_CAPTURE = 0, 1, 2


# --------------------------------------------------------------------------
# Compiled dynamics
# --------------------------------------------------------------------------


@kernel
def move(x, y, action, width, height):
    """The cell ``action`` (0 left, 1 down, 2 right, 3 up) leads to from ``(x, y)``.

    A move into the border leaves the agent in place (§5.2.1); any other
    action value means "stay".
    """
    if action == LEFT:
        if x > 0:
            x -= 1
    elif action == DOWN:
        if y > 0:
            y -= 1
    elif action == RIGHT:
        if x < width - 1:
            x += 1
    elif action == UP:
        if y < height - 1:
            y += 1
    return x, y


@kernel
def _occupied(pred_x, pred_y, n, x, y):
    """Whether one of the first ``n`` predators stands on ``(x, y)``."""
    for i in range(n):
        if pred_x[i] == x and pred_y[i] == y:
            return True
    return False


@kernel
def pursuit_reset(pred_x, pred_y, prey_x, prey_y, width, height, rng_state):
    """Place every predator and the prey on distinct uniformly random cells (§5.2.1, "placed randomly").

    Rejection sampling in the order predator 0, ..., predator n-1, prey, each
    from ``randint(rng_state, width * height)`` with cell ``c`` at
    ``(c % width, c // width)``, redrawn while the cell is taken: the result
    is uniform over all placements on distinct cells. Needs
    ``n_predators + 1 <= width * height`` (checked by :class:`PursuitConfig`,
    not here).
    """
    n_cells = width * height
    n = pred_x.shape[0]
    for i in range(n):
        while True:
            c = randint(rng_state, n_cells)
            x, y = c % width, c // width
            if not _occupied(pred_x, pred_y, i, x, y):
                break
        pred_x[i] = x
        pred_y[i] = y
    while True:
        c = randint(rng_state, n_cells)
        x, y = c % width, c // width
        if not _occupied(pred_x, pred_y, n, x, y):
            break
    prey_x[0] = x
    prey_y[0] = y


@kernel
def _settle(pred_x, pred_y, prey_x, prey_y, rewards, move_reward, capture_reward):
    """Write each predator's reward; return how many predators stand on the prey's cell."""
    n_capturing = 0
    for i in range(pred_x.shape[0]):
        if pred_x[i] == prey_x[0] and pred_y[i] == prey_y[0]:
            rewards[i] = capture_reward
            n_capturing += 1
        else:
            rewards[i] = move_reward
    return n_capturing


@kernel
def pursuit_step_given(pred_x, pred_y, prey_x, prey_y, actions, prey_action, rewards, width, height,
                       move_reward, capture_reward, walk_in_capture):
    """One step of the pursuit domain with the prey's move given (§5.2.1).

    Predators move simultaneously; capture check; the prey moves
    (``prey_action``, 0-3); if ``walk_in_capture``, capture check again (see
    the module docstring).

    Parameters
    ----------
    pred_x, pred_y : ndarray of int64, shape (n_predators,)
        Predator cells, updated in place.
    prey_x, prey_y : ndarray of int64, shape (1,)
        The prey's cell, updated in place (unchanged when a predator catches
        it before it moves).
    actions : ndarray of int, shape (n_predators,)
        The predators' moves, 0 left, 1 down, 2 right, 3 up (not range checked).
    prey_action : int
        The prey's move.
    rewards : ndarray of float64, shape (n_predators,)
        Output: ``capture_reward`` for each predator on the prey's cell at
        the capture, ``move_reward`` for every other predator (all of them
        when there is no capture).
    width, height : int
        Grid size.
    move_reward, capture_reward : float
        -0.1 and +1 in §5.2.1 (:data:`MOVE_REWARD`, :data:`CAPTURE_REWARD`).
    walk_in_capture : bool
        Whether a prey moving onto a predator's cell is captured (False: the
        text's rule, only a predator's move captures).

    Returns
    -------
    int
        :data:`NO_CAPTURE` (0), :data:`PREDATOR_CAPTURE` (1, a predator moved
        onto the prey) or :data:`PREY_CAPTURE` (2, the prey moved onto a
        predator; only with ``walk_in_capture``). Nonzero means the episode
        has terminated.
    """
    for i in range(pred_x.shape[0]):
        pred_x[i], pred_y[i] = move(pred_x[i], pred_y[i], actions[i], width, height)
    if _settle(pred_x, pred_y, prey_x, prey_y, rewards, move_reward, capture_reward) > 0:
        return PREDATOR_CAPTURE
    prey_x[0], prey_y[0] = move(prey_x[0], prey_y[0], prey_action, width, height)
    if walk_in_capture and _settle(pred_x, pred_y, prey_x, prey_y, rewards, move_reward, capture_reward) > 0:
        return PREY_CAPTURE
    return NO_CAPTURE


@kernel
def pursuit_step(pred_x, pred_y, prey_x, prey_y, actions, rewards, width, height, move_reward, capture_reward,
                 walk_in_capture, rng_state):
    """One step of the pursuit domain with a uniformly random prey move (§5.2.1).

    Draws the prey's move as ``randint(rng_state, 4)`` — always, even if the
    prey is caught before moving — then runs :func:`pursuit_step_given`;
    arguments and return value as there.
    """
    prey_action = randint(rng_state, 4)
    return pursuit_step_given(pred_x, pred_y, prey_x, prey_y, actions, prey_action, rewards, width, height,
                              move_reward, capture_reward, walk_in_capture)


# --------------------------------------------------------------------------
# Compiled state coding
# --------------------------------------------------------------------------


@kernel
def n_relative_states(depth):
    """Number of Eq. (5.1) states for visual depth ``depth``: ``(2d + 1)^2 + 1``."""
    side = 2 * depth + 1
    return side * side + 1


@kernel
def sensation_depth(width, height):
    """Depth ``D = max(W, H) - 1`` of the window that holds every offset on the grid (sharing sensation)."""
    return max(width, height) - 1


@kernel
def relative_state(dx, dy, depth):
    """Eq. (5.1): the state of a prey at offset ``(dx, dy)`` from the predator, visual depth ``depth``.

    ``s = dx * (2d + 1) + dy + (2d * (d + 1) + 1)`` when ``|dx| <= d`` and
    ``|dy| <= d`` (1 for ``(-d, -d)``, ``(2d+1)^2`` for ``(d, d)``), else
    :data:`NOT_SEEN` (0). ``dx > 0``: prey to the right; ``dy > 0``: above.
    """
    if abs(dx) > depth or abs(dy) > depth:
        return NOT_SEEN
    return dx * (2 * depth + 1) + dy + (2 * depth * (depth + 1) + 1)


@kernel
def shared_prey_offset(pred_x, pred_y, prey_x, prey_y, i, depth):
    """Where predator ``i`` locates the prey when predators share sensations (Tan 1993; §5.2.2).

    Returns ``(located, dx, dy)``: predator ``i``'s own offset
    ``(prey - pred_i)`` if it sees the prey (Chebyshev distance ``<= depth``);
    else, for the lowest-index other predator ``j`` that sees it, ``j``'s
    sensation ``(prey - pred_j)`` plus ``j``'s relative position
    ``(pred_j - pred_i)``; else ``(False, 0, 0)``.
    """
    dx = prey_x[0] - pred_x[i]
    dy = prey_y[0] - pred_y[i]
    if abs(dx) <= depth and abs(dy) <= depth:
        return True, dx, dy
    for j in range(pred_x.shape[0]):
        if j == i:
            continue
        sx = prey_x[0] - pred_x[j]  # partner j's sensation
        sy = prey_y[0] - pred_y[j]
        if abs(sx) <= depth and abs(sy) <= depth:
            return True, sx + (pred_x[j] - pred_x[i]), sy + (pred_y[j] - pred_y[i])
    return False, 0, 0


@kernel
def n_observations(width, height, depth, cooperation, coding):
    """Number of states a predator can observe under ``cooperation`` and ``coding`` (kernel integers).

    ==================  ===========================  ===============================
    coding              independent                  sensation (D = max(W, H) - 1)
    ==================  ===========================  ===============================
    relative            (2d+1)^2 + 1                 (2D+1)^2 + 1
    relative_joint      ((2d+1)^2 + 1)^2             ((2D+1)^2 + 1)^2
    absolute            (W H)^2                      (W H)^2
    ==================  ===========================  ===============================
    """
    if coding == ABSOLUTE:
        return (width * height) * (width * height)
    window = sensation_depth(width, height) if cooperation == SENSATION else depth
    k = n_relative_states(window)
    if coding == RELATIVE_JOINT:
        return k * k
    return k


@kernel
def observe(pred_x, pred_y, prey_x, prey_y, i, width, height, depth, cooperation, coding):
    """The state predator ``i`` observes (see the module docstring for each coding and cooperation mode).

    Parameters
    ----------
    pred_x, pred_y, prey_x, prey_y : ndarray of int64
        The state arrays.
    i : int
        Predator index.
    width, height, depth : int
        Grid size and visual depth ``d``.
    cooperation : int
        :data:`INDEPENDENT` (0) or :data:`SENSATION` (1).
    coding : int
        :data:`RELATIVE` (0), :data:`RELATIVE_JOINT` (1) or :data:`ABSOLUTE` (2).

    Returns
    -------
    int
        A state in ``0 .. n_observations(...) - 1``.
    """
    if coding == ABSOLUTE:
        n_cells = width * height
        return (pred_y[i] * width + pred_x[i]) * n_cells + (prey_y[0] * width + prey_x[0])
    if cooperation == SENSATION:
        window = sensation_depth(width, height)
        located, dx, dy = shared_prey_offset(pred_x, pred_y, prey_x, prey_y, i, depth)
        s = relative_state(dx, dy, window) if located else NOT_SEEN
    else:
        window = depth
        s = relative_state(prey_x[0] - pred_x[i], prey_y[0] - pred_y[i], depth)
    if coding == RELATIVE_JOINT:
        p = (i + 1) % pred_x.shape[0]
        s_partner = relative_state(pred_x[p] - pred_x[i], pred_y[p] - pred_y[i], window)
        return s * n_relative_states(window) + s_partner
    return s


@kernel
def observe_all(pred_x, pred_y, prey_x, prey_y, out, width, height, depth, cooperation, coding):
    """Write :func:`observe` of every predator into ``out`` (int array of shape ``(n_predators,)``)."""
    for i in range(pred_x.shape[0]):
        out[i] = observe(pred_x, pred_y, prey_x, prey_y, i, width, height, depth, cooperation, coding)


# --------------------------------------------------------------------------
# Random baseline (§5.2.2, "both predators and prey move randomly")
# --------------------------------------------------------------------------


@kernel
def random_baseline_kernel(pred_x, pred_y, prey_x, prey_y, actions, rewards, steps_out, width, height,
                           walk_in_capture, rng_state):
    """Run ``steps_out.shape[0]`` episodes with uniformly random predators; write each one's steps to capture.

    Each episode: :func:`pursuit_reset`, then steps of one ``randint(rng, 4)``
    per predator and :func:`pursuit_step` until a capture; ``steps_out[e]``
    counts the steps, the capturing one included. The buffers are the state
    arrays plus ``actions`` (int64) and ``rewards`` (float64) of shape
    ``(n_predators,)``. A random walk on a finite grid meets the prey with
    probability 1, so there is no step limit.
    """
    n = pred_x.shape[0]
    for e in range(steps_out.shape[0]):
        pursuit_reset(pred_x, pred_y, prey_x, prey_y, width, height, rng_state)
        steps = 0
        while True:
            for i in range(n):
                actions[i] = randint(rng_state, 4)
            steps += 1
            if pursuit_step(pred_x, pred_y, prey_x, prey_y, actions, rewards, width, height, MOVE_REWARD,
                            CAPTURE_REWARD, walk_in_capture, rng_state) != NO_CAPTURE:
                break
        steps_out[e] = steps


def random_baseline(n_episodes: int, seed: int = 0, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT,
                    n_predators: int = DEFAULT_N_PREDATORS, walk_in_capture: bool = False) -> np.ndarray:
    """Steps per capture of ``n_episodes`` episodes of random predators and a random prey (§5.2.2 baseline).

    The stream is run 0 of ``seed`` (:func:`amrls.utils.rng.make_states`).

    Returns
    -------
    ndarray of int64, shape (n_episodes,)
        Steps of each episode, the capturing step included.
    """
    config = PursuitConfig(width=width, height=height, n_predators=n_predators, walk_in_capture=walk_in_capture)
    if int(n_episodes) < 1:
        raise ValueError(f"n_episodes must be a positive integer, got {n_episodes!r}")
    pred_x, pred_y, prey_x, prey_y = config.new_state_arrays()
    actions = np.zeros(config.n_predators, dtype=np.int64)
    rewards = np.zeros(config.n_predators, dtype=np.float64)
    steps = np.zeros(int(n_episodes), dtype=np.int64)
    rng = make_states(seed, 1)[0]
    random_baseline_kernel(pred_x, pred_y, prey_x, prey_y, actions, rewards, steps, config.width, config.height,
                           config.walk_in_capture, rng)
    return steps


# --------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------


def _code(name, names: tuple[str, ...], what: str) -> int:
    if isinstance(name, str) and name in names:
        return names.index(name)
    raise ValueError(f"unknown {what} {name!r}; choose one of {', '.join(repr(n) for n in names)}")


def _positive_int(value, what: str, minimum: int = 1) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or int(value) < minimum:
        raise ValueError(f"{what} must be an integer >= {minimum}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class PursuitConfig:
    """A validated pursuit-domain set-up; turns names into the kernels' integers.

    Parameters
    ----------
    width, height : int, default 10 and 10
        Grid size (§5.2.1: 10x10).
    n_predators : int, default 2
        Number of predators (§5.2.1: two); ``n_predators + 1 <= width * height``.
    visual_depth : int, default 2
        ``d`` of Eq. (5.1) (:data:`DEFAULT_VISUAL_DEPTH`); 0 sees only the own cell.
    cooperation : {"independent", "sensation"}
        How each predator's state is formed (§5.2.2). Sharing policies is up
        to the learners (module docstring).
    coding : {"relative", "relative_joint", "absolute"}
        State coding; ``"relative_joint"`` needs two or more predators.
    walk_in_capture : bool, default False
        Whether a prey that moves onto a predator is captured (module
        docstring; False is the text's rule).
    """

    width: int = DEFAULT_WIDTH
    height: int = DEFAULT_HEIGHT
    n_predators: int = DEFAULT_N_PREDATORS
    visual_depth: int = DEFAULT_VISUAL_DEPTH
    cooperation: str = "independent"
    coding: str = "relative"
    walk_in_capture: bool = False

    def __post_init__(self) -> None:
        width = _positive_int(self.width, "width")
        height = _positive_int(self.height, "height")
        n_predators = _positive_int(self.n_predators, "n_predators")
        depth = _positive_int(self.visual_depth, "visual_depth", minimum=0)
        if n_predators + 1 > width * height:
            raise ValueError(
                f"{n_predators} predators and a prey need {n_predators + 1} distinct cells, "
                f"but a {width}x{height} grid has {width * height}"
            )
        _code(self.cooperation, COOPERATIONS, "cooperation")
        _code(self.coding, CODINGS, "coding")
        if self.coding == "relative_joint" and n_predators < 2:
            raise ValueError("coding 'relative_joint' codes the partner predator's position: it needs n_predators >= 2")
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "height", height)
        object.__setattr__(self, "n_predators", n_predators)
        object.__setattr__(self, "visual_depth", depth)
        if not isinstance(self.walk_in_capture, (bool, np.bool_)):
            raise ValueError(f"walk_in_capture must be True or False, got {self.walk_in_capture!r}")
        object.__setattr__(self, "walk_in_capture", bool(self.walk_in_capture))

    @property
    def cooperation_code(self) -> int:
        """:data:`INDEPENDENT` or :data:`SENSATION`."""
        return COOPERATIONS.index(self.cooperation)

    @property
    def coding_code(self) -> int:
        """:data:`RELATIVE`, :data:`RELATIVE_JOINT` or :data:`ABSOLUTE`."""
        return CODINGS.index(self.coding)

    @property
    def n_states(self) -> int:
        """Number of observable states per predator (:func:`n_observations`)."""
        return int(n_observations(self.width, self.height, self.visual_depth, self.cooperation_code,
                                  self.coding_code))

    def new_state_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Zeroed ``(pred_x, pred_y, prey_x, prey_y)`` int64 arrays; :func:`pursuit_reset` fills them."""
        n = self.n_predators
        return (np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
                np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))
