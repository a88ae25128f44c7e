"""The documented examples run: a task family of one's own, and TrMRLPolicy on a plain partially observable env."""

from __future__ import annotations

import runpy
from pathlib import Path

import gymnasium as gym
from stable_baselines3 import PPO

import sb3_trmrl

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_hidden_target_family_trains_and_meta_tests():
    example = runpy.run_path(str(EXAMPLES / "hidden_target.py"))
    result = example["main"](timesteps=320)
    assert result.n_tasks == 10 and len(result.returns_per_episode) == 2
    env = gym.make("HiddenTarget-v0")
    obs, info = env.reset(seed=0)
    assert obs["transitions"].shape == (10, 4) and set(info["task"]) == {"target"}  # [x, a, r, done]


def test_plain_transformer_policy_on_a_partially_observable_env():
    env = sb3_trmrl.TransitionWindowWrapper(gym.make("Pendulum-v1"), n_transitions=8)  # no tasks, no trials
    model = PPO("TrMRLPolicy", env, n_steps=64, batch_size=64, n_epochs=1, policy_kwargs=dict(preset="cpu"))
    model.learn(64)
    obs, _ = env.reset(seed=0)
    assert env.action_space.contains(model.predict(obs, deterministic=True)[0])


def test_the_cli_trains_and_evaluates_a_users_own_task(tmp_path, monkeypatch, capsys):
    """docs/custom_tasks.md's CLI recipe: ``module:id`` on the command line, the yaml entry under the bare id (the key
    the RL Zoo reads), then ``train`` and ``evaluate`` on it; a ``module:id`` key would be read first."""
    from sb3_trmrl.cli import main
    from sb3_trmrl.training import load_hyperparams

    monkeypatch.syspath_prepend(str(EXAMPLES))
    env_id = "hidden_target:HiddenTarget-v0"
    conf = tmp_path / "hidden_target.yml"
    conf.write_text(
        "HiddenTarget-v0:\n  n_envs: 2\n  n_timesteps: 80\n  policy: TrMRLPolicy\n  n_steps: 20\n  batch_size: 40\n"
        "  policy_kwargs: \"dict(preset='cpu')\"\n"
    )
    logs = tmp_path / "logs"
    main(["train", env_id, "--conf-file", str(conf), "--log-folder", str(logs), "--save-freq", "40", "--eval-freq", "0"])
    (model,) = logs.glob("trmrl/*/model.zip")
    main(["evaluate", str(model), env_id, "--n-tasks", "2", "--n-episodes", "1"])
    assert model.parent.name == "HiddenTarget-v0_0" and "return" in capsys.readouterr().out
    both = tmp_path / "both.yml"
    both.write_text(f"HiddenTarget-v0:\n  n_envs: 2\n{env_id}:\n  n_envs: 3\n")
    assert load_hyperparams(both, env_id)["n_envs"] == 3 and load_hyperparams(both, "HiddenTarget-v0")["n_envs"] == 2
