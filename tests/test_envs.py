"""Registered env ids: checkers, splits, reproducibility, subprocess workers, bad input."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import sb3_trmrl
from sb3_trmrl.envs.toy import PointGoalEnv, memoryless_return_bound
from sb3_trmrl.layout import MASK_KEY, TRANSITIONS_KEY

MUJOCO_IDS = ["TrMRL-HalfCheetahVel-v0", "TrMRL-HalfCheetahDir-v0", "TrMRL-AntDir-v0"]
EXPECTED_IDS = {
    "TrMRL-PointGoal-v0",
    *MUJOCO_IDS,
    "TrMRL-ML1-Reach-v0",
    "TrMRL-ML1-Reach-Fresh-v0",
    "TrMRL-ML1-Push-v0",
    "TrMRL-ML1-PickPlace-v0",
    "TrMRL-ML1-v0",
    "TrMRL-ML45-v0",
}


def _checks(env_id, **kwargs):
    env = gym.make(env_id, **kwargs)
    check_env(env, warn=False)
    gymnasium_check_env(env, skip_render_check=True)


def _first_steps(env_id, seed, n_steps=30, **kwargs):
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(seed)
    obs, info = env.reset(seed=seed)
    trace = [obs[TRANSITIONS_KEY].copy()]
    tasks = [info["task"]]
    for _ in range(n_steps):
        obs, _, terminated, truncated, info = env.step(env.action_space.sample())
        trace.append(obs[TRANSITIONS_KEY].copy())
        if terminated or truncated:
            obs, info = env.reset()
            tasks.append(info["task"])
    return np.stack(trace), tasks


def test_all_ids_registered():
    assert set(sb3_trmrl.ENV_IDS) == EXPECTED_IDS
    assert EXPECTED_IDS <= set(gym.registry)


def test_point_goal_checkers():
    _checks("TrMRL-PointGoal-v0")
    _checks("TrMRL-PointGoal-v0", memory="trial", n_transitions=1)


def test_point_goal_trial_structure():
    env = gym.make("TrMRL-PointGoal-v0")
    env.reset(seed=0)
    for step in range(1, 41):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        assert info["episode_in_trial"] == (step // 20 if step < 40 else 1)
        assert terminated == (step == 40) and not truncated
    assert len(info["episode_returns"]) == 2


def test_episode_length_and_episodes_per_trial_kwargs():
    env = gym.make("TrMRL-PointGoal-v0", episode_length=3, episodes_per_trial=4)
    env.reset(seed=0)
    steps, terminated = 0, False
    while not terminated:
        *_, terminated, _, info = env.step(env.action_space.sample())
        steps += 1
    assert steps == 12 and len(info["episode_returns"]) == 4


def test_same_seed_same_sequence_and_observations():
    a, tasks_a = _first_steps("TrMRL-PointGoal-v0", seed=5, n_steps=100)
    b, tasks_b = _first_steps("TrMRL-PointGoal-v0", seed=5, n_steps=100)
    _, tasks_c = _first_steps("TrMRL-PointGoal-v0", seed=6, n_steps=100)
    np.testing.assert_array_equal(a, b)
    assert tasks_a == tasks_b and tasks_a != tasks_c


def test_point_goal_splits():
    sampler = PointGoalEnv().task_sampler
    test = sampler.tasks("test")
    assert len(test) == 20 and np.allclose(np.diff(test), np.pi / 20)  # evenly spread over [0, π]
    rng = np.random.default_rng(0)
    train = [sampler.sample("train", rng) for _ in range(1000)]
    assert not set(train) & set(test)
    env = gym.make("TrMRL-PointGoal-v0", split="test", task_index=7)
    assert env.reset(seed=0)[1]["task"] == {"goal_angle": test[7]}


def test_memoryless_bound_is_an_upper_bound_of_simple_policies():
    bound = memoryless_return_bound()
    env = gym.make("TrMRL-PointGoal-v0")
    for direction in ([0.0, 1.0], [0.0, 0.5], [0.0, 0.0], [1.0, 1.0]):
        returns = []
        for seed in range(20):
            env.reset(seed=seed)
            total, done = 0.0, False
            while not done:
                _, reward, terminated, truncated, _ = env.step(np.array(direction, dtype=np.float32))
                total += reward
                done = terminated or truncated
            returns.append(total)
        assert np.mean(returns) < bound + 0.5  # Monte-Carlo slack over 20 goals


def test_subproc_vec_env_with_prefixed_id():
    vec_env = make_vec_env("sb3_trmrl:TrMRL-PointGoal-v0", n_envs=2, vec_env_cls=SubprocVecEnv, seed=0)
    try:
        obs = vec_env.reset()
        assert obs[TRANSITIONS_KEY].shape == (2, 5, 6) and obs[MASK_KEY].shape == (2, 5)
        obs, *_ = vec_env.step(np.zeros((2, 2), dtype=np.float32))
        assert obs[MASK_KEY][:, :2].sum() == 4
    finally:
        vec_env.close()


def test_unknown_kwarg_of_toy_is_rejected():
    with pytest.raises(ValueError, match="radius and max_step must be finite and > 0"):
        gym.make("TrMRL-PointGoal-v0", radius=-1.0)
    with pytest.raises(ValueError, match="radius and max_step must be finite and > 0, got nan"):
        gym.make("TrMRL-PointGoal-v0", radius=float("nan"))
    for typo in ("sb3_trmrl.envs.toy:PointGoalEnvv", "sb3_trmrl.envs.toy.PointGoalEnv"):
        with pytest.raises(ValueError, match=rf"env_class '{re.escape(typo)}' cannot be imported \(give 'module:Class'\)"):
            sb3_trmrl.make_trial_env(typo)
    with pytest.raises(ValueError, match="n_transitions must be an int >= 1, got 0"):
        gym.make("TrMRL-PointGoal-v0", n_transitions=0)
    with pytest.raises(
        TypeError, match=r"Unknown env kwarg\(s\) \['radus'\] for PointGoalEnv; it takes \[.*'radius'.*\], the window"
    ):
        gym.make("TrMRL-PointGoal-v0", radus=2.0)


@pytest.mark.mujoco
@pytest.mark.parametrize("env_id", MUJOCO_IDS)
def test_mujoco_checkers(env_id):
    pytest.importorskip("mujoco")
    _checks(env_id)


@pytest.mark.mujoco
@pytest.mark.parametrize(("env_id", "token_dim"), [("TrMRL-HalfCheetahVel-v0", 25), ("TrMRL-AntDir-v0", 37)])
def test_mujoco_token_sizes(env_id, token_dim):
    pytest.importorskip("mujoco")
    assert gym.make(env_id).observation_space[TRANSITIONS_KEY].shape == (5, token_dim)


@pytest.mark.mujoco
def test_half_cheetah_vel_reward_and_tasks():
    pytest.importorskip("mujoco")
    env = gym.make("TrMRL-HalfCheetahVel-v0", split="test", task_index=3)
    _, info = env.reset(seed=0)
    assert info["task"] == {"goal_velocity": pytest.approx(0.525)}
    action = np.full(6, 0.5, dtype=np.float32)
    _, reward, _, _, info = env.step(action)
    assert reward == pytest.approx(-abs(info["x_velocity"] - 0.525) - 0.05 * float(np.sum(action**2)))
    ood = gym.make("TrMRL-HalfCheetahVel-v0", velocity_range=(3.0, 4.0))
    for seed in range(5):
        assert 3.0 <= ood.reset(seed=seed)[1]["task"]["goal_velocity"] <= 4.0
    with pytest.raises(ValueError, match=r"goal_velocity range must be finite with low <= high, got \(3.0, 1.0\)"):
        gym.make("TrMRL-HalfCheetahVel-v0", velocity_range=(3.0, 1.0))
    with pytest.raises(ValueError, match=r"velocity_range must be \(low, high\), got 3"):
        gym.make("TrMRL-HalfCheetahVel-v0", velocity_range=3)


def test_task_samplers_refuse_what_they_could_not_sample():
    with pytest.raises(ValueError, match=r"n_test_tasks must be an int >= 1, got 2\.5"):
        sb3_trmrl.ContinuousTaskSampler("target", 0.0, 1.0, n_test_tasks=2.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="DiscreteTaskSampler 'direction' needs at least one task value, got \\[\\]"):
        sb3_trmrl.DiscreteTaskSampler("direction", [])
    with pytest.raises(ValueError, match="ListTaskSampler needs tasks in both splits; \\['test'\\] is empty"):
        sb3_trmrl.ListTaskSampler(["a"], [], str)


@pytest.mark.mujoco
def test_mujoco_reproducible():
    pytest.importorskip("mujoco")
    a, tasks_a = _first_steps("TrMRL-HalfCheetahVel-v0", seed=1)
    b, tasks_b = _first_steps("TrMRL-HalfCheetahVel-v0", seed=1)
    np.testing.assert_array_equal(a, b)
    assert tasks_a == tasks_b


@pytest.mark.mujoco
@pytest.mark.parametrize(("mode", "target"), [("forward_backward", (-1.0, 0.0)), ("angle", (np.cos(-1.0), np.sin(-1.0)))])
def test_ant_dir_reward(mode, target):
    pytest.importorskip("mujoco")
    env = gym.make("TrMRL-AntDir-v0", direction_mode=mode, split="test", task_index=0)
    assert env.reset(seed=0)[1]["task"] == {"direction": -1.0}
    _, reward, _, _, info = env.step(env.action_space.sample())
    forward = target[0] * info["x_velocity"] + target[1] * info["y_velocity"]
    assert reward == pytest.approx(forward + info["reward_ctrl"] + info["reward_contact"] + info["reward_survive"])
    with pytest.raises(ValueError, match="Unknown direction_mode 'sideways'"):
        gym.make("TrMRL-AntDir-v0", direction_mode="sideways")


@pytest.mark.mujoco
def test_ant_fall_ends_inner_episode_not_trial():
    pytest.importorskip("mujoco")
    env = gym.make("TrMRL-AntDir-v0")
    obs, _ = env.reset(seed=0)
    ant = env.unwrapped
    qpos, qvel = ant.data.qpos.copy(), ant.data.qvel.copy()
    qpos[2] = 1.5  # torso above the healthy z range (0.2, 1.0): the next step ends the inner episode
    ant.set_state(qpos, qvel)
    obs, _, terminated, truncated, info = env.step(np.zeros(8, dtype=np.float32))
    assert not terminated and not truncated
    assert info["inner_reset"] and info["inner_terminated"] and info["episode_in_trial"] == 1
    assert obs[MASK_KEY].tolist() == [1.0, 0.0, 0.0, 0.0, 0.0]  # window cleared for the new inner episode
    steps = 0
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.zeros(8, dtype=np.float32))
        steps += 1
    assert terminated and steps <= 200 and len(info["episode_returns"]) == 2


#: every id with a non-default setting of its own and one of the window's, and how to read both back
_COPY_CASES = [
    ("TrMRL-PointGoal-v0", {"radius": 2.0}, lambda env: env.unwrapped.radius, 2.0),
    ("TrMRL-HalfCheetahVel-v0", {"velocity_range": (3.0, 4.0)}, lambda env: env.unwrapped.task_sampler.high, 4.0),
    ("TrMRL-HalfCheetahDir-v0", {"ctrl_cost_weight": 0.1}, lambda env: env.unwrapped._ctrl_cost_weight, 0.1),
    ("TrMRL-AntDir-v0", {"direction_mode": "angle"}, lambda env: env.unwrapped.direction_mode, "angle"),
    ("TrMRL-ML1-Reach-v0", {"benchmark_seed": 3}, lambda env: env.unwrapped.benchmark_seed, 3),
    ("TrMRL-ML1-Reach-Fresh-v0", {}, lambda env: env.unwrapped.train_goals, "fresh"),
    ("TrMRL-ML1-Push-v0", {}, lambda env: env.unwrapped.task_name, "push-v3"),
    ("TrMRL-ML1-PickPlace-v0", {}, lambda env: env.unwrapped.task_name, "pick-place-v3"),
    ("TrMRL-ML1-v0", {"task_name": "door-open-v3"}, lambda env: env.unwrapped.task_name, "door-open-v3"),
    ("TrMRL-ML45-v0", {"benchmark_seed": 1}, lambda env: env.unwrapped.benchmark_seed, 1),
]


def _copy_marks(env_id: str) -> list:
    if env_id in MUJOCO_IDS:
        return [pytest.mark.mujoco]
    return [pytest.mark.metaworld] if "ML" in env_id else []


@pytest.mark.parametrize(
    ("env_id", "kwargs", "setting", "expected"),
    [pytest.param(*case, marks=_copy_marks(case[0]), id=case[0]) for case in _COPY_CASES],
)
def test_every_id_pickles_and_deep_copies_with_its_settings(env_id, kwargs, setting, expected):
    import copy
    import pickle

    if "ML" in env_id:
        pytest.importorskip("metaworld")
    env = gym.make(env_id, n_transitions=3, **kwargs)
    assert {case[0] for case in _COPY_CASES} == EXPECTED_IDS
    for clone in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert setting(clone) == expected
        assert clone.observation_space[TRANSITIONS_KEY].shape[0] == 3
        obs, _ = clone.reset(seed=0)
        assert clone.observation_space.contains(obs)
        clone.step(clone.action_space.sample())
        clone.close()
    env.close()


def test_effective_env_kwargs_fill_in_registered_and_default_kwargs():
    from sb3_trmrl.envs import effective_env_kwargs

    base = effective_env_kwargs("TrMRL-HalfCheetahVel-v0", {})
    assert base["n_transitions"] == 5 and base["episodes_per_trial"] == 2 and base["memory"] == "episode"
    assert effective_env_kwargs("TrMRL-HalfCheetahVel-v0", {"n_transitions": 5, "episode_length": 200}) == base
    assert effective_env_kwargs("TrMRL-HalfCheetahVel-v0", {"n_transitions": 10}) != base
    assert effective_env_kwargs("TrMRL-ML1-Reach-Fresh-v0", {})["n_transitions"] == 20


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"episode_length": 0}, "episode_length must be an int >= 1, got 0"),
        ({"n_transitions": 0}, "n_transitions must be an int >= 1, got 0"),
        ({"memory": "trail"}, "Unknown memory 'trail'; expected one of"),
        ({"trial_end": "done"}, "Unknown trial_end 'done'; expected one of"),
    ],
)
def test_register_meta_task_refuses_bad_window_settings_when_called(kwargs, message):
    with pytest.raises(ValueError, match=message):
        sb3_trmrl.register_meta_task("BadWindow-v0", PointGoalEnv, **kwargs)
    assert "BadWindow-v0" not in gym.registry
