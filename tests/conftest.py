"""Shared test fixtures: a tiny deterministic meta-task stub."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from sb3_trmrl.tasks import ContinuousTaskSampler


class StubTaskEnv(gym.Env):
    """obs = [step count, task], reward = 10 * step count, terminates after ``terminate_at`` steps (if set)."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self, terminate_at: int | None = None, report_success: bool = False) -> None:
        self.task_sampler = ContinuousTaskSampler("value", 0.0, 1.0, n_test_tasks=4)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.terminate_at, self.report_success = terminate_at, report_success
        self.task = 0.0
        self.count = 0
        self.n_resets = 0

    def set_task(self, task: float) -> None:
        self.task = task

    def _obs(self) -> np.ndarray:
        return np.array([self.count, self.task], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.count = 0
        self.n_resets += 1
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.count += 1
        terminated = self.terminate_at is not None and self.count >= self.terminate_at
        info: dict[str, Any] = {"success": float(self.count == 2)} if self.report_success else {}
        return self._obs(), 10.0 * self.count, terminated, False, info


@pytest.fixture
def stub_env() -> StubTaskEnv:
    return StubTaskEnv()
