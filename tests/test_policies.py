"""TrMRLPolicy with stock PPO: alias, presets, init ownership, value-function options, save/load, VecNormalize."""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecNormalize

from sb3_trmrl import MASK_KEY, TRANSITIONS_KEY, TrMRLPolicy
from sb3_trmrl.policies import PRESETS, effective_policy_kwargs
from sb3_trmrl.torch_layers import CurrentTokenExtractor, TrMRLExtractor

ENV_ID = "TrMRL-PointGoal-v0"
SMALL = {"preset": "cpu", "d_model": 16, "n_heads": 2, "n_layers": 2, "dim_feedforward": 32}
TINY_PPO: dict[str, Any] = {"n_steps": 32, "batch_size": 16, "n_epochs": 1}


def _model(seed: int = 0, **policy_kwargs) -> PPO:
    return PPO("TrMRLPolicy", ENV_ID, seed=seed, policy_kwargs={**SMALL, **policy_kwargs}, **TINY_PPO)


def _transformer_state(policy: TrMRLPolicy) -> dict[str, th.Tensor]:
    return {key: value.clone() for key, value in policy.features_extractor.state_dict().items()}


def test_alias_and_defaults():
    model = PPO("TrMRLPolicy", ENV_ID, **TINY_PPO)
    assert isinstance(model.policy, TrMRLPolicy)
    extractor = model.policy.features_extractor
    assert isinstance(extractor, TrMRLExtractor)
    assert extractor.features_dim == 128 and len(extractor.layers) == 4  # paper MuJoCo preset by default
    assert extractor.layers[0].linear1.out_features == 512 and extractor.layers[0].attention.n_heads == 16
    assert isinstance(model.policy.vf_features_extractor, CurrentTokenExtractor)
    assert model.policy.log_std.exp().tolist() == pytest.approx([1.0, 1.0])


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_presets_and_overrides(preset):
    model = PPO("TrMRLPolicy", ENV_ID, policy_kwargs={"preset": preset, "n_layers": 1}, **TINY_PPO)
    extractor = model.policy.features_extractor
    assert extractor.features_dim == PRESETS[preset]["d_model"]
    assert len(extractor.layers) == 1
    assert extractor.layers[0].attention.n_heads == PRESETS[preset]["n_heads"]


def test_init_std_and_output_scale():
    model = _model(init_std=0.2, output_weights_scale=0.01)
    assert model.policy.log_std.exp().tolist() == pytest.approx([0.2, 0.2])
    assert model.policy.action_net.weight.abs().max().item() <= 0.01 * np.sqrt(6 / (64 + 2)) + 1e-7
    assert th.all(model.policy.action_net.bias == 0)


def test_ortho_init_never_touches_the_transformer():
    paper_init = _model(seed=3)
    ortho = _model(seed=3, ortho_init=True)
    for key, value in _transformer_state(paper_init.policy).items():
        th.testing.assert_close(value, _transformer_state(ortho.policy)[key], msg=key)
    assert not th.allclose(paper_init.policy.action_net.weight, ortho.policy.action_net.weight)


@pytest.mark.parametrize("value_function", ["current_token", "shared", "separate"])
def test_value_function_options(value_function):
    model = _model(value_function=value_function)
    policy = model.policy
    if value_function == "shared":
        assert policy.vf_features_extractor is policy.pi_features_extractor
    elif value_function == "separate":
        assert isinstance(policy.vf_features_extractor, TrMRLExtractor)
        assert policy.vf_features_extractor is not policy.pi_features_extractor
    else:
        assert isinstance(policy.vf_features_extractor, CurrentTokenExtractor)
    optimised = {id(p) for group in policy.optimizer.param_groups for p in group["params"]}
    assert optimised == {id(p) for p in policy.parameters()}
    model.learn(64)


def test_pad_invariance_of_action_and_value():
    model = _model()
    obs = model.env.reset()
    noisy = {key: value.copy() for key, value in obs.items()}
    noisy[TRANSITIONS_KEY][noisy[MASK_KEY] == 0] = 50.0
    action_clean, _ = model.predict(obs, deterministic=True)
    action_noisy, _ = model.predict(noisy, deterministic=True)
    np.testing.assert_allclose(action_clean, action_noisy, atol=1e-6)
    values = [model.policy.predict_values(model.policy.obs_to_tensor(w)[0]) for w in (obs, noisy)]
    th.testing.assert_close(values[0], values[1])


def test_seeded_determinism():
    first = _model(seed=7).learn(64)  # built and trained one after the other: both draw from the seeded global RNG
    second = _model(seed=7).learn(64)
    for (key, a), b in zip(first.policy.state_dict().items(), second.policy.state_dict().values(), strict=True):
        th.testing.assert_close(a, b, msg=key)


def test_predict_single_and_batch():
    model = _model()
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=0)
    action, state = model.predict(obs, deterministic=True)
    assert action.shape == (2,) and state is None
    batch = {key: np.stack([value, value, value]) for key, value in obs.items()}
    actions, _ = model.predict(batch, deterministic=True)
    assert actions.shape == (3, 2)
    np.testing.assert_allclose(actions[0], action, atol=1e-6)
    mean, std = evaluate_policy(model, model.get_env(), n_eval_episodes=2)
    assert np.isfinite(mean) and np.isfinite(std)


def test_save_load_identical_predict_in_fresh_process(tmp_path):
    model = _model(value_function="separate", init_std=0.5)
    model.learn(64)
    path = tmp_path / "model.zip"
    model.save(path)
    obs, _ = gym.make(ENV_ID).reset(seed=1)
    np.savez(tmp_path / "obs.npz", **obs)
    expected, _ = model.predict(obs, deterministic=True)
    script = (
        "import sys, numpy as np\n"
        "from stable_baselines3 import PPO\n"
        f"model = PPO.load({str(path)!r})\n"  # no `import sb3_trmrl`: unpickling the policy class imports it
        f"obs = dict(np.load({str(tmp_path / 'obs.npz')!r}))\n"
        "np.save(sys.argv[1], model.predict(obs, deterministic=True)[0])\n"
        "print(type(model.policy).__name__, model.policy.value_function, model.policy.init_std)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script, str(tmp_path / "action.npy")], capture_output=True, text=True, check=True
    )
    assert out.stdout.split() == ["TrMRLPolicy", "separate", "0.5"]
    np.testing.assert_array_equal(np.load(tmp_path / "action.npy"), expected)


def test_policy_only_save_load(tmp_path):
    model = _model(value_function="shared", layer_norm="pre", tfixup=False)
    model.policy.save(tmp_path / "policy.pth")
    loaded = TrMRLPolicy.load(tmp_path / "policy.pth")
    assert loaded.value_function == "shared" and loaded.transformer_kwargs == model.policy.transformer_kwargs
    obs = model.env.reset()
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])


def test_vec_normalize_transitions_only(tmp_path):
    venv = VecNormalize(make_vec_env(ENV_ID, n_envs=2, seed=0), norm_obs_keys=[TRANSITIONS_KEY])
    model = PPO("TrMRLPolicy", venv, seed=0, policy_kwargs=SMALL, **TINY_PPO)
    model.learn(64)
    obs = venv.reset()
    assert set(np.unique(obs[MASK_KEY])) <= {0.0, 1.0}  # the mask is never normalised
    venv.save(tmp_path / "vecnormalize.pkl")
    loaded = VecNormalize.load(tmp_path / "vecnormalize.pkl", make_vec_env(ENV_ID, n_envs=2))
    np.testing.assert_array_equal(loaded.obs_rms[TRANSITIONS_KEY].mean, venv.obs_rms[TRANSITIONS_KEY].mean)


@pytest.mark.parametrize("env_id", ["Pendulum-v1", "CartPole-v1"])
def test_incompatible_observation_space(env_id):
    with pytest.raises(
        TypeError, match=r"TrMRL expects a Dict observation space .*TrMRL-HalfCheetahVel-v0.*TransitionWindowWrapper"
    ):
        PPO("TrMRLPolicy", env_id)


def test_bad_policy_kwargs():
    with pytest.raises(ValueError, match="Unknown preset 'huge'"):
        _model(preset="huge")
    with pytest.raises(ValueError, match="Unknown value_function 'both'"):
        _model(value_function="both")
    with pytest.raises(ValueError, match=r"'log_std_init'.*init_std"):
        _model(log_std_init=0.0)
    with pytest.raises(ValueError, match="init_std must be a finite number > 0, got 0"):
        _model(init_std=0)
    with pytest.raises(ValueError, match="value_lr_scale must be a finite number > 0, got inf"):
        _model(value_lr_scale=float("inf"))
    with pytest.raises(ValueError, match="output_weights_scale must be a finite number > 0, got -1"):
        _model(output_weights_scale=-1)
    with pytest.raises(ValueError, match=r"tfixup must be True \(T-Fixup, the paper\) or False"):
        _model(tfixup="False")
    with pytest.raises(ValueError, match=r"net_arch must list layer sizes \(ints >= 1\), got \[-1\]"):
        _model(net_arch=[-1])
    with pytest.raises(TypeError, match=r"activation_fn must be a torch\.nn\.Module class such as nn\.Tanh, got 'tanh'"):
        _model(activation_fn="tanh")


@pytest.mark.gpu
@pytest.mark.skipif(not th.cuda.is_available(), reason="needs CUDA")
def test_cuda_matches_cpu():
    cpu = _model()
    cuda = PPO("TrMRLPolicy", ENV_ID, seed=0, device="cuda", policy_kwargs=SMALL, **TINY_PPO)
    cuda.policy.load_state_dict(cpu.policy.state_dict())
    obs = cpu.env.reset()
    np.testing.assert_allclose(cpu.predict(obs, deterministic=True)[0], cuda.predict(obs, deterministic=True)[0], atol=1e-5)
    cuda.learn(64)


def test_effective_policy_kwargs_tell_architectures_apart():
    base = effective_policy_kwargs({"preset": "cpu"})
    assert base == effective_policy_kwargs({"preset": "cpu", "n_heads": 8, "tfixup": True, "layer_norm": None})
    assert base == effective_policy_kwargs({"preset": "paper_mujoco", **PRESETS["cpu"]})
    assert {**base, "n_layers": 4, "value_function": "shared"} == effective_policy_kwargs(
        {"preset": "cpu", "n_layers": 4, "value_function": "shared"}
    )
    for change in ({"n_heads": 4}, {"tfixup": False}, {"layer_norm": "pre"}, {"init_std": 0.5}, {"value_lr_scale": 2}):
        assert effective_policy_kwargs({"preset": "cpu", **change}) != base, change
