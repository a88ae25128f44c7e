"""MetaTestSpec: one meta-test's settings, checked once, taken by evaluate_meta, the callback, the video and MetaWorld."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import pytest
from stable_baselines3 import PPO

from sb3_trmrl.callbacks import CALLBACK_PROTOCOL, MetaEvalCallback
from sb3_trmrl.evaluation import evaluate_meta
from sb3_trmrl.meta_tests import META_TEST_PROTOCOLS, MetaTestProtocol, MetaTestSpec
from sb3_trmrl.metaworld_evaluation import metaworld_benchmark
from sb3_trmrl.video import VIDEO_PROTOCOL, record_trial

ENV_ID = "TrMRL-PointGoal-v0"


def test_a_spec_is_frozen_and_keeps_a_read_only_copy_of_its_env_kwargs():
    env_kwargs = {"n_transitions": 5}
    spec = MetaTestSpec(ENV_ID, env_kwargs=env_kwargs)
    env_kwargs["n_transitions"] = 3  # the caller's dict changes; the spec does not
    assert dict(spec.env_kwargs) == {"n_transitions": 5}
    with pytest.raises(TypeError):
        spec.env_kwargs["n_transitions"] = 3  # type: ignore[index]
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.seed = 1  # type: ignore[misc]
    assert pickle.loads(pickle.dumps(spec)) == spec == copy.deepcopy(spec)  # e.g. sent to a worker process


def test_replace_changes_the_spec_and_its_protocol_and_checks_again():
    spec = MetaTestSpec(ENV_ID, protocol="paper_metaworld", seed=3)  # type: ignore[arg-type]
    assert spec.protocol == META_TEST_PROTOCOLS["paper_metaworld"]
    changed = spec.replace(n_tasks=2, split="train", seed=None)  # None leaves the seed as it is
    assert (changed.n_tasks, changed.n_episodes, changed.deterministic, changed.split, changed.seed) == (
        2,
        20,
        False,
        "train",
        3,
    )
    assert changed.protocol.n_exploration_episodes == 10 and spec.n_tasks == 10  # the original is unchanged
    assert spec.replace(protocol="paper", n_episodes=2).protocol == MetaTestProtocol(20, 2, True)
    with pytest.raises(ValueError, match=r"n_exploration_episodes must be an int in \[0, n_episodes=5\), got 10"):
        spec.replace(n_episodes=5)  # the protocol's 10 exploration episodes no longer fit
    with pytest.raises(TypeError, match=r"Unknown meta-test settings \['n_task'\]; the settings are \['env_id'"):
        spec.replace(n_task=2)
    assert MetaTestSpec.of(ENV_ID).protocol == META_TEST_PROTOCOLS["paper"]
    assert MetaTestSpec.of(ENV_ID, CALLBACK_PROTOCOL, seed=2).protocol == CALLBACK_PROTOCOL
    assert MetaTestSpec.of(spec) is spec


@pytest.mark.parametrize(
    ("settings", "error", "message"),
    [
        ({"env_id": "TrMRL-Nope-v0"}, ValueError, "Unknown env id 'TrMRL-Nope-v0'"),
        ({"protocol": "maml"}, ValueError, r"Unknown protocol 'maml'; expected one of \['paper', 'paper_metaworld'\]"),
        ({"protocol": 5}, TypeError, "protocol must be a MetaTestProtocol or one of"),
        ({"split": "val"}, ValueError, r"Unknown split 'val'; expected one of \['train', 'test'\]"),
        ({"seed": -1}, ValueError, r"seed must be an int >= 0 \(and < 2\*\*32\), got -1"),
        ({"env_kwargs": [1]}, TypeError, r"env_kwargs must be a dict of env kwargs, got \[1\]"),
        (
            {"env_kwargs": {"task_index": 1}},
            ValueError,
            r"A meta-test sets 'task_index' itself; got env_kwargs\['task_index'\]=1",
        ),
        ({"normalization": "missing.pkl"}, FileNotFoundError, "No VecNormalize stats at 'missing.pkl'"),
        ({"normalization": 5}, TypeError, "normalization must be a VecNormalize or the path of its saved stats, got 5"),
        ({"wrapper_class": "CurrentTokenWrapper"}, TypeError, "wrapper_class must be a gym.Wrapper class"),
    ],
)
def test_a_bad_setting_is_refused_when_the_spec_is_made(settings, error, message):
    with pytest.raises(error, match=message):
        MetaTestSpec(**{"env_id": ENV_ID, **settings})


def test_evaluate_meta_takes_a_spec_or_an_id_with_the_same_settings(small_model: PPO):
    spec = MetaTestSpec(ENV_ID, MetaTestProtocol(3, 2, deterministic=False), seed=4)
    by_spec = evaluate_meta(small_model, spec)
    by_id = evaluate_meta(small_model, ENV_ID, n_tasks=3, n_episodes=2, deterministic=False, seed=4)
    assert by_spec.to_dict() == by_id.to_dict()
    assert (by_spec.n_tasks, by_spec.n_episodes, by_spec.deterministic, by_spec.seed) == (3, 2, False, 4)
    changed = evaluate_meta(small_model, spec, seed=5)  # a keyword changes the spec's setting
    assert changed.to_dict() == evaluate_meta(small_model, spec.replace(seed=5)).to_dict()
    assert changed.seed == 5 and changed.returns_per_episode != by_spec.returns_per_episode


def test_the_callback_and_the_video_take_a_spec(small_model: PPO, tmp_path):
    assert MetaEvalCallback(ENV_ID).spec.protocol == CALLBACK_PROTOCOL
    spec = MetaTestSpec(ENV_ID, MetaTestProtocol(4, 2, deterministic=True), seed=5)
    callback = MetaEvalCallback(spec, n_tasks=2)
    assert callback.spec == spec.replace(n_tasks=2)
    assert MetaEvalCallback(ENV_ID, env_kwargs={"episodes_per_trial": 9, "n_transitions": 5}).spec.env_kwargs == {
        "n_transitions": 5
    }  # a training env's trial settings are the evaluation's own
    stats = tmp_path / "stats.pkl"
    stats.write_bytes(b"")
    given = MetaTestSpec(ENV_ID, normalization=str(stats), env_kwargs={"n_transitions": 5})
    kept = MetaEvalCallback(given, env_kwargs={"episodes_per_trial": 9}).spec
    assert kept.normalization is None  # the training env's own stats, looked up at each evaluation, or none
    assert kept.env_kwargs == {"n_transitions": 5}  # training kwargs that are all the meta-test's own change nothing
    scored = evaluate_meta(small_model, spec).per_task[1]
    summary = record_trial(small_model, spec, tmp_path / "trial.gif", task=1)
    assert summary["episode_returns"] == pytest.approx(scored["returns"])
    assert VIDEO_PROTOCOL.n_episodes == 2 and record_trial(small_model, ENV_ID, tmp_path / "id.gif")["frames"] > 0


def test_metaworld_benchmark_of_a_spec():
    assert metaworld_benchmark(MetaTestSpec("TrMRL-ML1-Reach-Fresh-v0", seed=5)) == ("reach-v3", 0)  # not the env seed
    pushed = MetaTestSpec("sb3_trmrl:TrMRL-ML1-v0", env_kwargs={"task_name": "push-v3", "benchmark_seed": 2})
    assert metaworld_benchmark(pushed) == ("push-v3", 2)  # the goals the model's env had
    assert metaworld_benchmark(MetaTestSpec("TrMRL-ML45-v0")) == ("ML45", 0)
    with pytest.raises(ValueError, match="MetaWorld's evaluator runs ML1 tasks and ML45: 'TrMRL-PointGoal-v0'"):
        metaworld_benchmark(MetaTestSpec(ENV_ID))
    with pytest.raises(ValueError, match="runs the test split only, got split='train'"):
        metaworld_benchmark(MetaTestSpec("TrMRL-ML45-v0", split="train"))
