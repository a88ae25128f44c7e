"""PointGoal: a numpy-only meta-task (2-D point, hidden goal on a half circle) for fast tests and the quick demo.

A memoryless policy sees only the point's position, which does not depend on the goal, so it can do no
better than :func:`memoryless_return_bound`; a policy that reads the rewards in its window can find the goal.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_trmrl.tasks import ContinuousTaskSampler

__all__ = ["PointGoalEnv", "memoryless_return_bound"]


class PointGoalEnv(gym.Env):
    """
    A point starts at the origin and moves by ``max_step * action`` per step; the hidden goal is
    ``radius * (cos θ, sin θ)`` with θ ~ U[0, π] (train) or one of ``n_test_tasks`` evenly spread angles (test).
    Reward: minus the distance to the goal after the move. Never terminates.

    :param radius: goal distance from the origin
    :param max_step: largest move per step along each axis
    :param n_test_tasks: number of held-out goal angles
    :param render_mode: None or ``"rgb_array"`` (a 96×96 top view: goal red, point white)
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012

    def __init__(
        self, radius: float = 1.0, max_step: float = 0.1, n_test_tasks: int = 20, render_mode: str | None = None
    ) -> None:
        super().__init__()
        if not 0 < radius < np.inf or not 0 < max_step < np.inf:
            raise ValueError(f"radius and max_step must be finite and > 0, got {radius!r} and {max_step!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"Unknown render_mode {render_mode!r}; expected None or one of {self.metadata['render_modes']!r}")
        self.radius, self.max_step = float(radius), float(max_step)
        self.task_sampler = ContinuousTaskSampler("goal_angle", 0.0, np.pi, n_test_tasks)
        bound = 2.0 * self.radius
        self.observation_space = spaces.Box(-bound, bound, shape=(2,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.render_mode = render_mode
        self._goal = np.array([0.0, self.radius])
        self._position = np.zeros(2)

    def set_task(self, task: float) -> None:
        """
        :param task: goal angle θ in radians
        """
        self._goal = self.radius * np.array([np.cos(task), np.sin(task)])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._position = np.zeros(2)
        return self._position.astype(np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        move = self.max_step * np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        bound = 2.0 * self.radius
        self._position = np.clip(self._position + move, -bound, bound)
        distance = float(np.linalg.norm(self._position - self._goal))
        return self._position.astype(np.float32), -distance, False, False, {"distance": distance}

    def render(self) -> np.ndarray | None:
        """A 96×96 RGB top view of the square [-2r, 2r]²: the goal in red, the point in white."""
        if self.render_mode != "rgb_array":
            return None
        size, bound = 96, 2.0 * self.radius
        image = np.zeros((size, size, 3), dtype=np.uint8)
        for position, colour in ((self._goal, (255, 60, 60)), (self._position, (255, 255, 255))):
            col, row = ((np.array([position[0], -position[1]]) + bound) / (2 * bound) * (size - 1)).round().astype(int)
            image[max(row - 2, 0) : row + 3, max(col - 2, 0) : col + 3] = colour
        return image


def memoryless_return_bound(
    radius: float = 1.0,
    max_step: float = 0.1,
    episode_length: int = 20,
    episodes_per_trial: int = 2,
    resolution: float = 0.005,
) -> float:
    """
    Upper bound on the expected trial return of any policy that sees only the position (train distribution).

    Such a policy's trajectory does not depend on the goal, so its expected step-t reward is
    f(p_t) = -E_θ‖p_t - g(θ)‖, and p_t lies within distance ``t * max_step * √2`` of the origin. The bound is
    Σ_t max over that disc of f, maximised on a grid and raised by the grid's worst-case error (f is 1-Lipschitz).

    >>> round(memoryless_return_bound(), 1)  # a policy that reads its rewards can reach about -10
    -29.3

    :return: the bound on the sum of rewards over one trial
    """
    angles = np.linspace(0.0, np.pi, 721)
    goals = radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (n_goals, 2)
    axis = np.arange(-radius, radius + resolution, resolution)
    grid = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)  # (n_points, 2)
    expected = np.empty(len(grid))
    for start in range(0, len(grid), 4096):
        chunk = grid[start : start + 4096]
        expected[start : start + 4096] = -np.linalg.norm(chunk[:, None, :] - goals[None], axis=-1).mean(axis=1)
    norms = np.linalg.norm(grid, axis=1)
    slack = resolution / np.sqrt(2.0)  # farthest any point is from its grid cell's nearest corner
    per_episode = 0.0
    for t in range(1, episode_length + 1):
        reachable = norms <= t * max_step * np.sqrt(2.0) + slack
        per_episode += float(expected[reachable].max()) + slack
    return float(episodes_per_trial * per_episode)
