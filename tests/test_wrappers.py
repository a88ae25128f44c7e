"""TrialWrapper and TransitionWindowWrapper semantics on a stub meta-task."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import StubTaskEnv

from sb3_trmrl.layout import MASK_KEY, TRANSITIONS_KEY, TransitionLayout
from sb3_trmrl.wrappers import (
    CurrentTokenWrapper,
    TaskObservationWrapper,
    TransitionWindowWrapper,
    TrialWrapper,
    make_meta_env,
)

LAYOUT = TransitionLayout(obs_dim=2, action_dim=1)


def _rollout(env, n_steps, action=0.5):
    observations, infos = [env.reset(seed=0)[0]], []
    for _ in range(n_steps):
        obs, reward, terminated, truncated, info = env.step(np.array([action], dtype=np.float32))
        observations.append(obs)
        infos.append((reward, terminated, truncated, info))
        if terminated or truncated:
            break
    return observations, infos


def test_window_layout_and_mask():
    env = make_meta_env(StubTaskEnv(), episodes_per_trial=1, episode_length=10, n_transitions=3)
    observations, _ = _rollout(env, 4, action=0.5)
    first = observations[0]
    assert first[TRANSITIONS_KEY].dtype == np.float32 and first[MASK_KEY].dtype == np.float32
    assert first[MASK_KEY].tolist() == [1.0, 0.0, 0.0]
    # The first token: s_0, zero action, reward and done; padded rows are zero.
    np.testing.assert_array_equal(first[TRANSITIONS_KEY][0], [0.0, first[TRANSITIONS_KEY][0, 1], 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(first[TRANSITIONS_KEY][1:], 0.0)
    second = observations[1]
    assert second[MASK_KEY].tolist() == [1.0, 1.0, 0.0]
    token = second[TRANSITIONS_KEY][1]
    assert token[LAYOUT.state][0] == 1.0  # s_1
    assert token[LAYOUT.action][0] == 0.5  # a_0
    assert token[LAYOUT.reward] == 10.0  # r_0
    assert token[LAYOUT.done] == 0.0
    # Once full, the window slides: oldest first, current last.
    last = observations[4]
    assert last[MASK_KEY].tolist() == [1.0, 1.0, 1.0]
    assert last[TRANSITIONS_KEY][:, 0].tolist() == [2.0, 3.0, 4.0]
    assert last[TRANSITIONS_KEY][:, LAYOUT.reward].tolist() == [20.0, 30.0, 40.0]


def test_observations_are_copies():
    env = make_meta_env(StubTaskEnv(), episodes_per_trial=1, episode_length=10, n_transitions=2)
    observations, _ = _rollout(env, 3)
    assert observations[0][TRANSITIONS_KEY][0, 0] == 0.0 and observations[1][TRANSITIONS_KEY][1, 0] == 1.0


@pytest.mark.parametrize("memory", ["episode", "trial"])
def test_inner_episode_boundary(memory):
    env = make_meta_env(StubTaskEnv(), episodes_per_trial=2, episode_length=3, n_transitions=5, memory=memory)
    observations, steps = _rollout(env, 10)
    assert len(steps) == 6  # 2 inner episodes of 3 steps form one gymnasium episode
    assert [info["episode_in_trial"] for *_, info in steps] == [0, 0, 1, 1, 1, 1]
    assert [terminated for _, terminated, _, _ in steps] == [False] * 5 + [True]
    assert steps[2][3]["inner_reset"] and not steps[2][3]["inner_terminated"]
    boundary = observations[3]  # the first observation of inner episode 1
    if memory == "episode":
        assert boundary[MASK_KEY].tolist() == [1.0, 0.0, 0.0, 0.0, 0.0]
        np.testing.assert_array_equal(boundary[TRANSITIONS_KEY][0, 2:], 0.0)  # zero action, reward, done
    else:
        assert boundary[MASK_KEY].tolist() == [1.0, 1.0, 1.0, 1.0, 0.0]
        token = boundary[TRANSITIONS_KEY][3]
        assert token[0] == 0.0  # s_0 of the new episode
        assert token[LAYOUT.reward] == 30.0 and token[LAYOUT.done] == 1.0  # last transition of episode 0
    final_info = steps[-1][3]
    assert final_info["episode_returns"] == [60.0, 60.0]
    assert "is_success" not in final_info


def test_termination_mid_trial_starts_next_inner_episode():
    stub = StubTaskEnv(terminate_at=2)
    env = make_meta_env(stub, episodes_per_trial=3, episode_length=50)
    _, steps = _rollout(env, 20)
    assert len(steps) == 6
    assert [s[3]["episode_in_trial"] for s in steps] == [0, 1, 1, 2, 2, 2]  # the returned observation's episode
    assert steps[1][3]["inner_terminated"] is True
    assert steps[-1][1] is True
    assert stub.n_resets == 3


def test_success_reporting():
    env = make_meta_env(StubTaskEnv(report_success=True), episodes_per_trial=2, episode_length=3)
    _, steps = _rollout(env, 10)
    info = steps[-1][3]
    assert info["episode_successes"] == [True, True] and info["is_success"] is True


def test_task_per_trial_seeded_and_info():
    def tasks(seed):
        env = make_meta_env(StubTaskEnv(), episodes_per_trial=1, episode_length=2)
        out = [env.reset(seed=seed)[1]["task"]["value"]]
        for _ in range(4):
            out.append(env.reset()[1]["task"]["value"])
        return out

    assert tasks(3) == tasks(3)
    assert tasks(3) != tasks(4)
    assert len(set(tasks(3))) == 5


def test_test_split_and_task_index():
    env = make_meta_env(StubTaskEnv(), episodes_per_trial=1, episode_length=2, split="test", task_index=2)
    assert env.reset(seed=0)[1]["task"] == {"value": 0.625}
    env = make_meta_env(StubTaskEnv(), episodes_per_trial=1, episode_length=2, split="test")
    assert env.reset(options={"task_index": 1})[1]["task"] == {"value": 0.375}
    values = {env.reset()[1]["task"]["value"] for _ in range(50)}
    assert values <= {0.125, 0.375, 0.625, 0.875}


def test_trial_end_truncated_option():
    env = make_meta_env(StubTaskEnv(), episodes_per_trial=1, episode_length=2, trial_end="truncated")
    _, steps = _rollout(env, 5)
    assert steps[-1][1:3] == (False, True)


@pytest.mark.parametrize("state_only", [True, False])
def test_current_token_wrapper(state_only):
    window_env = make_meta_env(StubTaskEnv(), episodes_per_trial=1, episode_length=5, n_transitions=2)
    env = CurrentTokenWrapper(window_env, state_only=state_only)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.shape == ((2,) if state_only else (5,)) and obs.shape == env.observation_space.shape
    for step in range(1, 4):
        obs, *_ = env.step(np.full(1, 0.5, dtype=np.float32))
        assert obs[0] == step
        if not state_only:
            assert obs[LAYOUT.action][0] == 0.5 and obs[LAYOUT.reward] == 10.0 * step


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_transitions": 0}, "n_transitions must be an int >= 1, got 0"),
        ({"memory": "forever"}, "Unknown memory 'forever'"),
        ({"episodes_per_trial": 0}, "episodes_per_trial must be an int >= 1, got 0"),
        ({"split": "val"}, "Unknown split 'val'"),
        ({"trial_end": "never"}, "Unknown trial_end 'never'"),
        ({"task_index": -1, "split": "test"}, "task_index must be an int >= 0, got -1"),
        ({"task_index": 0, "split": "train"}, "continuous distribution"),
    ],
)
def test_bad_arguments(kwargs, message):
    arguments = {"episodes_per_trial": 1, "episode_length": 2, **kwargs}
    with pytest.raises(ValueError, match=message):
        make_meta_env(StubTaskEnv(), **arguments)


def test_non_meta_env_rejected():
    import gymnasium as gym

    with pytest.raises(TypeError, match="task_sampler"):
        TrialWrapper(gym.make("Pendulum-v1"))
    with pytest.raises(TypeError, match="Box observation and action"):
        TransitionWindowWrapper(gym.make("CartPole-v1"))


def test_task_observation_wrapper():
    env = TaskObservationWrapper(
        make_meta_env(StubTaskEnv(), episodes_per_trial=2, episode_length=2, split="test", task_index=1)
    )
    obs, _ = env.reset(seed=0)
    assert env.observation_space.shape == (3,)
    np.testing.assert_allclose(obs, [0.0, 0.375, 0.375])  # s_0 = [count, task], then the task parameter
    obs, *_ = env.step(np.zeros(1, dtype=np.float32))
    np.testing.assert_allclose(obs, [1.0, 0.375, 0.375])
