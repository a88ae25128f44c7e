"""MetaWorld ML1 / ML45 meta-task envs: spaces and checkers, task splits, seeding and 10-episode trials."""

from __future__ import annotations

import importlib
import json
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import sb3_trmrl  # noqa: F401  (registers the TrMRL-* ids)

pytest.importorskip("metaworld")

from sb3_trmrl.envs.metaworld import ML1_TASK_NAMES, MetaWorldML1Env, MetaWorldML45Env, get_benchmark

pytestmark = pytest.mark.metaworld


def _make_reach(**kwargs) -> gym.Env:
    """TrMRL-ML1-Reach-v0 with overridden trial kwargs."""
    return gym.make("TrMRL-ML1-Reach-v0", **kwargs)


def _run_trial(env: gym.Env, seed: int) -> tuple[list[dict], bool]:
    """Run one trial with random actions; return every step's info and whether it ended by termination."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    infos = []
    while True:
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        infos.append(info)
        if terminated or truncated:
            return infos, terminated


@pytest.mark.parametrize(
    ("env_id", "kwargs", "task_name"),
    [
        ("TrMRL-ML1-Reach-v0", {}, "reach-v3"),
        ("TrMRL-ML1-Push-v0", {}, "push-v3"),
        ("TrMRL-ML1-PickPlace-v0", {}, "pick-place-v3"),
        ("TrMRL-ML1-v0", {"task_name": "door-open-v3"}, "door-open-v3"),
        ("TrMRL-ML1-Reach-Fresh-v0", {}, "reach-v3"),
    ],
)
def test_ml1_ids_pass_checkers(env_id, kwargs, task_name):
    env = gym.make(env_id, **kwargs)
    sb3_check_env(env, warn=True)
    gym_check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=0)
    n = gym.spec(env_id).kwargs.get("n_transitions", 5)  # 20 for the fresh-goal id
    assert obs["transitions"].shape == (n, 45) and obs["transitions"].dtype == np.float32
    assert obs["mask"].tolist() == [1.0] + [0.0] * (n - 1)
    assert info["task"]["task_name"] == task_name and info["task"]["split"] == "train"
    assert json.loads(json.dumps(info["task"])) == info["task"]
    env.close()


def test_inner_env_spaces_and_checker():
    env = MetaWorldML1Env("reach-v3")
    assert env.observation_space.shape == (39,) and env.observation_space.dtype == np.float32
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    assert "rgb_array" in env.metadata["render_modes"]
    gym_check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and np.all(obs[-3:] == 0.0)  # the goal is hidden
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert obs.dtype == np.float32 and isinstance(reward, float) and "success" in info
    assert not terminated and not truncated
    # Reach's info["obj_to_target"] is the hand-goal distance: the two analysis properties give it back.
    distance = np.linalg.norm(env.hand_position - env.goal_position)
    assert distance == pytest.approx(info["obj_to_target"]) and np.all(obs[-3:] == 0.0)


def test_push_object_position_is_where_obj_to_target_is_measured_from():
    """Push's ``obj_to_target`` is the puck-goal distance; the puck is the observation's first object too."""
    env = MetaWorldML1Env("push-v3")
    env.reset(seed=0)
    obs, _, _, _, info = env.step(np.zeros(4, dtype=np.float32))
    np.testing.assert_allclose(env.object_position, obs[4:7], atol=1e-6)  # MetaWorld's obs: hand, gripper, object
    distance = np.linalg.norm(env.object_position - env.goal_position)
    assert distance == pytest.approx(info["obj_to_target"])
    assert np.linalg.norm(env.hand_position - env.object_position) > 0.05  # the hand starts away from the puck


def test_ml1_task_name_validation():
    with pytest.raises(ValueError, match="reach-v3") as excinfo:
        gym.make("TrMRL-ML1-v0")
    assert "None" in str(excinfo.value) and "door-open-v3" in str(excinfo.value)
    with pytest.raises(ValueError, match="nope-v3"):
        gym.make("TrMRL-ML1-v0", task_name="nope-v3")
    env = gym.make("TrMRL-ML1-v0", task_name="door-open-v3")
    _, info = env.reset(seed=1)
    assert info["task"]["task_name"] == "door-open-v3"
    env.step(env.action_space.sample())
    assert ML1_TASK_NAMES == sorted(ML1_TASK_NAMES) and "reach-v3" in ML1_TASK_NAMES


def test_ml1_goal_splits_are_disjoint_and_reproducible():
    first, second = MetaWorldML1Env("reach-v3"), MetaWorldML1Env("reach-v3")
    goals = {}
    for split in ("train", "test"):
        tasks = first.task_sampler.tasks(split)
        assert len(tasks) == 50
        goals[split] = {tuple(first.task_sampler.describe(task)["rand_vec"]) for task in tasks}
        assert len(goals[split]) == 50
        descriptions = [first.task_sampler.describe(task) for task in tasks]
        assert descriptions == [second.task_sampler.describe(task) for task in second.task_sampler.tasks(split)]
    assert not goals["train"] & goals["test"]
    rebuilt = get_benchmark.__wrapped__("reach-v3", 0)  # a fresh build, bypassing the per-process cache
    assert rebuilt.train_tasks == first.benchmark.train_tasks and rebuilt.test_tasks == first.benchmark.test_tasks
    other_seed = MetaWorldML1Env("reach-v3", benchmark_seed=1)
    assert other_seed.task_sampler.describe(other_seed.task_sampler.tasks("train")[0]) != first.task_sampler.describe(
        first.task_sampler.tasks("train")[0]
    )


def test_ml1_same_seed_same_observations_and_tasks():
    def rollout(seed: int) -> tuple[list[np.ndarray], list[list[float]]]:
        env = _make_reach(episode_length=5, episodes_per_trial=2)
        env.action_space.seed(seed)
        observations, tasks = [], []
        obs, info = env.reset(seed=seed)
        for _ in range(3):
            tasks.append(info["task"]["rand_vec"])
            observations.append(obs["transitions"])
            for _ in range(10):
                obs, *_ = env.step(env.action_space.sample())
                observations.append(obs["transitions"])
            obs, info = env.reset()
        return observations, tasks

    obs_a, tasks_a = rollout(3)
    obs_b, tasks_b = rollout(3)
    assert tasks_a == tasks_b and len({tuple(t) for t in tasks_a}) > 1
    for a, b in zip(obs_a, obs_b, strict=True):
        np.testing.assert_array_equal(a, b)
    _, tasks_c = rollout(4)
    assert tasks_c != tasks_a


def test_ml1_fresh_train_goals():
    env = _make_reach(train_goals="fresh", episode_length=3, episodes_per_trial=1)
    inner = env.unwrapped
    listed = MetaWorldML1Env("reach-v3")
    benchmark_train = {tuple(listed.task_sampler.describe(task)["rand_vec"]) for task in listed.task_sampler.tasks("train")}
    box = inner._env._random_reset_space  # where MetaWorld draws reach's object and goal positions
    goals = []
    for seed in range(6):
        _, info = env.reset(seed=seed)
        task = info["task"]
        assert task["split"] == "train" and task["task_index"] is None and json.loads(json.dumps(task)) == task
        rand_vec = np.array(task["rand_vec"])
        assert np.all(rand_vec >= box.low) and np.all(rand_vec <= box.high)
        assert np.linalg.norm(rand_vec[:2] - rand_vec[3:5]) >= 0.15  # reach's own rejection rule
        np.testing.assert_allclose(inner.goal_position, rand_vec[3:])  # the drawn goal is the one set
        env.step(env.action_space.sample())
        goals.append(tuple(task["rand_vec"]))
    assert len(set(goals)) == 6 and not set(goals) & benchmark_train
    _, info = env.reset(seed=2)
    assert tuple(info["task"]["rand_vec"]) == goals[2]  # same seed, same goal
    # The test split is ML1's held-out goals, as without fresh goals; the train split has no index.
    assert inner.task_sampler.tasks("test") == listed.task_sampler.tasks("test")
    test_env = _make_reach(train_goals="fresh", split="test", task_index=4)
    assert test_env.reset(seed=0)[1]["task"] == listed.task_sampler.describe(listed.task_sampler.tasks("test")[4])
    with pytest.raises(ValueError, match="continuous distribution"):
        _make_reach(train_goals="fresh", task_index=0)
    with pytest.raises(ValueError, match="'everywhere'"):
        _make_reach(train_goals="everywhere")
    env.close()


def test_fresh_reach_id_is_reach_with_its_measured_kwargs():
    """TrMRL-ML1-Reach-Fresh-v0 bakes in the kwargs the fresh-goal results were measured with."""
    kwargs = {"train_goals": "fresh", "episodes_per_trial": 1, "n_transitions": 20}
    by_id, explicit = gym.make("TrMRL-ML1-Reach-Fresh-v0", episode_length=3), _make_reach(episode_length=3, **kwargs)
    assert by_id.observation_space == explicit.observation_space and by_id.observation_space["transitions"].shape == (20, 45)
    for env in (by_id, explicit):
        env.action_space.seed(0)
    for seed in (0, 1):
        (obs_a, info_a), (obs_b, info_b) = by_id.reset(seed=seed), explicit.reset(seed=seed)
        assert info_a["task"] == info_b["task"] and info_a["task"]["task_index"] is None
        np.testing.assert_array_equal(obs_a["transitions"], obs_b["transitions"])
        for _ in range(3):  # one 3-step episode is the whole trial
            action = by_id.action_space.sample()
            *_, terminated_a, _, _ = by_id.step(action)
            *_, terminated_b, _, _ = explicit.step(action)
        assert terminated_a and terminated_b
    # Its held-out goals are ML1's, and the evaluator's trial length still overrides the id's one episode.
    test_env = gym.make("TrMRL-ML1-Reach-Fresh-v0", split="test", task_index=4, episodes_per_trial=6)
    listed = MetaWorldML1Env("reach-v3")
    assert test_env.reset(seed=0)[1]["task"] == listed.task_sampler.describe(listed.task_sampler.tasks("test")[4])
    assert test_env.get_wrapper_attr("episodes_per_trial") == 6
    for env in (by_id, explicit, test_env, listed):
        env.close()


def test_oracle_sees_fresh_goals():
    from sb3_trmrl.wrappers import TaskObservationWrapper

    env = TaskObservationWrapper(_make_reach(train_goals="fresh", episode_length=3, episodes_per_trial=1))
    obs, info = env.reset(seed=0)
    assert obs.shape == (39 + 6,)
    np.testing.assert_allclose(obs[39:], info["task"]["rand_vec"], rtol=1e-6)


def test_ml1_task_index_picks_the_test_goal():
    env = gym.make("TrMRL-ML1-Reach-v0", split="test", task_index=7)
    sampler = env.unwrapped.task_sampler
    expected = sampler.describe(sampler.tasks("test")[7])
    assert expected["split"] == "test" and expected["task_index"] == 7
    for seed in (0, 1):
        _, info = env.reset(seed=seed)
        assert info["task"] == expected
    _, info = env.reset(options={"task_index": 3})
    assert info["task"]["rand_vec"] == sampler.describe(sampler.tasks("test")[3])["rand_vec"]


def test_ml1_trial_of_ten_episodes():
    env = _make_reach(episode_length=5)
    infos, terminated = _run_trial(env, seed=0)
    assert len(infos) == 50 and terminated
    episode_in_trial = [info["episode_in_trial"] for info in infos]
    assert episode_in_trial == sorted(episode_in_trial) and set(episode_in_trial) == set(range(10))
    assert sum(info.get("inner_reset", False) for info in infos) == 9
    last = infos[-1]
    assert len(last["episode_returns"]) == 10 and all(np.isfinite(last["episode_returns"]))
    assert len(last["episode_successes"]) == 10 and all(isinstance(s, bool) for s in last["episode_successes"])
    assert last["is_success"] == last["episode_successes"][-1]


def test_ml1_full_length_inner_episode_is_reset_at_truncation():
    """MetaWorld raises when stepped after its 500-step truncation: the trial wrapper must reset it."""
    env = _make_reach(episodes_per_trial=2, episode_length=None)
    infos, terminated = _run_trial(env, seed=0)
    assert terminated and len(infos) == 1000 and infos[499]["inner_reset"] and len(infos[-1]["episode_returns"]) == 2


@pytest.mark.slow
def test_ml45_classes_and_one_step():
    env = MetaWorldML45Env()
    sampler = env.task_sampler
    train_names = {task.env_name for task in sampler.tasks("train")}
    test_names = {task.env_name for task in sampler.tasks("test")}
    assert len(train_names) == 45 and len(test_names) == 5 and not train_names & test_names
    assert len(sampler.tasks("train")) == 45 * 50 and len(sampler.tasks("test")) == 5 * 50
    wrapped = gym.make("TrMRL-ML45-v0", split="test", task_index=100)
    sb3_check_env(wrapped, warn=True)
    gym_check_env(wrapped, skip_render_check=True)
    obs, info = wrapped.reset(seed=0)
    assert info["task"]["task_name"] in test_names and obs["transitions"].shape == (5, 45)
    obs, reward, terminated, truncated, info = wrapped.step(wrapped.action_space.sample())
    assert np.isfinite(reward) and not terminated and not truncated and info["episode_in_trial"] == 0
    for index in (0, 2000):  # switching classes creates (and then reuses) one MetaWorld env per class
        env.set_task(sampler.tasks("train")[index])
        env.reset(seed=index)
        env.step(env.action_space.sample())
    assert len(env._envs) == 2


def test_missing_metaworld_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "metaworld", None)  # makes `import metaworld` fail
    monkeypatch.delitem(sys.modules, "sb3_trmrl.envs.metaworld")
    with pytest.raises(ImportError, match=r"pip install 'sb3_trmrl\[metaworld\]'"):
        importlib.import_module("sb3_trmrl.envs.metaworld")


def test_metaworld_own_evaluator_drives_a_trmrl_model(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_trmrl.metaworld_evaluation import evaluate_metaworld

    venv = VecNormalize(make_vec_env("TrMRL-ML1-Reach-v0", n_envs=1), norm_obs_keys=["transitions"])
    model = PPO("TrMRLPolicy", venv, n_steps=32, policy_kwargs={"preset": "paper_metaworld", "n_layers": 1})
    venv.save(tmp_path / "vecnormalize.pkl")
    result = evaluate_metaworld(
        model, "reach-v3", num_episodes=1, meta_batch_size=2, normalization=str(tmp_path / "vecnormalize.pkl")
    )
    assert set(result["success_rate_per_task"]) == {"reach-v3"}
    assert 0.0 <= result["mean_success_rate"] <= 1.0 and np.isfinite(result["mean_return"])
    # MetaWorld's meta-RL protocol: adaptation rollouts on fixed goals (the window adapts), then evaluation.
    meta = evaluate_metaworld(
        model,
        "reach-v3",
        meta_batch_size=2,
        protocol="metalearning",
        num_evals=1,
        adaptation_episodes=1,
        evaluation_episodes=1,
        normalization=str(tmp_path / "vecnormalize.pkl"),
    )
    assert meta["protocol"] == "metalearning" and set(meta["success_rate_per_task"]) == {"reach-v3"}
    assert 0.0 <= meta["mean_success_rate"] <= 1.0 and np.isfinite(meta["mean_return"])
    with pytest.raises(ValueError, match="protocol"):
        evaluate_metaworld(model, "reach-v3", protocol="maml")
    with pytest.raises(ValueError, match="seed must be an int >= 0 \\(and < 2\\*\\*32\\), got -1"):
        evaluate_metaworld(model, "reach-v3", seed=-1)
