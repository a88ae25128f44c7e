"""The paper's learning-rate decay as an SB3 schedule, and the value function's own learning rate."""

from __future__ import annotations

import pytest
import torch as th
import yaml
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

from sb3_trmrl.plots import read_progress
from sb3_trmrl.schedules import GeometricDecaySchedule, lr_scaled
from sb3_trmrl.training import CONFIG_DIR, Run, load_hyperparams, train

ENV_ID = "TrMRL-PointGoal-v0"


def test_geometric_decay_matches_the_stepwise_rule():
    schedule = GeometricDecaySchedule(3e-5, 0.1, start=100, end=750, iterations=2500)
    gamma = 0.1 ** (1 / 650)  # the official code multiplies by this once per iteration in the window
    for iteration in (0, 99, 100, 101, 400, 749, 750, 1000, 2499):
        expected = 3e-5 * gamma ** min(max(iteration - 100, 0), 650)
        assert schedule(1 - iteration / 2500) == pytest.approx(expected, rel=1e-9), iteration
    with pytest.raises(ValueError, match="start < end"):
        GeometricDecaySchedule(3e-5, 0.1, 750, 100, 2500)
    with pytest.raises(ValueError, match=r"'decay_3e-5_0\.1'.*decay_<lr>_<factor>_<start>_<end>_<iterations>"):
        GeometricDecaySchedule.from_string("decay_3e-5_0.1")


@pytest.mark.parametrize("env_id", ["TrMRL-HalfCheetahVel-v0", "TrMRL-HalfCheetahDir-v0", "TrMRL-AntDir-v0"])
def test_paper_entries_decay_over_their_own_iterations(env_id):
    entry = load_hyperparams(CONFIG_DIR / "ppo_paper.yml", env_id)
    schedule = Run(env_id, "trmrl_paper", "ppo", entry, 0, CONFIG_DIR).algo_kwargs()["learning_rate"]
    assert isinstance(schedule, GeometricDecaySchedule)
    assert schedule.iterations == entry["n_timesteps"] / (entry["n_steps"] * entry["n_envs"])


def test_the_decay_counts_the_updates_of_the_run_it_trains(tmp_path):
    """A budget other than the yaml's: E0 and E1 stay PPO updates (a squeezed decay would be at 3e-5 from update 1)."""
    tiny = {"n_envs": 2, "n_steps": 40, "batch_size": 40, "n_epochs": 1, "learning_rate": "decay_3e-4_0.1_1_3_2500"}
    kwargs = {"log_folder": tmp_path, "progress_bar": False, "verbose": 0, "save_freq": 80}
    _, run = train(ENV_ID, n_timesteps=160, overrides=tiny, **kwargs)  # 2 updates of 80 steps
    assert yaml.safe_load((run.folder / "config.yml").read_text())["hyperparams"]["learning_rate"] == "decay_3e-4_0.1_1_3_2"
    _, run = train(ENV_ID, n_timesteps=400, resume=True, **kwargs)  # to 5 updates: fitted again
    assert yaml.safe_load((run.folder / "config.yml").read_text())["hyperparams"]["learning_rate"] == "decay_3e-4_0.1_1_3_5"
    steps, rates = read_progress(run.folder, "train/learning_rate")
    assert 160 in steps and 400 in steps  # one step of each segment
    # the row of step s logs the rate set after the rollout before it: iteration s / 80 - 1
    expected = [3e-4 * 0.1 ** min(max(step / 80 - 2, 0) / 2, 1) for step in steps]
    assert rates.tolist() == pytest.approx(expected, rel=1e-6)


def test_lr_scaled_steps_each_group_at_its_scale():
    a, b = th.nn.Parameter(th.zeros(1)), th.nn.Parameter(th.zeros(1))
    optimizer = lr_scaled(th.optim.SGD)([{"params": [a]}, {"params": [b], "lr_scale": 10.0}], lr=0.1)
    (a + b).sum().backward()
    optimizer.step()
    assert a.item() == pytest.approx(-0.1) and b.item() == pytest.approx(-1.0)
    assert [group["lr"] for group in optimizer.param_groups] == [0.1, 0.1]  # what SB3 set, unchanged


@pytest.mark.parametrize("value_function", ["current_token", "separate", "shared"])
def test_value_lr_scale_survives_sb3s_update_and_save_load(tmp_path, value_function):
    kwargs = dict(preset="cpu", n_layers=1, d_model=16, n_heads=2, value_function=value_function, value_lr_scale=8.0)
    model = PPO("TrMRLPolicy", make_vec_env(ENV_ID, n_envs=2), n_steps=40, batch_size=40, n_epochs=1, policy_kwargs=kwargs)
    policy_group, value_group = model.policy.optimizer.param_groups
    value_params = {id(p) for m in (model.policy.value_net, model.policy.mlp_extractor.value_net) for p in m.parameters()}
    assert value_params <= {id(p) for p in value_group["params"]} and value_group["lr_scale"] == 8.0
    assert not value_params & {id(p) for p in policy_group["params"]}
    model.learn(80)
    model.save(tmp_path / "m.zip")
    loaded = PPO.load(tmp_path / "m.zip")
    assert loaded.policy.value_lr_scale == 8.0 and loaded.policy.optimizer.param_groups[1]["lr_scale"] == 8.0
