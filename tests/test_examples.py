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
