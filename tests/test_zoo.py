"""The RL Zoo drives sb3_trmrl: train (with test-task evaluation), enjoy, optimize and record_video, in subprocesses."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rl_zoo3")

ROOT = Path(__file__).resolve().parent.parent
ENV_ID = "TrMRL-PointGoal-v0"
TINY = [
    "n_envs:2",
    "n_steps:40",
    "batch_size:40",
    "n_epochs:1",
    "policy_kwargs:\"dict(preset='cpu', n_layers=1, d_model=16, n_heads=2)\"",
]


def _run(*args: str, cwd: Path) -> str:
    out = subprocess.run(
        [sys.executable, *args], cwd=cwd, capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"}
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return out.stdout + out.stderr


def test_zoo_train_enjoy_and_record_video(tmp_path):
    conf = str(ROOT / "zoo_configs" / "ppo.yml")
    common = ["--algo", "ppo", "--env", ENV_ID, "--gym-packages", "sb3_trmrl"]
    out = _run(
        "-m", "rl_zoo3.train", *common, "--conf-file", conf, "-n", "160", "-f", "logs", "--seed", "0",
        "--eval-freq", "80", "--eval-episodes", "2", "--eval-env-kwargs", "split:'test'", "-params", *TINY,
        cwd=tmp_path,
    )  # fmt: skip
    assert "Eval num_timesteps=" in out
    model = tmp_path / "logs" / "ppo" / f"{ENV_ID}_1" / f"{ENV_ID}.zip"
    assert model.exists()
    out = _run("-m", "rl_zoo3.enjoy", *common, "-f", "logs", "--no-render", "-n", "100", cwd=tmp_path)
    assert "Episode Length 40" in out  # two whole 40-step trials (enjoy needs `requests`: our zoo extra declares it)
    _run(
        "-m",
        "sb3_trmrl",
        "record-video",
        "--algo",
        "ppo",
        "--env",
        ENV_ID,
        "-f",
        "logs",
        "-n",
        "50",
        "-o",
        "videos",
        cwd=tmp_path,
    )
    assert list((tmp_path / "videos").glob("*.mp4"))


def test_zoo_optimize_with_journal_storage(tmp_path):
    optuna = pytest.importorskip("optuna")
    # A journal-file study with one enqueued small trial: the zoo loads it (same --study-name) and runs it first.
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(tmp_path / "study.log")))
    study = optuna.create_study(study_name="trmrl", storage=storage, direction="maximize")
    study.enqueue_trial(
        {"batch_size_pow": 5, "n_steps_pow": 5, "one_minus_gamma": 0.03, "one_minus_gae_lambda": 0.05, "learning_rate": 3e-4,
         "ent_coef": 1e-8, "clip_range": 0.2, "n_epochs": 1, "max_grad_norm": 0.5, "net_arch": "tiny", "activation_fn": "tanh"}
    )  # fmt: skip
    conf = str(ROOT / "zoo_configs" / "ppo.yml")
    _run(
        "-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID, "--gym-packages", "sb3_trmrl", "--conf-file", conf,
        "-n", "320", "-optimize", "--n-trials", "1", "--n-evaluations", "1", "--eval-episodes", "1", "--pruner", "none",
        "--storage", "study.log", "--study-name", "trmrl", "-f", "logs", "--no-optim-plots", "-params", "n_envs:2",
        "policy_kwargs:\"dict(preset='cpu', n_layers=1)\"",
        cwd=tmp_path,
    )  # fmt: skip
    trials = optuna.load_study(study_name="trmrl", storage=storage).trials
    assert len(trials) == 1 and trials[0].state == optuna.trial.TrialState.COMPLETE
    assert trials[0].params["n_steps_pow"] == 5
