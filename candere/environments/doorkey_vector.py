"""MiniGrid DoorKey episodes advanced together in NumPy, bit for bit as the Gymnasium ones.

:class:`DoorKeyEpisodes` holds ``n`` episodes of the doorkey domain's environment
(``MiniGrid-DoorKey-5x5-v0`` behind :class:`candere.environments.grid_observation.
FlatFullyObservableGrid`) as small integer arrays and advances any subset of them by one step
with NumPy expressions of ``MiniGridEnv.step`` (minigrid 3.x), so every observation, reward,
termination and truncation equals the per-environment ones exactly (``tests/
test_doorkey_vector.py`` compares them over hundreds of seeds and random actions).

The start of an episode is not re-derived: :meth:`DoorKeyEpisodes.reset` calls the real
environment's ``reset(seed=...)`` once per episode (MiniGrid's own ``_gen_grid`` and its own
generator, so every layout is the single environment's) and reads the grid it built into the
arrays. Only the steps, the cost of an evaluation, are NumPy's.

The state of episode ``i`` is its grid without the agent, ``cells[i]`` ``(width * height, 3)``
uint8 (``Grid.encode``: object, colour, state per cell; cell ``(x, y)`` at row ``x * height +
y``, the order of the flattened observation), the agent's ``x``, ``y`` and direction, the
encoding of what it carries and its step count. A step reproduces, per action, MiniGrid's
semantics for the objects of DoorKey (empty, wall, key, door, goal); a grid holding any
other object (floor, lava, ball, box, ...) is refused at reset rather than mis-stepped.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import gymnasium as gym

# MiniGrid's codes (minigrid.core.constants); the test reads them from MiniGrid and compares.
EMPTY, WALL, DOOR, KEY, GOAL, AGENT = 1, 2, 4, 5, 8, 10
"""``OBJECT_TO_IDX`` of the objects DoorKey holds, and of the agent."""
RED = 0
"""``COLOR_TO_IDX["red"]``: the agent's colour in ``FullyObsWrapper``'s encoding."""
OPEN, CLOSED, LOCKED = 0, 1, 2
"""``STATE_TO_IDX``: a door's state code."""
KNOWN_OBJECTS = (EMPTY, WALL, DOOR, KEY, GOAL)
"""The object codes :meth:`DoorKeyEpisodes.step` knows the semantics of."""
DIR_TO_VEC = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)], dtype=np.int64)
"""``(4, 2)`` MiniGrid's ``DIR_TO_VEC``: right, down, left, up."""
N_ACTIONS = 7
"""left, right, forward, pickup, drop, toggle, done (``MiniGridEnv.Actions``)."""


class DoorKeyEpisodes:
    """``n`` DoorKey episodes advanced together; episode ``i`` after :meth:`reset` is the
    environment of ``make_env`` after ``env.reset(seed=seeds[i])``, and :meth:`step` advances
    the episodes of an index as ``env.step`` would each. Only live episodes may be stepped
    (an evaluation never steps a finished one).

    ``make_env``: builds the domain's environment (``candere.environments.domains.
    _make_doorkey``): a MiniGrid environment behind ``FlatFullyObservableGrid``. One of them
    is kept to generate the layouts; its ``max_steps`` (and a ``TimeLimit`` of its spec, if
    any) gives the truncation.
    """

    def __init__(self, n: int, make_env: Callable[[], gym.Env]):
        self.env = make_env()
        base = self.env.unwrapped
        self.width, self.height = int(base.width), int(base.height)
        obs_dim = self.width * self.height * 3
        if self.env.observation_space.shape != (obs_dim,):
            raise ValueError(f"DoorKeyEpisodes reproduces the flat full-grid observation "
                             f"({obs_dim},), got {self.env.observation_space.shape}")
        self.max_steps = int(base.max_steps)
        """MiniGrid's ``max_steps``: the success reward's scale and its truncation."""
        spec = self.env.spec
        time_limit = None if spec is None else spec.max_episode_steps
        self.limit = self.max_steps if time_limit is None else min(self.max_steps, int(time_limit))
        """Steps after which an episode ends truncated (MiniGrid's or a ``TimeLimit``'s)."""
        self.n = int(n)
        cells = self.width * self.height
        self.cells = np.zeros((self.n, cells, 3), dtype=np.uint8)
        """``(n, width * height, 3)`` uint8: every episode's grid encoding, agent excluded."""
        self.x = np.zeros(self.n, dtype=np.int64)
        """``(n,)`` the agent's column."""
        self.y = np.zeros(self.n, dtype=np.int64)
        """``(n,)`` the agent's row."""
        self.dir = np.zeros(self.n, dtype=np.int64)
        """``(n,)`` the agent's direction (0 right, 1 down, 2 left, 3 up)."""
        self.carrying = np.zeros(self.n, dtype=bool)
        """``(n,)`` whether the agent carries an object."""
        self.carried = np.zeros((self.n, 3), dtype=np.uint8)
        """``(n, 3)`` the encoding of the carried object (valid where :attr:`carrying`)."""
        self.steps = np.zeros(self.n, dtype=np.int64)
        """``(n,)`` MiniGrid's ``step_count`` of every episode."""

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        """Start every episode, episode ``i`` from ``seeds[i]`` (the real environment's
        ``reset(seed=...)``, its grid read into the arrays); first observations
        ``(n, width * height * 3)`` float32."""
        if len(seeds) != self.n:
            raise ValueError(f"{self.n} episodes need {self.n} seeds, got {len(seeds)}")
        base = self.env.unwrapped
        for i, seed in enumerate(seeds):
            self.env.reset(seed=int(seed))
            grid = base.grid.encode().reshape(-1, 3)
            unknown = set(np.unique(grid[:, 0]).tolist()) - set(KNOWN_OBJECTS)
            if unknown:
                raise ValueError(f"DoorKeyEpisodes steps empty, wall, door, key and goal cells "
                                 f"only; seed {seed} has object codes {sorted(unknown)}")
            if base.carrying is not None:
                raise ValueError("DoorKeyEpisodes expects episodes to start carrying nothing")
            self.cells[i] = grid
            self.x[i], self.y[i] = (int(v) for v in base.agent_pos)
            self.dir[i] = int(base.agent_dir)
            self.carrying[i] = False
            self.carried[i] = 0
            self.steps[i] = int(base.step_count)
        return self._observations(np.arange(self.n))

    def _observations(self, index: np.ndarray) -> np.ndarray:
        """Observations ``(k, width * height * 3)`` float32 of episodes ``index`` ``(k,)``:
        their grids with the agent's cell encoded as (agent, red, direction), as
        ``FullyObsWrapper`` then ``FlatFullyObservableGrid`` give them."""
        grid = self.cells[index]
        agent = self.x[index] * self.height + self.y[index]
        rows = np.arange(len(index))
        grid[rows, agent, 0] = AGENT
        grid[rows, agent, 1] = RED
        grid[rows, agent, 2] = self.dir[index]
        return grid.reshape(len(index), -1).astype(np.float32)

    def step(self, index: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance episodes ``index`` ``(k,)`` (distinct, live) by ``actions`` ``(k,)``.

        Per action, as ``MiniGridEnv.step``: 0/1 turn left/right; 2 forward, into an empty,
        goal or open-door cell (the goal terminates the episode with reward ``1 - 0.9 *
        step_count / max_steps``); 3 pick up a key in front when carrying nothing; 4 drop the
        carried object onto an empty cell in front; 5 toggle a door in front (a locked one
        opens when the agent carries a key of its colour, an unlocked one opens or closes);
        6 nothing. The step count grows by one in every case; an episode ends truncated
        after :attr:`limit` steps.

        Returns the observations ``(k, width * height * 3)`` float32, rewards ``(k,)``
        float64 and whether each episode ended ``(k,)`` bool (terminated or truncated).
        """
        index = np.asarray(index, dtype=np.int64)
        actions = np.asarray(actions, dtype=np.int64)
        if actions.shape != index.shape:
            raise ValueError(f"{len(index)} episodes need {len(index)} actions, got {actions.shape}")
        if len(actions) and (actions.min() < 0 or actions.max() >= N_ACTIONS):
            raise ValueError(f"Unknown action among {np.unique(actions).tolist()}")
        steps = self.steps[index] + 1
        self.steps[index] = steps
        x, y, direction = self.x[index], self.y[index], self.dir[index]
        front_x = x + DIR_TO_VEC[direction, 0]
        front_y = y + DIR_TO_VEC[direction, 1]
        front = front_x * self.height + front_y
        kind, colour, state = self.cells[index, front].T  # (k,) each: the cell in front
        carrying = self.carrying[index]

        # 0 left, 1 right
        direction = np.where(actions == 0, (direction + 3) % 4, direction)
        direction = np.where(actions == 1, (direction + 1) % 4, direction)
        self.dir[index] = direction
        # 2 forward: onto an empty, goal or open-door cell; the goal terminates
        overlap = (kind == EMPTY) | (kind == GOAL) | ((kind == DOOR) & (state == OPEN))
        move = (actions == 2) & overlap
        self.x[index] = np.where(move, front_x, x)
        self.y[index] = np.where(move, front_y, y)
        terminated = (actions == 2) & (kind == GOAL)
        # 3 pickup: a key in front, hands empty
        pickup = (actions == 3) & (kind == KEY) & ~carrying
        picked, picked_cell = index[pickup], front[pickup]
        self.carried[picked] = self.cells[picked, picked_cell]
        self.carrying[picked] = True
        self.cells[picked, picked_cell] = (EMPTY, 0, 0)
        # 4 drop: the carried object onto an empty cell in front
        drop = (actions == 4) & (kind == EMPTY) & carrying
        dropped = index[drop]
        self.cells[dropped, front[drop]] = self.carried[dropped]
        self.carrying[dropped] = False
        # 5 toggle a door: a locked one opens with a key of its colour, else it opens / closes
        toggle = (actions == 5) & (kind == DOOR)
        carried = self.carried[index]
        key_fits = carrying & (carried[:, 0] == KEY) & (carried[:, 1] == colour)
        unlock = toggle & (state == LOCKED) & key_fits
        flip = toggle & (state != LOCKED)
        new_state = np.where(unlock, OPEN, np.where(flip, np.where(state == OPEN, CLOSED, OPEN), state))
        changed = unlock | flip
        self.cells[index[changed], front[changed], 2] = new_state[changed]
        # 6 done: nothing

        rewards = np.where(terminated, 1 - 0.9 * (steps / self.max_steps), 0.0)
        ends = terminated | (steps >= self.limit)
        return self._observations(index), rewards, ends

    def close(self) -> None:
        """Close the environment that generates the layouts."""
        self.env.close()
