"""
Trained agents in the RL Zoo's layout (``rl-trained-agents``): a finished run exported as one, and one loaded, model
and env, ready to run.

An agent folder ``<folder>/<algo>/<env_id>_<exp_id>/`` holds

- ``<env_id>.zip``: the model, its optimiser state emptied (evaluation does not need it; ``PPO.load`` still works);
- ``<env_id>/config.yml``, ``<env_id>/args.yml`` and ``<env_id>/vecnormalize.pkl`` (where the run normalises): what
  ``python -m rl_zoo3.enjoy --algo ppo --env <env_id> --folder <folder> --gym-packages sb3_trmrl`` reads;
- ``config.yml``: the run's own record (``sb3-trmrl train``'s), so that ``sb3-trmrl evaluate``, ``video`` and
  :func:`load_agent` meta-test it as it was trained;
- ``meta_test.json``: its meta-test, as ``sb3-trmrl evaluate`` writes it.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from sb3_trmrl.run_folders import CONFIG_FILE, MODEL_FILE, NORMALIZATION_FILE
from sb3_trmrl.training import Run

__all__ = ["AGENTS_FOLDER", "agent_folder", "export_agent", "load_agent"]

#: where a clone of the repository keeps its shipped agents
AGENTS_FOLDER = Path(__file__).resolve().parent.parent / "trained_agents"


def agent_folder(env_id: str, folder: str | os.PathLike = AGENTS_FOLDER, algo: str = "ppo", exp_id: int = 1) -> Path:
    """
    The folder of an agent: ``<folder>/<algo>/<env_id>_<exp_id>``, the RL Zoo's.

    >>> agent_folder("TrMRL-PointGoal-v0", "trained_agents").as_posix()
    'trained_agents/ppo/TrMRL-PointGoal-v0_1'

    :param env_id: the env id
    :param folder: the agents' root
    :param algo: the zoo's algo key
    :param exp_id: the experiment number
    """
    return Path(folder) / algo / f"{env_id}_{exp_id}"


def export_agent(
    run_folder: str | os.PathLike, folder: str | os.PathLike = AGENTS_FOLDER, exp_id: int = 1, model: str = MODEL_FILE
) -> Path:
    """
    A finished run as an agent folder (see the module's description), replacing any agent of the same id.

    :param run_folder: a run folder that ``sb3-trmrl train`` (or ``benchmarks/learning.py``) wrote
    :param folder: the agents' root
    :param exp_id: the experiment number
    :param model: the model file of the run to export
    :return: the agent folder
    :raises ValueError: when the run has no such model
    """
    run = Run.from_folder(run_folder)
    source = run.folder / model
    if not source.is_file():
        raise ValueError(f"No model {model!r} in {run.folder}: a finished run has {MODEL_FILE}")
    target = agent_folder(run.env_id, folder, run.algo, exp_id)
    zoo = target / run.env_id
    zoo.mkdir(parents=True, exist_ok=True)
    loaded = run.load_model(source, device="cpu")
    loaded.policy.optimizer.state.clear()  # Adam's moments: twice the policy's size, needed only to train on
    loaded.save(target / f"{run.env_id}.zip")
    shutil.copyfile(run.folder / CONFIG_FILE, target / CONFIG_FILE)
    (zoo / CONFIG_FILE).write_text(yaml.dump(dict(run.hyperparams)))
    # a run's env_kwargs are a dict (train refuses anything else): the zoo's args.yml says null for none
    args = {"algo": run.algo, "env": run.env_id, "env_kwargs": run.hyperparams.get("env_kwargs") or None, "seed": run.seed}
    (zoo / "args.yml").write_text(yaml.dump(args))
    stats = run.normalization(source)
    if stats is not None:
        shutil.copyfile(stats, zoo / NORMALIZATION_FILE)
    return target


def load_agent(
    env_id: str,
    folder: str | os.PathLike = AGENTS_FOLDER,
    n_episodes: int = 2,
    split: str = "test",
    algo: str = "ppo",
    exp_id: int = 1,
    device: str = "auto",
) -> tuple[BaseAlgorithm, VecEnv]:
    """
    A shipped agent and its env, ready to run: one held-out task, one trial of ``n_episodes``, under the run's env
    kwargs and frozen normalisation stats.

    .. code-block:: python

        model, env = sb3_trmrl.agents.load_agent("TrMRL-HalfCheetahVel-v0")
        obs = env.reset()
        for _ in range(400):
            action, _ = model.predict(obs, deterministic=True)
            obs, rewards, dones, infos = env.step(action)

    :param env_id: the agent's env id
    :param folder: the agents' root (default: the clone's ``trained_agents/``)
    :param n_episodes: episodes of the trial
    :param split: ``"test"`` (held-out tasks) or ``"train"``
    :param algo: the zoo's algo key
    :param exp_id: the experiment number
    :param device: torch device
    :return: the model and a one-env VecEnv
    :raises FileNotFoundError: naming the folder searched and the agents it holds
    """
    from sb3_trmrl.evaluation import envs_for_model, tasks_vec_env

    path = agent_folder(env_id, folder, algo, exp_id) / f"{env_id}.zip"
    if not path.is_file():
        shipped = sorted(p.name for p in (Path(folder) / algo).glob("*_*") if p.is_dir())
        raise FileNotFoundError(f"No agent {path}; {Path(folder) / algo} holds {shipped or 'none'}")
    run = Run.of_model(path)
    if run is None:
        raise FileNotFoundError(f"{path.parent} has no {CONFIG_FILE}: not an agent folder that export_agent wrote")
    model = run.load_model(path, device)
    spec = run.meta_test_spec(path, env_id=env_id, n_tasks=1, n_episodes=n_episodes, split=split)
    return model, envs_for_model(model, tasks_vec_env(spec), spec.normalization, f"agent {path}", "Run")
