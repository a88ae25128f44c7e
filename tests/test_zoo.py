"""The RL Zoo drives sb3_trmrl: train (with test-task evaluation), enjoy, optimize and record_video, in subprocesses."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from stable_baselines3 import PPO

import sb3_trmrl  # noqa: F401  (the TrMRLPolicy alias, for PPO.load)
from sb3_trmrl.schedules import GeometricDecaySchedule

pytest.importorskip("rl_zoo3")

ROOT = Path(__file__).resolve().parent.parent
ENV_ID = "TrMRL-PointGoal-v0"
TINY = [
    "n_envs:2",
    "n_steps:40",
    "batch_size:40",
    "n_epochs:1",
    "policy_kwargs:\"dict(preset='cpu', n_layers=1, d_model=16, n_heads=2)\"",
    "learning_rate:'decay_3e-4_0.1_1_2_2'",  # the paper's decay (ppo_paper.yml's form), which the zoo alone cannot read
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
    assert isinstance(PPO.load(model).learning_rate, GeometricDecaySchedule)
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


@pytest.mark.metaworld
def test_zoo_evaluates_the_fresh_reach_id_without_eval_env_kwargs(tmp_path):
    """The zoo builds its evaluation env without yaml env_kwargs; the id's registered ones still reach it."""
    pytest.importorskip("metaworld")
    out = _run(
        "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "TrMRL-ML1-Reach-Fresh-v0", "--gym-packages", "sb3_trmrl",
        "--conf-file", str(ROOT / "zoo_configs" / "ppo.yml"), "-n", "200", "-f", "logs", "--seed", "0",
        "--eval-freq", "200", "--eval-episodes", "1", "-params", "n_envs:1", "n_steps:200", "batch_size:100", "n_epochs:1",
        cwd=tmp_path,
    )  # fmt: skip
    assert "Eval num_timesteps=200" in out
    model = PPO.load(tmp_path / "logs" / "ppo" / "TrMRL-ML1-Reach-Fresh-v0_1" / "TrMRL-ML1-Reach-Fresh-v0.zip")
    assert model.observation_space["transitions"].shape == (20, 45)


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


def test_is_trmrl_policy_accepts_the_alias_dotted_paths_and_subclasses():
    from sb3_trmrl.policies import TrMRLPolicy
    from sb3_trmrl.zoo import is_trmrl_policy

    class Custom(TrMRLPolicy):
        pass

    for policy in ("TrMRLPolicy", "sb3_trmrl.TrMRLPolicy", "sb3_trmrl.policies.TrMRLPolicy", TrMRLPolicy, Custom):
        assert is_trmrl_policy(policy), policy
    for policy in ("MlpPolicy", "MultiInputPolicy", "stable_baselines3.ppo.MlpPolicy", "no_such.Module", None, 3):
        assert not is_trmrl_policy(policy), policy


def test_optimize_launcher_samples_the_transformer(tmp_path):
    optuna = pytest.importorskip("optuna")
    from sb3_trmrl.zoo import TRMRL_SEARCH_SPACE

    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(tmp_path / "study.log")))
    study = optuna.create_study(study_name="trmrl", storage=storage, direction="maximize")
    params = {"d_model": 32, "n_layers": 1, "ffn_multiplier": 2, "init_std": 0.2, "value_function": "shared",
              "output_weights_scale": 0.01, "batch_size": 80, "learning_rate": 3e-4, "ent_coef": 1e-8, "n_epochs": 5,
              "clip_range": 0.2, "gamma": 0.95, "gae_lambda": 0.9, "max_grad_norm": 0.5}  # fmt: skip
    assert set(params) == {*TRMRL_SEARCH_SPACE, "learning_rate", "ent_coef", "batch_size"} - {"minibatches"}
    study.enqueue_trial(params)
    conf = str(ROOT / "zoo_configs" / "ppo.yml")
    _run(
        "-m", "sb3_trmrl", "optimize", "--algo", "ppo", "--env", ENV_ID, "--conf-file", conf, "-n", "320",
        "--n-trials", "1", "--n-evaluations", "1", "--eval-episodes", "1", "--pruner", "none", "--storage", "study.log",
        "--study-name", "trmrl", "-f", "logs", "--no-optim-plots", "--optimization-log-path", "optim",
        "-params", "n_envs:2", "policy_kwargs:\"dict(preset='cpu', tfixup=False)\"",
        cwd=tmp_path,
    )  # fmt: skip
    trials = optuna.load_study(study_name="trmrl", storage=storage).trials
    assert len(trials) == 1 and trials[0].state == optuna.trial.TrialState.COMPLETE
    assert trials[0].params["batch_size"] == 80  # 2 envs x 80 steps, 2 minibatches
    assert trials[0].user_attrs["pid"] > 0 and trials[0].user_attrs["host"]
    model = PPO.load(tmp_path / "optim" / "trial_0" / "best_model.zip", device="cpu")
    policy = model.policy
    assert policy.transformer_kwargs["d_model"] == 32 and policy.transformer_kwargs["n_heads"] == 4
    assert policy.transformer_kwargs["n_layers"] == 1 and policy.transformer_kwargs["dim_feedforward"] == 64
    assert policy.value_function == "shared" and policy.init_std == 0.2
    assert policy.transformer_kwargs["tfixup"] is False  # the entry's other policy_kwargs are kept
    assert model.batch_size == 80 and model.gamma == 0.95 and model.n_epochs == 5


def test_optimize_reruns_a_dead_workers_trial_within_max_total_trials(tmp_path):
    """A trial left RUNNING by a killed worker becomes FAIL, is re-run, and does not use up --max-total-trials."""
    optuna = pytest.importorskip("optuna")
    from sb3_trmrl.studies import make_storage

    study = optuna.create_study(study_name="trmrl", storage=make_storage(tmp_path / "study.log"), direction="maximize")
    study.enqueue_trial(
        {"d_model": 32, "n_layers": 1, "ffn_multiplier": 2, "init_std": 0.5, "value_function": "current_token",
         "output_weights_scale": 1.0, "batch_size": 80, "learning_rate": 3e-4, "ent_coef": 1e-8, "n_epochs": 5,
         "clip_range": 0.2, "gamma": 0.95, "gae_lambda": 0.9, "max_grad_norm": 0.5}
    )  # fmt: skip
    killed = (  # a worker took the trial and was killed: it stays RUNNING, its worker lock free
        "import optuna, os, signal, sys; from sb3_trmrl.studies import WorkerLock, make_storage, record_worker\n"
        "study = optuna.load_study(study_name='trmrl', storage=make_storage(sys.argv[1]))\n"
        "with WorkerLock(sys.argv[1] + '.workers') as worker:\n"
        "    record_worker(study.ask(), None, worker)\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    subprocess.run([sys.executable, "-c", killed, str(tmp_path / "study.log")], check=False)
    conf = str(ROOT / "zoo_configs" / "ppo.yml")
    _run(
        "-m", "sb3_trmrl", "optimize", "--algo", "ppo", "--env", ENV_ID, "--conf-file", conf, "-n", "160",
        "--n-trials", "5", "--max-total-trials", "1", "--n-evaluations", "1", "--eval-episodes", "1", "--pruner", "none",
        "--storage", "study.log", "--study-name", "trmrl", "-f", "logs", "--no-optim-plots", "--heartbeat-interval", "1",
        "-params", "n_envs:2",
        cwd=tmp_path,
    )  # fmt: skip
    trials = optuna.load_study(study_name="trmrl", storage=make_storage(tmp_path / "study.log")).trials
    assert [t.state for t in trials] == [optuna.trial.TrialState.FAIL, optuna.trial.TrialState.COMPLETE]
    assert trials[1].system_attrs["failed_trial"] == 0 and trials[1].params["d_model"] == 32  # its enqueued params


def test_zoo_plots_import_with_the_zoo_extra():
    """rl_zoo3's plotting scripts need seaborn and pandas < 3, which the zoo extra pins."""
    pytest.importorskip("rl_zoo3")
    import importlib

    for name in ("rl_zoo3.plots.plot_train", "rl_zoo3.plots.all_plots", "rl_zoo3.plots.plot_from_file"):
        importlib.import_module(name)
