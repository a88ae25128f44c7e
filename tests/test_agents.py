"""The shipped agents (trained_agents/): they load where a user looks, and still score what they recorded."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sb3_trmrl.agents import AGENTS_FOLDER, agent_folder, export_agent, load_agent

AGENTS = sorted(path for path in (AGENTS_FOLDER / "ppo").glob("*_1") if path.is_dir())
#: a fresh meta-test's per-task return may differ from the recorded one by this much (relative, absolute): float
#: rounding differs across CPUs and MuJoCo's dynamics amplify it; a change to the envs, the window or the policy's
#: forward moves returns by far more
TOLERANCE = (0.02, 1.0)
#: the share of tasks whose return may fall outside :data:`TOLERANCE` (the mean over tasks may not): a MetaWorld
#: episode that rounding tips from success to failure moves its return by up to ~10 % (ML1-Reach-Fresh, 2 threads)
OUTLIERS = 0.2


def _env_id(folder: Path) -> str:
    return folder.name.rpartition("_")[0]


def _meta_test(folder: Path, tmp_path: Path, n_episodes: int) -> dict:
    """``sb3-trmrl evaluate`` of the agent in a fresh process, as a user runs it."""
    output = tmp_path / "meta_test.json"
    command = [sys.executable, "-m", "sb3_trmrl", "evaluate", str(folder / f"{_env_id(folder)}.zip"), _env_id(folder)]
    command += ["--n-episodes", str(n_episodes), "--output", str(output), "--device", "cpu"]
    # one torch thread, as the agents were meta-tested: the thread count changes float rounding
    environment = {**os.environ, "OMP_NUM_THREADS": "1"}
    subprocess.run(command, check=True, capture_output=True, text=True, timeout=900, env=environment)
    return json.loads(output.read_text())


def _check_returns(fresh: dict, recorded: dict, n_episodes: int) -> None:
    assert fresh["n_tasks"] == recorded["n_tasks"] and fresh["seed"] == recorded["seed"] == 0
    relative, absolute = TOLERANCE
    ours, theirs = [], []
    for task, recorded_task in zip(fresh["per_task"], recorded["per_task"], strict=True):
        assert task["task"] == recorded_task["task"]
        ours.append(task["returns"])
        theirs.append(recorded_task["returns"][:n_episodes])
    fresh_returns, recorded_returns = np.array(ours), np.array(theirs)  # (n_tasks, n_episodes)
    within = np.isclose(fresh_returns, recorded_returns, rtol=relative, atol=absolute).all(axis=1)
    assert within.mean() >= 1 - OUTLIERS, (np.flatnonzero(~within), fresh_returns[~within], recorded_returns[~within])
    np.testing.assert_allclose(fresh_returns.mean(axis=0), recorded_returns.mean(axis=0), rtol=relative, atol=absolute)


def test_agents_are_shipped_small():
    assert "TrMRL-PointGoal-v0" in [_env_id(folder) for folder in AGENTS]
    size = sum(path.stat().st_size for folder in AGENTS for path in folder.rglob("*") if path.is_file())
    assert size <= 30e6, size
    for folder in AGENTS:
        env_id = _env_id(folder)
        for name in (f"{env_id}.zip", "config.yml", "meta_test.json", f"{env_id}/config.yml", f"{env_id}/args.yml"):
            assert (folder / name).is_file(), (folder, name)


@pytest.mark.parametrize("folder", AGENTS, ids=_env_id)
def test_an_agent_scores_its_recorded_first_episodes(folder, tmp_path):
    """Episode 1 of each of the 20 held-out tasks, meta-tested afresh: the recorded per-task returns."""
    if "PointGoal" not in folder.name:
        pytest.importorskip("mujoco")
    recorded = json.loads((folder / "meta_test.json").read_text())
    _check_returns(_meta_test(folder, tmp_path, 1), recorded, 1)


@pytest.mark.slow
@pytest.mark.parametrize("folder", AGENTS, ids=_env_id)
def test_an_agent_scores_its_recorded_meta_test(folder, tmp_path):
    """The whole recorded meta-test (20 tasks x 6 episodes) of each agent."""
    recorded = json.loads((folder / "meta_test.json").read_text())
    fresh = _meta_test(folder, tmp_path, recorded["n_episodes"])
    _check_returns(fresh, recorded, recorded["n_episodes"])


def test_the_rl_zoo_plays_an_agent():
    """The RL Zoo's own player, on the shipped PointGoal agent."""
    pytest.importorskip("rl_zoo3")
    command = [sys.executable, "-m", "rl_zoo3.enjoy", "--algo", "ppo", "--env", "TrMRL-PointGoal-v0", "--folder"]
    command += [str(AGENTS_FOLDER), "--gym-packages", "sb3_trmrl", "--no-render", "-n", "100"]
    out = subprocess.run(command, check=True, capture_output=True, text=True, timeout=300).stdout
    assert "Episode Reward:" in out and "Mean reward:" in out


def test_load_agent_returns_a_model_and_its_env():
    model, env = load_agent("TrMRL-PointGoal-v0")
    obs = env.reset()
    total = 0.0
    for _ in range(40):  # one trial: 2 episodes of 20 steps
        action, _ = model.predict(obs, deterministic=True)
        obs, rewards, _, _ = env.step(action)
        total += float(rewards[0])
    assert total < 0  # the goal's negative distance, summed
    with pytest.raises(FileNotFoundError, match=r"No agent .*TrMRL-AntDir-v0_7.*holds \['TrMRL-"):
        load_agent("TrMRL-AntDir-v0", exp_id=7)


def test_an_exported_run_keeps_its_normalisation_and_loads(tmp_path):
    """A run that normalises: export_agent puts its stats where the zoo and sb3-trmrl evaluate look."""
    from sb3_trmrl.training import train

    normalize = "dict(norm_obs=True, norm_reward=True, norm_obs_keys=['transitions'])"
    overrides = {"n_envs": 2, "n_steps": 160, "batch_size": 80, "n_epochs": 1, "normalize": normalize}
    _, run = train("TrMRL-PointGoal-v0", n_timesteps=640, log_folder=tmp_path / "logs", progress_bar=False, verbose=0,
                   overrides=overrides)  # fmt: skip
    target = export_agent(run.folder, tmp_path / "agents")
    assert target == agent_folder("TrMRL-PointGoal-v0", tmp_path / "agents")
    assert (target / "TrMRL-PointGoal-v0" / "vecnormalize.pkl").is_file()
    model, env = load_agent("TrMRL-PointGoal-v0", tmp_path / "agents")
    assert type(env).__name__ == "VecNormalize" and not env.training
    assert not model.policy.optimizer.state, "the optimiser's moments are not shipped"


def test_sb3_trmrl_video_films_an_agent(tmp_path, capsys):
    """``sb3-trmrl video`` on a shipped zip (PointGoal renders with numpy: no OpenGL needed)."""
    from sb3_trmrl.cli import main

    folder = agent_folder("TrMRL-PointGoal-v0")
    output = tmp_path / "trial.gif"
    main(["video", str(folder / "TrMRL-PointGoal-v0.zip"), "TrMRL-PointGoal-v0", "--task", "3", "--output", str(output)])
    out = capsys.readouterr().out
    assert output.stat().st_size > 1000 and out.startswith("Task {'goal_angle'")
    filmed = json.loads(out.split("episode returns ")[1].splitlines()[0])
    recorded = json.loads((folder / "meta_test.json").read_text())["per_task"][3]["returns"][:2]
    assert np.allclose(filmed, recorded, rtol=TOLERANCE[0], atol=TOLERANCE[1]), "the filmed trial is the meta-test's"
