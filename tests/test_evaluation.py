"""evaluate_meta and the meta-test protocol on the toy task."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

from sb3_trmrl import CurrentTokenWrapper
from sb3_trmrl.evaluation import (
    META_TEST_PROTOCOLS,
    MetaEvalResult,
    MetaTestProtocol,
    MetaTestSpec,
    evaluate_meta,
)

ENV_ID = "TrMRL-PointGoal-v0"
SMALL = {"preset": "cpu", "d_model": 16, "n_heads": 2, "n_layers": 1, "dim_feedforward": 32}


@pytest.fixture(scope="module")
def model(small_model: PPO) -> PPO:
    return small_model


def test_protocol_shapes_and_reproducibility(model):
    result = evaluate_meta(model, ENV_ID, n_tasks=4, n_episodes=3, seed=1)
    assert len(result.returns_per_episode) == 3 and len(result.returns_std_per_episode) == 3
    assert result.success_per_episode is None
    assert len(result.reward_per_step) == 3 * 20
    # 4 of the 20 held-out angles, spread over [0, π]: indices 2, 7, 12, 17.
    assert [t["task"]["goal_angle"] for t in result.per_task] == pytest.approx(
        [np.pi * (k + 0.5) / 20 for k in (2, 7, 12, 17)]
    )
    per_task_returns = np.array([t["returns"] for t in result.per_task])
    np.testing.assert_allclose(per_task_returns.mean(axis=0), result.returns_per_episode)
    # The per-step curve sums to the per-episode returns.
    np.testing.assert_allclose(np.sum(result.reward_per_step), np.sum(result.returns_per_episode))
    again = evaluate_meta(model, ENV_ID, n_tasks=4, n_episodes=3, seed=1)
    assert again.to_dict() == result.to_dict()
    json.dumps(result.to_dict())
    assert "episode" in result.table()


def test_result_round_trips_through_json(model):
    result = evaluate_meta(model, ENV_ID, n_tasks=2, n_episodes=2, seed=1)
    result.reward_per_step[-1] = float("nan")  # a step no task reached
    loaded = MetaEvalResult.from_dict(json.loads(json.dumps(result.to_dict())))
    assert loaded.to_dict() == result.to_dict() and np.isnan(loaded.reward_per_step[-1])
    assert loaded.table() == result.table()


def test_result_records_how_it_was_evaluated(model):
    sampled = evaluate_meta(model, ENV_ID, n_tasks=1, n_episodes=1, deterministic=False, seed=3)
    assert (sampled.deterministic, sampled.seed, sampled.env_kwargs) == (False, 3, None)
    assert "sampled actions" in sampled.table()
    mean = evaluate_meta(model, ENV_ID, n_tasks=1, n_episodes=1)
    assert (mean.deterministic, mean.seed) == (True, 0) and "mean actions" in mean.table()
    # A result saved before these fields existed still loads; it just does not say.
    old = {k: v for k, v in mean.to_dict().items() if k not in ("deterministic", "seed", "env_kwargs")}
    loaded = MetaEvalResult.from_dict(old)
    assert loaded.deterministic is None and "actions" not in loaded.table()


def test_train_split_draws_seeded_tasks(model):
    first = evaluate_meta(model, ENV_ID, n_tasks=3, n_episodes=1, split="train", seed=4)
    again = evaluate_meta(model, ENV_ID, n_tasks=3, n_episodes=1, split="train", seed=4)
    angles = [t["task"]["goal_angle"] for t in first.per_task]
    assert angles == [t["task"]["goal_angle"] for t in again.per_task] and len(set(angles)) == 3


def test_stochastic_evaluation_is_seeded_and_leaves_the_global_rng(model):
    th.manual_seed(123)
    expected_next = th.rand(1)
    th.manual_seed(123)
    a = evaluate_meta(model, ENV_ID, n_tasks=2, n_episodes=1, deterministic=False, seed=5)
    assert th.rand(1) == expected_next
    b = evaluate_meta(model, ENV_ID, n_tasks=2, n_episodes=1, deterministic=False, seed=5)
    assert a.returns_per_episode == b.returns_per_episode


def test_prefixed_env_id(model):
    assert len(evaluate_meta(model, "sb3_trmrl:TrMRL-PointGoal-v0", n_tasks=1, n_episodes=1).returns_per_episode) == 1


def test_features_recorded(model):
    result = evaluate_meta(model, ENV_ID, n_tasks=3, n_episodes=1, record_features=True)
    assert result.features.shape == (3 * 20, 16) and sorted(set(result.feature_tasks.tolist())) == [0, 1, 2]


def test_ood_kwargs_and_wrapper():
    mlp = PPO(
        "MlpPolicy", make_vec_env(ENV_ID, wrapper_class=CurrentTokenWrapper, wrapper_kwargs={"state_only": True}), n_steps=40
    )
    result = evaluate_meta(
        mlp, ENV_ID, n_tasks=2, n_episodes=1, wrapper_class=lambda env: CurrentTokenWrapper(env, state_only=True)
    )
    assert len(result.returns_per_episode) == 1
    pytest.importorskip("mujoco")
    cheetah = PPO("TrMRLPolicy", "TrMRL-HalfCheetahVel-v0", n_steps=40, policy_kwargs=SMALL)
    ood = evaluate_meta(cheetah, "TrMRL-HalfCheetahVel-v0", n_tasks=2, n_episodes=1, env_kwargs={"velocity_range": (3, 4)})
    assert [t["task"]["goal_velocity"] for t in ood.per_task] == pytest.approx(
        [3.275, 3.775]
    )  # 2 of the 20 OOD test velocities
    assert ood.env_kwargs == {"velocity_range": [3, 4]} and "env_kwargs={'velocity_range': [3, 4]}" in ood.table()
    loaded = MetaEvalResult.from_dict(json.loads(json.dumps(ood.to_dict())))
    assert loaded.to_dict() == ood.to_dict() and loaded.table() == ood.table()


def test_protocol_presets_are_the_papers():
    assert META_TEST_PROTOCOLS["paper"].kwargs() == {
        "n_tasks": 20,
        "n_episodes": 6,
        "deterministic": True,
        "n_exploration_episodes": 0,
    }  # the paper's fast-adaptation test
    assert MetaTestSpec(ENV_ID).protocol == META_TEST_PROTOCOLS["paper"]  # evaluate_meta's default, on an id
    assert META_TEST_PROTOCOLS["paper_metaworld"].kwargs() == {
        "n_tasks": 10,
        "n_episodes": 20,
        "deterministic": False,
        "n_exploration_episodes": 10,
    }  # the official code's MetaEvaluator
    with pytest.raises(ValueError, match=r"n_exploration_episodes must be an int in \[0, n_episodes=3\), got 3"):
        MetaTestProtocol(n_tasks=1, n_episodes=3, deterministic=True, n_exploration_episodes=3)
    with pytest.raises(ValueError, match="n_tasks must be an int >= 1, got 0"):
        MetaTestProtocol(n_tasks=0, n_episodes=3, deterministic=True)


def test_evaluation_success_leaves_out_the_exploration_episodes(model):
    protocol = MetaTestProtocol(n_tasks=2, n_episodes=3, deterministic=False, n_exploration_episodes=1)
    result = evaluate_meta(model, ENV_ID, **protocol.kwargs())
    assert result.n_exploration_episodes == 1 and result.deterministic is False and result.n_episodes == 3
    assert result.evaluation_success() is None  # PointGoal reports no success
    assert MetaEvalResult.from_dict(json.loads(json.dumps(result.to_dict()))).n_exploration_episodes == 1
    # Success per episode index 0, 0.5, 1 (two tasks): the evaluation episodes are the last two.
    data = {**result.to_dict(), "success_per_episode": [0.0, 0.5, 1.0], "success_std_per_episode": [0.0, 0.5, 0.0]}
    scored = MetaEvalResult.from_dict(data)
    assert scored.evaluation_success() == pytest.approx(0.75)
    assert "success over evaluation episodes 2-3: 0.750" in scored.table()
    assert MetaEvalResult.from_dict({**data, "n_exploration_episodes": 0}).evaluation_success() == pytest.approx(0.5)
    with pytest.raises(ValueError, match=r"n_exploration_episodes must be an int in \[0, n_episodes=3\), got -1"):
        evaluate_meta(model, ENV_ID, n_tasks=1, n_episodes=3, n_exploration_episodes=-1)


def test_bad_input(model):
    with pytest.raises(ValueError, match="n_episodes must be an int >= 1, got 0"):
        evaluate_meta(model, ENV_ID, n_episodes=0)
    with pytest.raises(ValueError, match="Unknown env id 'TrMRL-Nope-v0'"):
        evaluate_meta(model, "TrMRL-Nope-v0")
    with pytest.raises(ValueError, match="does not match"):
        evaluate_meta(model, ENV_ID, n_tasks=1, n_episodes=1, env_kwargs={"n_transitions": 3})
    with pytest.raises(ValueError, match="sets 'split' itself"):
        evaluate_meta(model, ENV_ID, env_kwargs={"split": "train"})
    with pytest.raises(ValueError, match="seed must be an int >= 0 \\(and < 2\\*\\*32\\), got -1"):
        evaluate_meta(model, ENV_ID, seed=-1)
    with pytest.raises(ValueError, match="'Pendulum-v1' is not a meta-task id"):
        evaluate_meta(model, "Pendulum-v1")
    with pytest.raises(TypeError, match="env_id must be a registered id"):
        evaluate_meta(model, None)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="model must be a trained SB3 model"):
        evaluate_meta("model.zip", ENV_ID)  # type: ignore[arg-type]


def test_a_dict_that_is_not_a_saved_result_is_named(model):
    data = evaluate_meta(model, ENV_ID, n_tasks=1, n_episodes=1).to_dict()
    assert MetaEvalResult.from_dict(data).to_dict() == data
    with pytest.raises(ValueError, match=r"Not a saved meta-test result: it lacks \['reward_per_step', 'per_task'\]"):
        MetaEvalResult.from_dict({k: v for k, v in data.items() if k not in ("reward_per_step", "per_task")})


def test_bad_normalization_stats_are_named(model, tmp_path):
    from stable_baselines3.common.vec_env import VecNormalize

    kwargs = {"n_tasks": 1, "n_episodes": 1}
    with pytest.raises(FileNotFoundError, match=r"No VecNormalize stats at '.*missing\.pkl'"):
        evaluate_meta(model, ENV_ID, normalization=str(tmp_path / "missing.pkl"), **kwargs)
    model.save(tmp_path / "model.zip")
    with pytest.raises(ValueError, match=r"model\.zip' is not a VecNormalize stats file"):
        evaluate_meta(model, ENV_ID, normalization=str(tmp_path / "model.zip"), **kwargs)
    with pytest.raises(TypeError, match="normalization must be a VecNormalize or the path of its saved stats, got 5"):
        evaluate_meta(model, ENV_ID, normalization=5, **kwargs)  # type: ignore[arg-type]
    other = VecNormalize(make_vec_env(ENV_ID, env_kwargs={"n_transitions": 3}), norm_obs_keys=["transitions"])
    other.save(tmp_path / "other.pkl")
    with pytest.raises(ValueError, match="were saved for another observation space"):
        evaluate_meta(model, ENV_ID, normalization=str(tmp_path / "other.pkl"), **kwargs)
    with pytest.raises(ValueError, match="does not match"):  # the model's space is checked first, not the stats'
        evaluate_meta(model, ENV_ID, env_kwargs={"n_transitions": 3}, normalization=str(tmp_path / "other.pkl"))
