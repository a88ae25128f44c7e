"""Slow learning check: on PointGoal, TrMRL beats a trained memoryless MLP and every memoryless policy."""

from __future__ import annotations

import json

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

from sb3_trmrl import CurrentTokenWrapper
from sb3_trmrl.envs.toy import memoryless_return_bound
from sb3_trmrl.evaluation import evaluate_meta
from sb3_trmrl.training import CONFIG_DIR, train

ENV_ID = "TrMRL-PointGoal-v0"


@pytest.mark.slow
def test_trmrl_beats_memoryless_on_point_goal(tmp_path):
    budget = 200_000  # the zoo_configs/ppo.yml budget, about 3 minutes on 2 cores
    trmrl, _ = train(
        ENV_ID, conf_file=CONFIG_DIR / "ppo.yml", n_timesteps=budget, log_folder=tmp_path, progress_bar=False, verbose=0
    )
    state_only = {"state_only": True}
    mlp = PPO(
        "MlpPolicy",
        make_vec_env(ENV_ID, n_envs=8, seed=0, wrapper_class=CurrentTokenWrapper, wrapper_kwargs=state_only),
        n_steps=80,
        batch_size=160,
        learning_rate=3e-4,
        gamma=0.95,
        seed=0,
    ).learn(budget)
    trmrl_return = sum(evaluate_meta(trmrl, ENV_ID, n_tasks=20, n_episodes=2).returns_per_episode)
    mlp_return = sum(
        evaluate_meta(
            mlp, ENV_ID, n_tasks=20, n_episodes=2, wrapper_class=lambda env: CurrentTokenWrapper(env, **state_only)
        ).returns_per_episode
    )
    bound = memoryless_return_bound()  # over the train distribution; the 20 test angles cover it evenly
    print(f"TrMRL {trmrl_return:.2f}, MLP {mlp_return:.2f}, memoryless bound {bound:.2f} (trial return)")
    assert mlp_return <= bound + 1.0  # sanity: the trained MLP is memoryless
    assert trmrl_return > bound + 5.0
    assert trmrl_return > mlp_return + 5.0
    assert np.isfinite(trmrl_return)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_main_job_beats_the_memoryless_bound(tmp_path, seed):
    """``make main``'s training and meta-test (README: every seed measured beats the bound by more than 3.9)."""
    from sb3_trmrl.cli import main

    main(["main", "--seed", str(seed), "--log-folder", str(tmp_path), "--eval-freq", "0"])
    result = json.loads((tmp_path / "trmrl" / f"{ENV_ID}_{seed}" / "meta_test.json").read_text())
    bound = memoryless_return_bound(episodes_per_trial=1)
    assert min(result["returns_per_episode"]) > bound + 2.0, (result["returns_per_episode"], bound)
