"""Shared test fixtures: a tiny deterministic meta-task stub, a throwaway PostgreSQL cluster."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3 import PPO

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


#: a transformer small enough for millisecond unit tests
SMALL_POLICY = {"preset": "cpu", "d_model": 16, "n_heads": 2, "n_layers": 1, "dim_feedforward": 32}


@pytest.fixture
def small_policy() -> dict[str, Any]:
    """:data:`SMALL_POLICY`, as policy kwargs a test may change."""
    return dict(SMALL_POLICY)


@pytest.fixture(scope="module")
def small_model() -> PPO:
    """An untrained TrMRL PPO on PointGoal (a module shares one; tests that change it restore it)."""
    return PPO("TrMRLPolicy", "TrMRL-PointGoal-v0", n_steps=40, batch_size=40, n_epochs=1, seed=0, policy_kwargs=SMALL_POLICY)


@dataclass
class PostgresCluster:
    """A throwaway PostgreSQL cluster: its URL, and its server stopped and started again (a database restart)."""

    url: str
    pg_ctl: list[str]
    options: str
    log: Path

    def stop(self) -> None:
        subprocess.run([*self.pg_ctl, "-m", "fast", "-w", "stop"], check=True, capture_output=True)

    def start(self) -> None:
        subprocess.run([*self.pg_ctl, "-o", self.options, "-l", str(self.log), "-w", "start"], check=True, capture_output=True)


@pytest.fixture
def postgres_cluster():
    """A throwaway PostgreSQL cluster on a free port (as user postgres when run as root), stopped and removed afterwards."""
    pytest.importorskip("psycopg")
    binaries = Path("/usr/lib/postgresql/15/bin")
    as_root = os.geteuid() == 0
    if not (binaries / "initdb").exists() or (as_root and shutil.which("runuser") is None):
        pytest.skip("PostgreSQL 15 is not installed")
    home = Path(tempfile.mkdtemp(prefix="sb3-trmrl-pg-"))  # outside pytest's root-only tmp_path
    prefix = ["runuser", "-u", "postgres", "--"] if as_root else []
    if as_root:
        shutil.chown(home, "postgres")
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    data = home / "data"
    pg_ctl = [*prefix, str(binaries / "pg_ctl"), "-D", str(data)]
    try:
        subprocess.run(
            [*prefix, str(binaries / "initdb"), "-D", str(data), "-A", "trust", "-U", "trmrl"], check=True, capture_output=True
        )
        cluster = PostgresCluster(
            f"postgresql://trmrl@127.0.0.1:{port}/studies",
            pg_ctl,
            f"-p {port} -k {home} -c listen_addresses=127.0.0.1",
            home / "log",
        )
        cluster.start()
        createdb = [*prefix, str(binaries / "createdb"), "-h", "127.0.0.1", "-p", str(port), "-U", "trmrl", "studies"]
        subprocess.run(createdb, check=True, capture_output=True)
        yield cluster
    finally:
        subprocess.run([*pg_ctl, "-m", "immediate", "stop"], capture_output=True)
        shutil.rmtree(home, ignore_errors=True)


@pytest.fixture
def postgres(postgres_cluster: PostgresCluster) -> str:
    """The URL of a throwaway PostgreSQL cluster (:func:`postgres_cluster`)."""
    return postgres_cluster.url
