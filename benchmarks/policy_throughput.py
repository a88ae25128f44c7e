"""Training throughput on TrMRL-HalfCheetahVel-v0: TrMRL vs PPO MlpPolicy vs sb3-contrib RecurrentPPO, side by side.

Every method runs stock PPO (RecurrentPPO for the LSTM) with identical settings in one process, one after the
other, and reports env steps/s over whole PPO iterations (rollout + train). For TrMRL it also times the
train phase against the bare transformer forward+backward on the same minibatches, and the latency of one
policy step for one env.

Usage: python benchmarks/policy_throughput.py [--iterations 2] [--output benchmarks/results/throughput/policy.json]
       [--device cuda]   (the policies on a GPU, envs on the CPU: ``benchmarks/device_check.sh``)
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from typing import Any

import gymnasium as gym
import torch as th
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from torch.profiler import ProfilerActivity, profile

import sb3_trmrl
from sb3_trmrl import CurrentTokenWrapper

ENV_ID = "TrMRL-HalfCheetahVel-v0"
#: identical PPO settings for every method (2048 env steps per iteration)
SETTINGS: dict[str, Any] = {"n_steps": 256, "batch_size": 256, "n_epochs": 10, "learning_rate": 3e-5, "gamma": 0.9}
N_ENVS = 8
#: RecurrentPPO at settings that suit it: one minibatch per epoch (its per-minibatch cost is a Python loop over time)
RECURRENT_FAVOURABLE: dict[str, Any] = {**SETTINGS, "batch_size": 2048}


class PhaseTimer(BaseCallback):
    """Wall time of each rollout phase and each train phase (the time between a rollout's end and the next start)."""

    def __init__(self) -> None:
        super().__init__()
        self.rollout: list[float] = []
        self.train: list[float] = []
        self._mark = 0.0

    def _on_rollout_start(self) -> None:
        now = time.perf_counter()
        if self.rollout:
            self.train.append(now - self._mark)
        self._mark = now

    def _on_rollout_end(self) -> None:
        now = time.perf_counter()
        self.rollout.append(now - self._mark)
        self._mark = now

    def _on_training_end(self) -> None:
        self.train.append(time.perf_counter() - self._mark)

    def _on_step(self) -> bool:
        return True


def _sync(device: th.device) -> None:
    """Wait for the device's queued work, so that a wall-clock reading covers it (a no-op on the CPU)."""
    if device.type == "cuda":
        th.cuda.synchronize(device)


def _make(method: str, device: str) -> OnPolicyAlgorithm:
    if method.startswith("trmrl"):
        preset = "paper_mujoco" if method == "trmrl" else "cpu"
        env = make_vec_env(ENV_ID, n_envs=N_ENVS, seed=0)
        return PPO("TrMRLPolicy", env, seed=0, device=device, policy_kwargs={"preset": preset}, **SETTINGS)
    if method == "ppo_mlp":
        env = make_vec_env(
            ENV_ID, n_envs=N_ENVS, seed=0, wrapper_class=CurrentTokenWrapper, wrapper_kwargs={"state_only": True}
        )
        return PPO("MlpPolicy", env, seed=0, device=device, **SETTINGS)
    env = make_vec_env(
        ENV_ID, n_envs=N_ENVS, seed=0, env_kwargs={"n_transitions": 1, "memory": "trial"}, wrapper_class=CurrentTokenWrapper
    )
    settings = RECURRENT_FAVOURABLE if method == "recurrent_ppo_favourable" else SETTINGS
    return RecurrentPPO("MlpLstmPolicy", env, seed=0, device=device, policy_kwargs={"lstm_hidden_size": 256}, **settings)


def measure(method: str, iterations: int, device: str = "cpu") -> tuple[dict[str, Any], OnPolicyAlgorithm]:
    """Train ``iterations + 1`` PPO iterations on ``device`` and time the last ``iterations`` (the first warms up)."""
    model = _make(method, device)
    steps_per_iteration = model.n_steps * model.n_envs
    timer = PhaseTimer()
    model.learn((iterations + 1) * steps_per_iteration, callback=timer)
    rollout, train = sum(timer.rollout[1:]), sum(timer.train[1:])
    result = {
        "steps_per_s": iterations * steps_per_iteration / (rollout + train),
        "rollout_steps_per_s": iterations * steps_per_iteration / rollout,
        "train_s_per_iteration": train / iterations,
        "settings": {k: v for k, v in model.__dict__.items() if k in ("n_steps", "batch_size", "n_epochs", "n_envs")},
        "policy_parameters": sum(p.numel() for p in model.policy.parameters()),
        "device": str(model.device),
    }
    print(method, json.dumps(result), flush=True)
    return result, model


def bare_transformer_seconds(model: PPO) -> float:
    """Forward+backward of the transformer alone over one iteration's minibatches (same buffer, same n_epochs)."""
    extractor = model.policy.features_extractor
    model.policy.set_training_mode(True)
    _sync(model.device)
    start = time.perf_counter()
    for _ in range(model.n_epochs):
        for data in model.rollout_buffer.get(model.batch_size):
            extractor.zero_grad(set_to_none=True)
            extractor(data.observations).sum().backward()
    _sync(model.device)
    return time.perf_counter() - start


def policy_step_latency(model: PPO, n: int = 2000) -> dict[str, Any]:
    """One policy step (SB3's rollout forward under no_grad) and one ``predict`` for one env, at 1 thread."""
    threads = th.get_num_threads()
    th.set_num_threads(1)
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=0)
    obs_tensor, _ = model.policy.obs_to_tensor(obs)
    model.policy.set_training_mode(False)

    def timed(fn: Any) -> float:
        for _ in range(100):
            fn()
        _sync(model.device)
        start = time.perf_counter()
        for _ in range(n):
            fn()
        _sync(model.device)
        return (time.perf_counter() - start) / n * 1e3

    with th.no_grad():
        forward_ms = timed(lambda: model.policy(obs_tensor))
        with profile(activities=[ProfilerActivity.CPU]) as prof:
            model.policy(obs_tensor)
    predict_ms = timed(lambda: model.predict(obs, deterministic=False))
    th.set_num_threads(threads)
    events = prof.key_averages()
    return {
        "policy_forward_ms": forward_ms,
        "predict_ms": predict_ms,
        "aten_ops_per_step": int(sum(e.count for e in events if e.key.startswith("aten::"))),
        "threads": 1,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--iterations", type=int, default=2, help="timed PPO iterations per method (after one warm-up)")
    parser.add_argument("--output", default="benchmarks/results/throughput/policy.json")
    parser.add_argument(
        "--methods", nargs="+", default=["trmrl", "trmrl_cpu", "ppo_mlp", "recurrent_ppo", "recurrent_ppo_favourable"]
    )
    parser.add_argument("--device", default="cpu", help="torch device of the policies (the envs step on the CPU)")
    args = parser.parse_args()
    results: dict[str, Any] = {}
    extra: dict[str, Any] = {}
    for method in args.methods:
        results[method], model = measure(method, args.iterations, args.device)
        if method.startswith("trmrl"):
            assert isinstance(model, PPO)
            bare = bare_transformer_seconds(model)
            train = results[method]["train_s_per_iteration"]
            results[method].update(bare_transformer_fwd_bwd_s=bare, train_over_bare_transformer=train / bare)
            results[method].update(policy_step_latency(model))
    if "trmrl" in results and "recurrent_ppo" in results:
        extra["trmrl_over_recurrent_ppo_same_settings"] = (
            results["trmrl"]["steps_per_s"] / results["recurrent_ppo"]["steps_per_s"]
        )
    if "trmrl" in results and "ppo_mlp" in results:
        extra["trmrl_over_ppo_mlp"] = results["trmrl"]["steps_per_s"] / results["ppo_mlp"]["steps_per_s"]
    report = {
        "env_id": ENV_ID,
        "command": "python " + " ".join(sys.argv),
        "machine": f"{platform.machine()}, {th.get_num_threads()} torch threads, torch {th.__version__}, "
        f"sb3_trmrl {sb3_trmrl.__version__}, python {platform.python_version()}, policies on "
        + (th.cuda.get_device_name(th.device(args.device)) if th.device(args.device).type == "cuda" else "the CPU"),
        "settings": {
            "n_envs": N_ENVS,
            **SETTINGS,
            "recurrent_favourable": RECURRENT_FAVOURABLE,
            "timed_iterations": args.iterations,
        },
        "results": results,
        **extra,
    }
    print(json.dumps(report, indent=2))
    with open(args.output, "w") as file:
        json.dump(report, file, indent=2)


if __name__ == "__main__":
    main()
