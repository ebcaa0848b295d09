"""Maze world of dissertation §5.1 (Fig. 5.1): layout, parser and compiled dynamics.

The maze world is a grid of cells separated by walls ("the thicker black lines
are obstacles, which represent walls that the robot cannot see or pass
through", §5.1.1). At each cell the agent picks one of four moves; a move into
a wall or the outer border is given up, so the agent stays where it is.

Conventions
-----------
Actions follow Gymnasium's FrozenLake: ``0 = left, 1 = down, 2 = right,
3 = up`` (:data:`ACTION_NAMES`).

States are 0-based and counted row by row from the *bottom* row, left to
right: ``state = row_from_bottom * width + col``. On the 10x10 maze of
Fig. 5.1 this makes ``state = cell_number - 1``, where the figure numbers its
cells 1..100 from the bottom-left start (cell 1) to the top-right goal
(cell 100); see :func:`cell_number`.

Reward: by default -1 on every step, the step into the goal included
(:data:`STEP_REWARD`, :data:`GOAL_REWARD`); the episode terminates at the
goal. The dissertation measures steps per episode (Tables 5.1-5.3) and does
not give the maze's reward; -1 per step is the reward it uses for its other
minimum-time task, the mountain car (§5.4). The return is then ``-steps``, so
maximising return is finding the shortest path, and with Q initialised at 0
every untried action looks better than a tried one, which drives systematic
(optimistic) exploration. Both rewards are parameters (``step_reward=0,
goal_reward=1`` is the convention of Sutton & Barto's Dyna maze).

ASCII map format
----------------
A map of ``H`` rows and ``W`` columns is a ``(2H+1) x (2W+1)`` character
grid. Row 0 is the *top* line of the file. Cell ``(row, col)`` sits at text
position ``(2*row + 1, 2*col + 1)`` and is one of

====  =====================================
``.``  free cell
``#``  blocked cell (an obstacle occupying the whole cell)
``S``  start cell (free; exactly one)
``G``  goal cell (free; exactly one)
====  =====================================

The character between two horizontally adjacent cells, at
``(2r+1, 2c+2)``, is ``|`` or ``#`` for a wall and a space for an opening;
between two vertically adjacent cells, at ``(2r+2, 2c+1)``, it is ``-`` or
``#`` for a wall and a space for an opening. Corner characters
(``(even, even)`` positions, ``+`` by convention) are ignored, and so is the
outer border: it is always a wall. Lines starting with ``;`` before the grid
are comments, as are blank lines before it; blank lines after it are
ignored. Example, a 2x3 maze with one wall and one blocked cell::

    ; a tiny maze
    +-+-+-+
    |. .|G|
    + + + +
    |S # .|
    +-+-+-+

Two maps are packaged (:func:`available_mazes`): ``amrls10x10`` (the maze of
Fig. 5.1; the figure's wall layout is not in the text, so this one is a
design of ours, see the map file's comments) and ``dyna6x9`` (the Dyna maze of
Sutton & Barto, *Reinforcement Learning: An Introduction*, 2nd ed.,
Example 8.1).

Dynamics
--------
:func:`maze_step` is the whole transition function, compiled with numba and
shared by the compiled run loop and the Gymnasium wrapper
(:mod:`amrls.envs.maze_gym`). Walls and borders are baked into
:attr:`MazeLayout.next_state`; blocked cells are a separate boolean array so
that obstacles can be added and removed during a run (the "noise" of
Fig. 5.3: an obstacle at a random free cell from episode 40 for 20 episodes,
see :func:`random_obstacle_state`).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from amrls.utils.jit import kernel

__all__ = [
    "ACTION_NAMES",
    "LEFT",
    "DOWN",
    "RIGHT",
    "UP",
    "GOAL_REWARD",
    "STEP_REWARD",
    "MAPS_DIR",
    "DEFAULT_MAZE",
    "MazeLayout",
    "available_mazes",
    "cell_number",
    "load_maze",
    "maze_step",
    "random_free_state",
    "random_obstacle_state",
]

LEFT, DOWN, RIGHT, UP = 0, 1, 2, 3
ACTION_NAMES = ("left", "down", "right", "up")
_ACTION_ARROWS = ("<", "v", ">", "^")

STEP_REWARD = -1.0
"""Default reward of a step that does not reach the goal (see module docstring)."""

GOAL_REWARD = -1.0
"""Default reward of the step into the goal."""

MAPS_DIR = Path(__file__).parent / "maps"
"""Folder of the packaged ``*.txt`` maps."""

DEFAULT_MAZE = "amrls10x10"

_CELL_CHARS = frozenset(".#SG")
_HWALL_CHARS = {" ": False, "|": True, "#": True}  # between horizontal neighbours
_VWALL_CHARS = {" ": False, "-": True, "#": True}  # between vertical neighbours


def cell_number(state: int) -> int:
    """Cell number of Fig. 5.1 (1-based, bottom-left = 1) for a 0-based state."""
    return int(state) + 1


# --------------------------------------------------------------------------
# Compiled dynamics
# --------------------------------------------------------------------------


@kernel
def maze_step(next_state, blocked, goal, state, action, step_reward, goal_reward):
    """One transition of the maze world (§5.1.1).

    Parameters
    ----------
    next_state : ndarray of int64, shape (n_states, 4)
        ``MazeLayout.next_state``: the cell each action leads to, walls and
        borders already applied.
    blocked : ndarray of bool, shape (n_states,)
        Cells the agent cannot enter (map obstacles plus run-time noise).
    goal : int
        Terminal state.
    state, action : int
        Current state and action (0 left, 1 down, 2 right, 3 up). Not range
        checked here, for speed; callers pass valid indices (the Gymnasium
        wrapper checks its input).
    step_reward, goal_reward : float
        Reward of a step that does not reach the goal, and of the one that does.

    Returns
    -------
    new_state : int
        ``next_state[state, action]``, or ``state`` when that cell is blocked
        (a move into an obstacle is given up, like a move into a wall).
    reward : float
        ``goal_reward`` on reaching the goal, ``step_reward`` otherwise.
    terminated : bool
        Whether ``new_state`` is the goal.
    """
    new_state = next_state[state, action]
    if blocked[new_state]:
        new_state = state
    terminated = new_state == goal
    return new_state, goal_reward if terminated else step_reward, terminated


@kernel
def _pick_unblocked(blocked, exclude_a, exclude_b, u):
    """The ``floor(u * n)``-th unblocked state other than ``exclude_a/b`` (-1 if none)."""
    n_states = blocked.shape[0]
    n_eligible = 0
    for s in range(n_states):
        if not blocked[s] and s != exclude_a and s != exclude_b:
            n_eligible += 1
    if n_eligible == 0:
        return -1
    k = int(u * n_eligible)
    # Guard u == 1.0 (or rounding just below it) so the result stays in range.
    if k >= n_eligible:
        k = n_eligible - 1
    for s in range(n_states):
        if not blocked[s] and s != exclude_a and s != exclude_b:
            if k == 0:
                return s
            k -= 1
    return -1  # unreachable


@kernel
def random_free_state(blocked, goal, u):
    """Map ``u ~ U[0, 1)`` to a uniformly chosen unblocked, non-goal state.

    Used for random start states ("from a randomly given initial state",
    §5.1.1). Taking the uniform number as an argument keeps the caller in
    charge of the random stream (one explicit generator per run).

    Returns
    -------
    int
        The chosen state, or -1 if every non-goal state is blocked.
    """
    return _pick_unblocked(blocked, goal, goal, u)


@kernel
def random_obstacle_state(blocked, start, goal, u):
    """Map ``u ~ U[0, 1)`` to a uniform unblocked state that is neither start nor goal.

    This is where the noise obstacle of Fig. 5.3 goes ("in the episode 40th an
    obstacle (noise) is added to the environment at a random position, and the
    obstacle is removed after 20 episodes", §5.1.2). Blocking the start would
    strand the agent; blocking the goal would make the task unsolvable.

    Returns
    -------
    int
        The chosen state, or -1 if no such state exists.
    """
    return _pick_unblocked(blocked, start, goal, u)


# --------------------------------------------------------------------------
# Layout
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class MazeLayout:
    """A maze: its transition table, obstacles, start and goal.

    Parameters
    ----------
    name : str
        Name of the maze (file stem for a loaded map).
    height, width : int
        Number of rows and columns of cells.
    next_state : ndarray of int64, shape (height * width, 4)
        ``next_state[s, a]`` is the state action ``a`` leads to from ``s``
        with walls and borders applied but blocked cells ignored (those are
        applied by :func:`maze_step`, so obstacles can change during a run).
    blocked : ndarray of bool, shape (height * width,)
        Cells blocked in the map (``#``).
    start, goal : int
        Start and goal states (``S`` and ``G``).

    Notes
    -----
    The arrays are made read-only so that the frozen layout really is
    immutable; environments that add obstacles work on a copy of
    :attr:`blocked`.
    """

    name: str
    height: int
    width: int
    next_state: np.ndarray
    blocked: np.ndarray
    start: int
    goal: int

    def __post_init__(self) -> None:
        height, width = int(self.height), int(self.width)
        if height < 1 or width < 1:
            raise ValueError(f"maze {self.name!r}: height and width must be >= 1, got {height}x{width}")
        n_states = height * width
        next_state = np.array(self.next_state, dtype=np.int64)
        blocked = np.array(self.blocked, dtype=np.bool_)
        if next_state.shape != (n_states, 4):
            raise ValueError(
                f"maze {self.name!r}: next_state has shape {next_state.shape}, expected ({n_states}, 4)"
            )
        if blocked.shape != (n_states,):
            raise ValueError(f"maze {self.name!r}: blocked has shape {blocked.shape}, expected ({n_states},)")
        if next_state.size and (next_state.min() < 0 or next_state.max() >= n_states):
            raise ValueError(f"maze {self.name!r}: next_state holds states outside [0, {n_states})")
        for label, value in (("start", self.start), ("goal", self.goal)):
            if not 0 <= int(value) < n_states:
                raise ValueError(f"maze {self.name!r}: {label} state {value} outside [0, {n_states})")
            if blocked[int(value)]:
                raise ValueError(f"maze {self.name!r}: {label} state {value} is blocked")
        if int(self.start) == int(self.goal):
            raise ValueError(f"maze {self.name!r}: start and goal are the same state {self.start}")
        next_state.setflags(write=False)
        blocked.setflags(write=False)
        # Frozen dataclass: normalised values go in through object.__setattr__.
        object.__setattr__(self, "height", height)
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "next_state", next_state)
        object.__setattr__(self, "blocked", blocked)
        object.__setattr__(self, "start", int(self.start))
        object.__setattr__(self, "goal", int(self.goal))

    # ----------------------------------------------------------- properties
    @property
    def n_states(self) -> int:
        """Number of cells, ``height * width`` (blocked ones included)."""
        return self.height * self.width

    @property
    def n_actions(self) -> int:
        """Number of actions, 4 (left, down, right, up)."""
        return 4

    # ------------------------------------------------------------ geometry
    def state_of(self, row_from_bottom: int, col: int) -> int:
        """State index of the cell at ``(row_from_bottom, col)``."""
        if not (0 <= row_from_bottom < self.height and 0 <= col < self.width):
            raise ValueError(
                f"cell ({row_from_bottom}, {col}) outside a {self.height}x{self.width} maze"
            )
        return row_from_bottom * self.width + col

    def coords(self, state: int) -> tuple[int, int]:
        """``(row_from_bottom, col)`` of a state."""
        self.validate_state(state)
        return divmod(int(state), self.width)

    def free_states(self, blocked: np.ndarray | None = None) -> np.ndarray:
        """States not blocked (start and goal included), ascending."""
        return np.flatnonzero(~self._blocked_or_default(blocked))

    # ----------------------------------------------------------------- BFS
    def distances_to_goal(self, blocked: np.ndarray | None = None) -> np.ndarray:
        """Fewest steps from every state to the goal (breadth-first search).

        Parameters
        ----------
        blocked : ndarray of bool, optional
            Obstacles to honour instead of :attr:`blocked` (e.g. the map's
            plus a run-time noise obstacle).

        Returns
        -------
        ndarray of int64, shape (n_states,)
            Distance in steps; -1 for blocked states and for states from
            which the goal cannot be reached.
        """
        blocked = self._blocked_or_default(blocked)
        distance = np.full(self.n_states, -1, dtype=np.int64)
        if blocked[self.goal]:
            return distance
        # Search backwards from the goal over predecessor lists, so the result
        # is right even for a hand-built next_state that is not symmetric.
        predecessors: list[list[int]] = [[] for _ in range(self.n_states)]
        for s in range(self.n_states):
            if blocked[s]:
                continue
            for t in self.next_state[s]:
                t = int(t)
                if t != s and not blocked[t]:
                    predecessors[t].append(s)
        distance[self.goal] = 0
        queue = deque([self.goal])
        while queue:
            t = queue.popleft()
            for s in predecessors[t]:
                if distance[s] < 0:
                    distance[s] = distance[t] + 1
                    queue.append(s)
        return distance

    def shortest_path_length(self, start: int | None = None, blocked: np.ndarray | None = None) -> int:
        """Fewest steps from ``start`` (default: the maze's start) to the goal.

        Returns -1 when the goal is unreachable (or ``start`` is blocked).
        """
        start = self.start if start is None else self.validate_state(start)
        return int(self.distances_to_goal(blocked)[start])

    def shortest_path(self, start: int | None = None, blocked: np.ndarray | None = None) -> list[int]:
        """One shortest path as the list of visited states, ``start`` to goal inclusive.

        Ties are broken by action order (left, down, right, up), so the path
        is deterministic. Returns ``[]`` when the goal is unreachable.
        """
        start = self.start if start is None else self.validate_state(start)
        blocked = self._blocked_or_default(blocked)
        distance = self.distances_to_goal(blocked)
        if distance[start] < 0:
            return []
        path = [start]
        s = start
        while s != self.goal:
            for t in self.next_state[s]:
                t = int(t)
                if not blocked[t] and distance[t] == distance[s] - 1:
                    s = t
                    break
            path.append(s)
        return path

    # ------------------------------------------------------------ drawing
    def render(
        self,
        path: list[int] | np.ndarray | None = None,
        agent: int | None = None,
        blocked: np.ndarray | None = None,
        numbers: bool | None = None,
    ) -> str:
        """ASCII drawing of the maze, top row first.

        Parameters
        ----------
        path : sequence of int, optional
            Consecutive states (e.g. from :meth:`shortest_path`); each is
            drawn as an arrow ``< v > ^`` pointing to the next one.
        agent : int, optional
            State drawn as ``@``.
        blocked : ndarray of bool, optional
            Obstacles to draw instead of :attr:`blocked` (``#``).
        numbers : bool, optional
            Write the 1-based cell numbers of Fig. 5.1 in the cells; by
            default only for mazes of fewer than 1000 cells.

        Returns
        -------
        str
            The drawing: ``+``/``---``/``|`` walls, ``S`` start, ``G`` goal.
        """
        blocked = self._blocked_or_default(blocked)
        if numbers is None:
            numbers = self.n_states < 1000
        digits = len(str(self.n_states))
        width_cell = digits + 2 if numbers else 3

        marks: dict[int, str] = {}
        if path is not None:
            path = [self.validate_state(s) for s in path]
            for s, t in zip(path[:-1], path[1:]):
                actions = [a for a in range(4) if int(self.next_state[s, a]) == t and t != s]
                if not actions:
                    raise ValueError(
                        f"path is not a sequence of moves: no action leads from state {s} to state {t}"
                    )
                marks[s] = _ACTION_ARROWS[actions[0]]

        def label(s: int) -> str:
            if agent is not None and s == agent:
                text = "@"
            elif s == self.goal:
                text = "G"
            elif s in marks:
                text = marks[s]
            elif s == self.start:
                text = "S"
            elif blocked[s]:
                return "#" * width_cell
            elif numbers:
                return f" {cell_number(s):>{digits}} "
            else:
                text = "."
            return f"{text:^{width_cell}}"

        if agent is not None:
            self.validate_state(agent)
        lines = []
        for r in range(self.height):  # r counts rows from the top, as drawn
            y = self.height - 1 - r
            top = "+"
            row = "|"
            for c in range(self.width):
                s = y * self.width + c
                wall_above = r == 0 or int(self.next_state[s, UP]) == s
                top += ("-" * width_cell if wall_above else " " * width_cell) + "+"
                wall_right = c == self.width - 1 or int(self.next_state[s, RIGHT]) == s
                row += label(s) + ("|" if wall_right else " ")
            lines.append(top)
            lines.append(row)
        lines.append("+" + ("-" * width_cell + "+") * self.width)
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.render()

    def __repr__(self) -> str:
        return (
            f"MazeLayout(name={self.name!r}, height={self.height}, width={self.width}, "
            f"start={self.start}, goal={self.goal}, n_blocked={int(self.blocked.sum())})"
        )

    # ------------------------------------------------------------ parsing
    @classmethod
    def from_text(cls, text: str, name: str = "maze") -> "MazeLayout":  # noqa: C901  (one parser: a check per line of the file)
        """Parse an ASCII map (format in the module docstring).

        Raises
        ------
        ValueError
            For a malformed map, naming the offending line: ragged lines,
            an even number of lines or columns, unknown characters, no or
            several ``S``/``G``.
        """
        raw_lines = text.splitlines()
        first = 0
        while first < len(raw_lines) and (
            raw_lines[first].startswith(";") or not raw_lines[first].strip()
        ):
            first += 1
        last = len(raw_lines)
        while last > first and not raw_lines[last - 1].strip():
            last -= 1
        grid = raw_lines[first:last]
        if not grid:
            raise ValueError(f"maze {name!r}: no grid found (only comments or blank lines)")
        # Line numbers in messages are 1-based positions in the original text.
        line_no = [first + 1 + i for i in range(len(grid))]

        n_cols = len(grid[0])
        for i, line in enumerate(grid):
            if len(line) != n_cols:
                raise ValueError(
                    f"maze {name!r}, line {line_no[i]}: {len(line)} characters, but the grid's first "
                    f"line (line {line_no[0]}) has {n_cols}; every grid line must have the same length"
                )
        if len(grid) < 3 or len(grid) % 2 == 0:
            raise ValueError(
                f"maze {name!r}: the grid has {len(grid)} lines (lines {line_no[0]}-{line_no[-1]}); "
                f"a maze of H rows needs 2H+1 lines, an odd number >= 3"
            )
        if n_cols < 3 or n_cols % 2 == 0:
            raise ValueError(
                f"maze {name!r}, line {line_no[0]}: grid lines have {n_cols} characters; "
                f"a maze of W columns needs 2W+1, an odd number >= 3"
            )
        height, width = (len(grid) - 1) // 2, (n_cols - 1) // 2
        n_states = height * width

        def state_at(r: int, c: int) -> int:  # r counted from the top
            return (height - 1 - r) * width + c

        blocked = np.zeros(n_states, dtype=np.bool_)
        starts: list[tuple[int, int]] = []
        goals: list[tuple[int, int]] = []
        for r in range(height):
            i = 2 * r + 1
            for c in range(width):
                ch = grid[i][2 * c + 1]
                if ch not in _CELL_CHARS:
                    raise ValueError(
                        f"maze {name!r}, line {line_no[i]}, column {2 * c + 2}: unknown cell character "
                        f"{ch!r} (cell row {r} from the top, col {c}); expected one of '.', '#', 'S', 'G'"
                    )
                s = state_at(r, c)
                if ch == "#":
                    blocked[s] = True
                elif ch == "S":
                    starts.append((s, line_no[i]))
                elif ch == "G":
                    goals.append((s, line_no[i]))
        for label, found in (("start 'S'", starts), ("goal 'G'", goals)):
            if not found:
                raise ValueError(f"maze {name!r}: no {label} cell in the grid")
            if len(found) > 1:
                where = ", ".join(f"line {ln}" for _, ln in found)
                raise ValueError(f"maze {name!r}: {len(found)} {label} cells ({where}); expected exactly one")

        next_state = np.repeat(np.arange(n_states, dtype=np.int64)[:, None], 4, axis=1)
        for r in range(height):
            for c in range(width):
                s = state_at(r, c)
                if c + 1 < width:  # wall character between (r, c) and (r, c + 1)
                    ch = grid[2 * r + 1][2 * c + 2]
                    if ch not in _HWALL_CHARS:
                        raise ValueError(
                            f"maze {name!r}, line {line_no[2 * r + 1]}, column {2 * c + 3}: unknown wall "
                            f"character {ch!r} between two cells of a row; expected '|' or '#' (wall) "
                            f"or ' ' (open)"
                        )
                    if not _HWALL_CHARS[ch]:
                        next_state[s, RIGHT] = state_at(r, c + 1)
                        next_state[state_at(r, c + 1), LEFT] = s
                if r + 1 < height:  # wall character between (r, c) and (r + 1, c)
                    ch = grid[2 * r + 2][2 * c + 1]
                    if ch not in _VWALL_CHARS:
                        raise ValueError(
                            f"maze {name!r}, line {line_no[2 * r + 2]}, column {2 * c + 2}: unknown wall "
                            f"character {ch!r} between two cells of a column; expected '-' or '#' (wall) "
                            f"or ' ' (open)"
                        )
                    if not _VWALL_CHARS[ch]:
                        # Row r + 1 from the top is one row lower on screen.
                        next_state[s, DOWN] = state_at(r + 1, c)
                        next_state[state_at(r + 1, c), UP] = s

        return cls(
            name=name,
            height=height,
            width=width,
            next_state=next_state,
            blocked=blocked,
            start=starts[0][0],
            goal=goals[0][0],
        )

    # ------------------------------------------------------------ checks
    def validate_state(self, state) -> int:
        """``state`` as a Python int, or TypeError/ValueError if it is not a state of this maze."""
        if isinstance(state, (bool, np.bool_)) or not isinstance(state, (int, np.integer)):
            raise TypeError(f"a state must be an integer, got {state!r}")
        if not 0 <= int(state) < self.n_states:
            raise ValueError(f"state {state} outside [0, {self.n_states}) for maze {self.name!r}")
        return int(state)

    def _blocked_or_default(self, blocked) -> np.ndarray:
        if blocked is None:
            return self.blocked
        blocked = np.asarray(blocked, dtype=np.bool_)
        if blocked.shape != (self.n_states,):
            raise ValueError(f"blocked has shape {blocked.shape}, expected ({self.n_states},)")
        return blocked


def available_mazes() -> tuple[str, ...]:
    """Names of the packaged maps, for :func:`load_maze`."""
    return tuple(sorted(p.stem for p in MAPS_DIR.glob("*.txt")))


def load_maze(name_or_path: str | Path = DEFAULT_MAZE) -> MazeLayout:
    """Load a packaged map by name (``"amrls10x10"``, ``"dyna6x9"``) or a map file by path.

    Raises
    ------
    ValueError
        If the name is neither a packaged map nor an existing file, or the
        map is malformed.
    """
    if isinstance(name_or_path, str) and name_or_path in available_mazes():
        path = MAPS_DIR / f"{name_or_path}.txt"
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise ValueError(
                f"unknown maze {str(name_or_path)!r}: not a packaged map "
                f"({', '.join(available_mazes())}) nor an existing file"
            )
    return MazeLayout.from_text(path.read_text(encoding="utf-8"), name=path.stem)
