"""Runs from zoo configs: the CLI's train / evaluate / plot, checkpoints with VecNormalize stats, resume."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import gymnasium
import pytest
import torch as th
import yaml
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_trmrl import TRANSITIONS_KEY
from sb3_trmrl.arguments import duration
from sb3_trmrl.cli import main
from sb3_trmrl.training import CONFIG_DIR, CheckpointAfterUpdateCallback, Run, load_hyperparams, train

ENV_ID = "TrMRL-PointGoal-v0"
TINY = {
    "n_envs": 2,
    "n_steps": 40,
    "batch_size": 40,
    "n_epochs": 1,
    "policy_kwargs": "dict(preset='cpu', n_layers=1, d_model=16, n_heads=2)",
}


def _cli_params(overrides: dict) -> list[str]:
    """Config overrides as the CLI's ``--params key:value`` items (strings quoted as Python literals)."""
    return [f"{key}:{value!r}" if isinstance(value, str) else f"{key}:{value}" for key, value in overrides.items()]


def test_every_registered_id_has_zoo_entries():
    import sb3_trmrl

    for name in ("ppo.yml", "ppo_paper.yml"):
        with open(CONFIG_DIR / name) as file:
            configs = yaml.safe_load(file)
        expected = set(sb3_trmrl.ENV_IDS) - ({"TrMRL-PointGoal-v0"} if name == "ppo_paper.yml" else set())
        assert expected <= set(configs), name
        for entry in configs.values():
            assert entry["policy"] == "TrMRLPolicy"


def test_fresh_reach_entry_is_the_metaworld_entry_at_its_measured_budget():
    """The fresh-goal Reach id's deviations live in its registration, so its entry is Reach's at 2 M steps."""
    fresh = load_hyperparams(CONFIG_DIR / "ppo.yml", "TrMRL-ML1-Reach-Fresh-v0")
    base = load_hyperparams(CONFIG_DIR / "ppo.yml", "TrMRL-ML1-Reach-v0")
    assert fresh.pop("n_timesteps") == 2e6  # the budget it was measured at
    del base["n_timesteps"]
    assert fresh == base and "env_kwargs" not in fresh


@pytest.mark.parametrize("name", ["ppo_lstm.yml", "ppo_mlp.yml", "ppo_oracle.yml"])
def test_baseline_configs_cover_every_id_with_ppo_settings(name):
    """
    A baseline is only comparable when it trains with the same PPO settings, budget and env as TrMRL; RL²'s
    differences are the ones its file's header gives (one token with memory across the trial, the whole
    rollout as one minibatch, 8 envs on HalfCheetahVel).
    """
    import sb3_trmrl

    shared = (
        "n_envs",
        "n_timesteps",
        "n_steps",
        "batch_size",
        "n_epochs",
        "learning_rate",
        "gamma",
        "gae_lambda",
        "clip_range",
        "env_kwargs",
        "monitor_kwargs",
    )
    for env_id in sb3_trmrl.ENV_IDS:
        ours, theirs = load_hyperparams(CONFIG_DIR / "ppo.yml", env_id), load_hyperparams(CONFIG_DIR / name, env_id)
        if name == "ppo_lstm.yml":
            assert theirs.pop("batch_size") == theirs["n_steps"] * theirs["n_envs"]
            assert theirs.pop("env_kwargs") == {**(ours.pop("env_kwargs", None) or {}), "n_transitions": 1, "memory": "trial"}
            ours.pop("batch_size")
            if env_id == "TrMRL-HalfCheetahVel-v0":
                assert theirs.pop("n_envs") == 8 and ours.pop("n_envs") == 20
        for key in shared:
            assert theirs.get(key) == ours.get(key), (name, env_id, key)


def test_eval_env_kwargs_leave_the_trial_settings_to_the_evaluation(tmp_path):
    """A run trained with one episode per trial is still meta-tested over the protocol's episodes."""
    kwargs = {"train_goals": "fresh", "episodes_per_trial": 1, "n_transitions": 20, "split": "train", "task_index": 2}
    run = Run("TrMRL-ML1-Reach-v0", "trmrl", "ppo", {"env_kwargs": kwargs}, 0, tmp_path)
    assert run.eval_env_kwargs() == {"train_goals": "fresh", "n_transitions": 20}


@pytest.mark.metaworld
def test_fresh_reach_id_trains_and_evaluates(tmp_path):
    env_id = "TrMRL-ML1-Reach-Fresh-v0"
    model, run = train(
        env_id,
        n_timesteps=200,
        log_folder=tmp_path,
        progress_bar=False,
        overrides={"n_envs": 1, "n_steps": 100, "batch_size": 50, "n_epochs": 1},
    )
    assert model.observation_space[TRANSITIONS_KEY].shape[0] == 20
    assert run.eval_env_kwargs() == {}  # the id carries its kwargs: nothing to repeat for evaluation
    out = tmp_path / "e.json"
    main(["evaluate", str(run.folder / "model.zip"), env_id, "--n-tasks", "1", "--n-episodes", "2", "--output", str(out)])
    result = json.loads(out.read_text())
    assert result["env_kwargs"] is None and len(result["success_per_episode"]) == 2


def test_train_checkpoint_and_resume(tmp_path):
    overrides = {**TINY, "normalize": "dict(norm_obs_keys=['transitions'])"}
    _, run = train(
        ENV_ID, seed=3, n_timesteps=160, log_folder=tmp_path, save_freq=80, progress_bar=False, verbose=0, overrides=overrides
    )
    assert (run.folder / "checkpoints" / "rl_model_160_steps.zip").exists()
    assert (run.folder / "checkpoints" / "rl_model_vecnormalize_160_steps.pkl").exists()
    assert (run.folder / "vecnormalize.pkl").exists() and (run.folder / "progress.csv").exists()
    saved = yaml.safe_load(open(run.folder / "config.yml"))
    assert saved["hyperparams"]["n_steps"] == 40 and saved["seed"] == 3
    checkpoint_stats = VecNormalize.load(
        str(run.folder / "checkpoints" / "rl_model_vecnormalize_160_steps.pkl"), make_vec_env(ENV_ID)
    )
    # Resuming uses the saved config (the overrides are not repeated) and carries the checkpoint's weights and stats on.
    resumed, resumed_run = train(
        ENV_ID, seed=3, n_timesteps=320, log_folder=tmp_path, save_freq=80, resume=True, progress_bar=False, verbose=0
    )
    assert resumed_run.folder == run.folder and resumed.num_timesteps == 320
    assert resumed.n_steps == 40 and resumed.n_envs == 2
    stats = resumed.get_vec_normalize_env()
    assert stats.obs_rms[TRANSITIONS_KEY].count > checkpoint_stats.obs_rms[TRANSITIONS_KEY].count
    assert (run.folder / "progress_before_160.csv").exists()
    before = PPO.load(run.folder / "checkpoints" / "rl_model_160_steps.zip")
    # saved after the update on steps 81-160 (SB3's CheckpointCallback saves at step 160, before it: 1 update)
    assert before.num_timesteps == 160 and before._n_updates == 2


def test_time_limit_stops_after_a_checkpoint_and_resume_goes_on(tmp_path):
    kwargs = dict(n_timesteps=320, log_folder=tmp_path, save_freq=80, progress_bar=False, verbose=0)
    # a limit of 0 s stops after the first update (one rollout: 2 envs x 40 steps), checkpointed there with its
    # VecNormalize stats, the final model not written; the step after it (2 env steps) is thrown away
    overrides = {**TINY, "normalize": "dict(norm_obs_keys=['transitions'])"}
    model, run = train(ENV_ID, max_time_s=0, overrides=overrides, meta_eval_freq=40, meta_eval_tasks=1, **kwargs)
    assert model.num_timesteps == 82 and not (run.folder / "model.zip").exists()
    checkpoints = run.folder / "checkpoints"
    assert sorted(path.name for path in checkpoints.iterdir()) == [
        "rl_model_80_steps.zip",
        "rl_model_vecnormalize_80_steps.pkl",
    ]
    saved = PPO.load(checkpoints / "rl_model_80_steps.zip")
    assert saved.num_timesteps == 80 and saved._n_updates == model._n_updates == 1  # after the update, not before it
    for name, tensor in model.policy.state_dict().items():
        assert th.equal(saved.policy.state_dict()[name], tensor), name
    assert [json.loads(line)["timesteps"] for line in open(run.folder / "meta_eval.jsonl")] == [40, 80]
    resumed, _ = train(ENV_ID, resume=True, max_time_s=3600, meta_eval_freq=40, meta_eval_tasks=1, **kwargs)
    assert resumed.num_timesteps == 320 and PPO.load(run.folder / "model.zip").num_timesteps == 320
    assert [json.loads(line)["timesteps"] for line in open(run.folder / "meta_eval.jsonl")] == [40 * k for k in range(1, 9)]


def test_checkpoints_off_the_schedule(tmp_path):
    tiny = {"preset": "cpu", "n_layers": 1, "d_model": 16, "n_heads": 2}
    model = PPO("TrMRLPolicy", make_vec_env(ENV_ID, n_envs=2), n_steps=40, batch_size=40, n_epochs=1, policy_kwargs=tiny)
    # every 160 steps, a budget of 240: the end of training is checkpointed too, so a resume to more goes on from 240
    model.learn(240, callback=CheckpointAfterUpdateCallback(80, tmp_path / "a"))
    assert sorted(path.name for path in (tmp_path / "a").iterdir()) == ["rl_model_160_steps.zip", "rl_model_240_steps.zip"]
    # one callback over two learn calls: each trains one update before its time limit stops it (and throws away the
    # one step after it: 2 env steps)
    limited = CheckpointAfterUpdateCallback(1000, tmp_path / "b", max_time_s=0)
    model.learn(160, callback=limited, reset_num_timesteps=False)
    assert limited.stopped_at == 320 and model._n_updates == 4
    model.learn(160, callback=limited, reset_num_timesteps=False)
    assert limited.stopped_at == 402 and model._n_updates == 5
    assert sorted(path.name for path in (tmp_path / "b").iterdir()) == ["rl_model_320_steps.zip", "rl_model_402_steps.zip"]


def test_cli_max_time(tmp_path, capsys):
    assert [duration(text) for text in ("3600", "90m", "2.5h", "0s")] == [3600.0, 5400.0, 9000.0, 0.0]
    for bad in ("", "-5", "2d", "inf", "nanh"):
        with pytest.raises(argparse.ArgumentTypeError, match="not a duration"):
            duration(bad)
    with pytest.raises(SystemExit):
        main(["train", ENV_ID, "--max-time", "soon"])
    assert "argument --max-time: not a duration: 'soon'" in capsys.readouterr().err
    args = ["train", ENV_ID, "--timesteps", "320", "--save-freq", "80", "--log-folder", str(tmp_path), "--no-progress"]
    main([*args, "--max-time", "0", "--params", *_cli_params(TINY)])
    assert "max_time_s=0 reached: stopped at a checkpoint after 80 of 320 steps" in capsys.readouterr().out
    assert not (tmp_path / "trmrl" / f"{ENV_ID}_0" / "model.zip").exists()


@pytest.mark.parametrize("max_time_s", [-1.0, float("nan")])
def test_bad_time_limit(tmp_path, max_time_s):
    with pytest.raises(ValueError, match="max_time_s must be >= 0 seconds"):
        train(ENV_ID, n_timesteps=80, log_folder=tmp_path, progress_bar=False, verbose=0, max_time_s=max_time_s)
    assert not any(tmp_path.iterdir())  # nothing built or written
    with pytest.raises(ValueError, match="max_time_s must be >= 0 seconds, got -5"):
        CheckpointAfterUpdateCallback(40, tmp_path / "checkpoints", max_time_s=-5)
    with pytest.raises(ValueError, match="save_freq must be >= 1 call, got 0"):
        CheckpointAfterUpdateCallback(0, tmp_path / "checkpoints")


def test_a_callback_that_is_not_one_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(TypeError, match="callback must be a BaseCallback or a list of them, got <built-in function print>"):
        train(ENV_ID, n_timesteps=80, log_folder=tmp_path, progress_bar=False, verbose=0, callback=[print])
    assert not any(tmp_path.iterdir())


def test_resuming_twice_from_one_checkpoint_keeps_every_log_segment(tmp_path):
    train(ENV_ID, n_timesteps=160, log_folder=tmp_path, save_freq=80, progress_bar=False, verbose=0, overrides=TINY)
    _, run = train(ENV_ID, n_timesteps=320, log_folder=tmp_path, save_freq=80, resume=True, progress_bar=False, verbose=0)
    first_segment = (run.folder / "progress_before_160.csv").read_text()
    assert "160" in first_segment
    # a run cut before its next checkpoint: the 160-step checkpoint is the latest again, progress.csv holds 160-320
    for steps in (240, 320):
        (run.folder / "checkpoints" / f"rl_model_{steps}_steps.zip").unlink()
    cut_segment = (run.folder / "progress.csv").read_text()
    train(ENV_ID, n_timesteps=320, log_folder=tmp_path, save_freq=80, resume=True, progress_bar=False, verbose=0)
    assert (run.folder / "progress_before_160.csv").read_text() == first_segment
    assert (run.folder / "progress_before_160_2.csv").read_text() == cut_segment


def test_a_new_run_never_overwrites_a_trained_one(tmp_path):
    first = train(ENV_ID, n_timesteps=80, log_folder=tmp_path, progress_bar=False, verbose=0, overrides=TINY)[1]
    second = train(ENV_ID, n_timesteps=80, log_folder=tmp_path, progress_bar=False, verbose=0, overrides=TINY)[1]
    assert first.folder.name == f"{ENV_ID}_0" and second.folder.name == f"{ENV_ID}_0_2"
    assert (first.folder / "model.zip").exists() and (second.folder / "model.zip").exists()


def test_evaluate_best_model_uses_its_stats(tmp_path):
    overrides = {**TINY, "normalize": "dict(norm_obs_keys=['transitions'])"}
    _, run = train(
        ENV_ID,
        n_timesteps=160,
        log_folder=tmp_path,
        save_freq=80,
        progress_bar=False,
        verbose=0,
        overrides=overrides,
        meta_eval_freq=80,
    )
    best = run.folder / "best" / "best_model.zip"
    assert run.normalization(best) == str(run.folder / "best" / "best_model_vecnormalize.pkl")
    checkpoint = run.folder / "checkpoints" / "rl_model_80_steps.zip"
    assert run.normalization(checkpoint).endswith("rl_model_vecnormalize_80_steps.pkl")
    spec = run.meta_test_spec(checkpoint, n_tasks=3)
    assert (spec.env_id, dict(spec.env_kwargs), spec.normalization, spec.wrapper_class) == (
        run.env_id,
        run.eval_env_kwargs(),
        run.normalization(checkpoint),
        None,
    )
    assert (spec.n_tasks, spec.n_episodes, spec.deterministic) == (3, 6, True)  # the paper's protocol, n_tasks changed
    (run.folder / "best" / "best_model_vecnormalize.pkl").unlink()
    with pytest.raises(ValueError, match="normalises observations but"):
        run.normalization(best)
    with pytest.raises(ValueError, match="normalises observations but"):
        run.meta_test_spec(best)
    other = run.normalization(checkpoint)
    assert run.meta_test_spec(best, normalization=other).normalization == other  # given stats win
    # the CLI: a model whose own stats are gone evaluates with --vecnormalize, and fails without it
    evaluate = ["evaluate", str(best), ENV_ID, "--n-tasks", "1", "--n-episodes", "1", "--output", str(tmp_path / "e.json")]
    with pytest.raises(SystemExit, match=r"best_model_vecnormalize\.pkl is missing"):
        main(evaluate)
    main([*evaluate, "--vecnormalize", str(run.folder / "vecnormalize.pkl")])
    assert json.loads((tmp_path / "e.json").read_text())["n_tasks"] == 1


def test_train_can_meta_evaluate_on_the_train_split(tmp_path):
    """``--eval-split train`` picks ``best/`` on training-distribution tasks, leaving the held-out ones unseen."""
    params = _cli_params(TINY)
    main(
        ["train", ENV_ID, "--timesteps", "160", "--log-folder", str(tmp_path), "--no-progress", "--verbose", "0",
         "--eval-freq", "80", "--eval-tasks", "2", "--eval-episodes", "1", "--eval-split", "train", "--params", *params]
    )  # fmt: skip
    folder = tmp_path / "trmrl" / f"{ENV_ID}_0"
    logged = [json.loads(line) for line in (folder / "meta_eval.jsonl").read_text().splitlines()]
    assert len(logged) == 2 and {entry["split"] for entry in logged} == {"train"}
    columns = (folder / "progress.csv").read_text().splitlines()[0].split(",")
    assert "meta_train/return_ep1" in columns and not any(column.startswith("meta_test/") for column in columns)
    assert (folder / "best" / "best_model.zip").exists()


def test_fresh_run_drops_an_earlier_attempts_logs_and_best(tmp_path):
    """A run that saved no model leaves logs and a best/ behind; a fresh run in its folder must not report them."""
    folder = tmp_path / "trmrl" / f"{ENV_ID}_0"
    (folder / "best").mkdir(parents=True)
    stale_events = "events.out.tfevents.1797580188.vm.13206.5"  # TensorBoard's log of the attempt
    for stale in ("meta_eval.jsonl", "progress.csv", stale_events, "best/best_model.zip", "best/best_model_vecnormalize.pkl"):
        (folder / stale).write_text("stale")
    _, run = train(ENV_ID, n_timesteps=80, log_folder=tmp_path, progress_bar=False, verbose=0, overrides=TINY)
    assert run.folder == folder and (folder / "model.zip").exists()
    assert not (folder / stale_events).exists() and len(list(folder.glob("events.out.tfevents.*"))) == 1
    assert not (folder / "best").exists() and not (folder / "meta_eval.jsonl").exists()  # no meta-evaluation this time
    assert (folder / "progress.csv").read_text() != "stale"


def test_resume_without_checkpoint(tmp_path):
    with pytest.raises(ValueError, match="no run to resume"):
        train(ENV_ID, n_timesteps=80, log_folder=tmp_path, resume=True, progress_bar=False, verbose=0, overrides=TINY)


def test_env_kwargs_must_be_a_dict(tmp_path):
    overrides = {**TINY, "env_kwargs": "[('n_transitions', 3)]"}  # a string, as --params leaves what is not a dict
    with pytest.raises(ValueError, match=r"env_kwargs must be a dict, got \"\[\('n_transitions', 3\)\]\""):
        train(ENV_ID, n_timesteps=80, log_folder=tmp_path, progress_bar=False, verbose=0, overrides=overrides)
    overrides["env_kwargs"] = "dict(n_transitions=3)"  # a dict(...) call, as policy_kwargs takes it
    model, run = train(ENV_ID, n_timesteps=80, log_folder=tmp_path, progress_bar=False, verbose=0, overrides=overrides)
    assert run.hyperparams["env_kwargs"] == {"n_transitions": 3} and model.observation_space["mask"].shape == (3,)


def test_bad_env_id_and_method(tmp_path):
    with pytest.raises(ValueError, match="Unknown env id 'TrMRL-Nope-v0'"):
        train("TrMRL-Nope-v0", log_folder=tmp_path)
    with pytest.raises(ValueError, match="Unknown method 'magic'"):
        train(ENV_ID, method="magic", log_folder=tmp_path)
    assert load_hyperparams(CONFIG_DIR / "ppo.yml", ENV_ID)["policy"] == "TrMRLPolicy"


def test_dotted_policy_path_and_no_wrapper(tmp_path):
    from sb3_trmrl.policies import TrMRLPolicy
    from sb3_trmrl.training import Run

    run = Run(ENV_ID, "custom", "ppo", {**TINY, "policy": "sb3_trmrl.policies.TrMRLPolicy"}, 0, tmp_path)
    assert run.algo_kwargs()["policy"] is TrMRLPolicy  # the zoo's dotted syntax, which PPO itself rejects
    assert run.wrapper_class() is None  # no env_wrapper: the RL Zoo is not needed
    bad = Run(ENV_ID, "custom", "ppo", {**TINY, "policy": "sb3_trmrl.policies.NoSuchPolicy"}, 0, tmp_path)
    with pytest.raises(ValueError, match=r"'sb3_trmrl\.policies\.NoSuchPolicy'"):
        bad.algo_kwargs()


def test_cli_train_evaluate_plot(tmp_path, capsys):
    params = _cli_params(TINY)
    main(
        [
            "train",
            ENV_ID,
            "--timesteps",
            "160",
            "--log-folder",
            str(tmp_path),
            "--no-progress",
            "--verbose",
            "0",
            "--eval-freq",
            "80",
            "--params",
            *params,
        ]
    )
    folder = tmp_path / "trmrl" / f"{ENV_ID}_0"
    main(["evaluate", str(folder / "model.zip"), ENV_ID, "--n-tasks", "3", "--n-episodes", "2", "--features"])
    result = json.load(open(folder / "meta_test.json"))
    assert result["n_tasks"] == 3 and len(result["returns_per_episode"]) == 2
    assert result["deterministic"] is True and result["n_exploration_episodes"] == 0
    assert "episode" in capsys.readouterr().out
    # The paper's MetaWorld protocol as a preset, into its own file; a flag given beside it wins.
    model = str(folder / "model.zip")
    main(["evaluate", model, ENV_ID, "--protocol", "paper_metaworld", "--n-tasks", "2"])
    result = json.load(open(folder / "meta_test_paper_metaworld.json"))
    assert (result["n_tasks"], result["n_episodes"], result["n_exploration_episodes"]) == (2, 20, 10)
    assert result["deterministic"] is False
    assert json.load(open(folder / "meta_test.json"))["n_episodes"] == 2  # the paper test's file is left as it was
    mean = tmp_path / "mean.json"
    flags = ["--n-episodes", "3", "--n-exploration-episodes", "1", "--no-stochastic", "--output", str(mean)]
    main(["evaluate", model, ENV_ID, "--protocol", "paper_metaworld", "--n-tasks", "1", *flags])
    result = json.load(open(mean))
    assert (result["n_episodes"], result["n_exploration_episodes"], result["deterministic"]) == (3, 1, True)
    with pytest.raises(SystemExit, match=r"n_exploration_episodes must be an int in \[0, n_episodes=6\), got 10"):
        main(["evaluate", model, ENV_ID, "--protocol", "paper_metaworld", "--n-episodes", "6"])
    main(["plot", str(folder)])
    for name in ("learning_curve", "adaptation", "online_reward", "working_memory_pca"):
        assert (folder / "plots" / f"{name}.png").stat().st_size > 1000
    with pytest.raises(SystemExit, match=r"sb3-trmrl: error: No run folder at '.*model\.zip' \(plot takes the folder"):
        main(["plot", model])
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit, match="sb3-trmrl: error: Nothing to plot in"):
        main(["plot", str(tmp_path / "empty")])
    assert not any((tmp_path / "empty").iterdir())


def test_evaluating_on_another_env_never_replaces_the_runs_own_meta_test(tmp_path):
    _, run = _train_tiny(tmp_path, n_timesteps=80, overrides=TINY)
    spec = gymnasium.spec(ENV_ID)
    gymnasium.register("PointGoalCopy-v0", entry_point=spec.entry_point, kwargs=spec.kwargs)
    try:
        model = str(run.folder / "model.zip")
        with pytest.raises(SystemExit, match="trained on 'TrMRL-PointGoal-v0', not 'PointGoalCopy-v0': give --output"):
            main(["evaluate", model, "PointGoalCopy-v0", "--n-tasks", "1", "--n-episodes", "1"])
        assert not (run.folder / "meta_test.json").exists()
        with pytest.warns(UserWarning, match="was trained on 'TrMRL-PointGoal-v0'; it runs on 'PointGoalCopy-v0'"):
            main(
                [
                    "evaluate",
                    model,
                    "PointGoalCopy-v0",
                    "--n-tasks",
                    "1",
                    "--n-episodes",
                    "1",
                    "--output",
                    str(tmp_path / "c.json"),
                ]
            )
        assert json.loads((tmp_path / "c.json").read_text())["env_id"] == "PointGoalCopy-v0"
    finally:
        del gymnasium.registry["PointGoalCopy-v0"]


def test_python_m_entry_point():
    out = subprocess.run([sys.executable, "-m", "sb3_trmrl", "--help"], capture_output=True, text=True, check=True)
    assert "train" in out.stdout and "evaluate" in out.stdout


@pytest.mark.parametrize(
    ("method", "policy_kwargs"),
    [("mlp", "dict(net_arch=[16])"), ("oracle", "dict(net_arch=[16])"), ("rl2", "dict(lstm_hidden_size=8, net_arch=[8])")],
)
def test_baseline_methods_train_and_evaluate(tmp_path, method, policy_kwargs):
    overrides = {**TINY, "policy_kwargs": policy_kwargs}
    params = _cli_params(overrides)
    main(
        [
            "train",
            ENV_ID,
            "--method",
            method,
            "--timesteps",
            "80",
            "--log-folder",
            str(tmp_path),
            "--no-progress",
            "--verbose",
            "0",
            "--params",
            *params,
        ]
    )
    folder = tmp_path / method / f"{ENV_ID}_0"
    main(["evaluate", str(folder / "model.zip"), ENV_ID, "--n-tasks", "2", "--n-episodes", "2"])
    result = json.load(open(folder / "meta_test.json"))
    assert len(result["returns_per_episode"]) == 2
    # The video reads the run folder too (the observation wrapper; RL²'s LSTM state through the trial).
    main(["video", str(folder / "model.zip"), ENV_ID, "--n-episodes", "2", "--output", str(tmp_path / "trial.gif")])
    assert (tmp_path / "trial.gif").stat().st_size > 0


def _train_tiny(tmp_path, **kwargs):
    options = {"log_folder": tmp_path, "save_freq": 80, "progress_bar": False, "verbose": 0, **kwargs}
    return train(ENV_ID, **options)


def test_resume_keeps_the_runs_budget_and_appends_monitors(tmp_path):
    _, run = _train_tiny(tmp_path, n_timesteps=240, max_time_s=0, overrides=TINY)  # stopped at its first checkpoint
    monitor = sorted((run.folder / "monitor").glob("*.csv"))
    before = [path.read_text() for path in monitor]
    model, _ = _train_tiny(tmp_path, resume=True)  # no budget given: the run's own 240, not the yaml's 200k
    assert model.num_timesteps == 240
    assert yaml.safe_load((run.folder / "config.yml").read_text())["n_timesteps"] == 240
    after = [path.read_text() for path in sorted((run.folder / "monitor").glob("*.csv"))]
    assert all(new.startswith(old) and len(new) > len(old) for old, new in zip(before, after, strict=True))


@pytest.mark.parametrize(("name", "value"), [("n_timesteps", -5), ("n_timesteps", 0), ("save_freq", 0), ("save_freq", -1)])
def test_non_positive_budgets_are_refused(tmp_path, name, value):
    with pytest.raises(ValueError, match=rf"{name} must be a positive number of env steps, got {value}"):
        _train_tiny(tmp_path, **{"n_timesteps": 80, name: value})
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("seed", [-1, 1.5, True, 2**32])
def test_a_seed_numpy_refuses_is_refused_before_anything_is_written(tmp_path, seed):
    with pytest.raises(ValueError, match=rf"seed must be an int >= 0 \(and < 2\*\*32\), got {seed}"):
        _train_tiny(tmp_path, n_timesteps=80, seed=seed)
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"n_envs": 0}, "n_envs must be an int >= 1, got 0"),
        ({"n_steps": 0}, "n_steps must be an int >= 1, got 0"),
        ({"batch_size": 0}, "batch_size must be an int >= 1, got 0"),
        ({"n_timesteps": -5}, "n_timesteps must be a positive number of env steps, got -5"),
        ({"env_wrapper": "sb3_trmrl.wrappers.NoSuch"}, "env_wrapper 'sb3_trmrl.wrappers.NoSuch' cannot be imported"),
        ({"env_kwargs": {"radus": 2.0}}, "radus"),
        ({"policy_kwargs": "dict(preset='cpuu')"}, "Unknown preset 'cpuu'"),
        ({"policy_kwargs": "dict(preset='cpu', n_heads=5)"}, "n_heads"),
        ({"policy_kwargs": "dict(preset='cpu', tfixup='False')"}, "tfixup must be True"),
        ({"policy_kwargs": "dict(preset='cpu', output_weights_scale=-1)"}, "output_weights_scale must be a finite number > 0"),
        ({"learning_rate": -1.0}, "Invalid learning rate: -1.0"),
        (
            {"n_steps": 1, "n_envs": 1, "batch_size": 2},
            r"PPO refuses the config of 'TrMRL-PointGoal-v0': `n_steps \* n_envs` must be greater than 1",
        ),
    ],
)
def test_a_config_mistake_is_refused_before_anything_is_written(tmp_path, overrides, message):
    """A new run's config is checked whole (its algorithm built once, on envs without monitor files) first."""
    with pytest.raises((ValueError, TypeError), match=message):
        _train_tiny(tmp_path, n_timesteps=None, overrides={**TINY, **overrides})
    assert not any(tmp_path.iterdir())


def test_a_config_budget_of_zero_saves_no_untrained_model(tmp_path):
    with pytest.raises(ValueError, match="n_timesteps must be a positive number of env steps, got 0"):
        _train_tiny(tmp_path, overrides={**TINY, "n_timesteps": 0})  # the entry's budget, no n_timesteps argument
    assert not any(tmp_path.iterdir())


def test_the_config_check_leaves_the_run_unchanged(tmp_path, monkeypatch):
    """The throwaway model of the config check must not move a random stream: published runs stay reproducible."""
    checked, _ = _train_tiny(tmp_path / "checked", n_timesteps=160, overrides=TINY)
    monkeypatch.setattr("sb3_trmrl.training._check_config", lambda run: None)
    unchecked, _ = _train_tiny(tmp_path / "unchecked", n_timesteps=160, overrides=TINY)
    for (name, a), b in zip(checked.policy.state_dict().items(), unchecked.policy.state_dict().values(), strict=True):
        assert th.equal(a, b), name
    from sb3_trmrl.plots import read_progress

    for key in ("rollout/ep_rew_mean", "train/loss"):
        curves = [read_progress(tmp_path / run / "trmrl" / f"{ENV_ID}_0", key) for run in ("checked", "unchecked")]
        assert len(curves[0][0]) >= 1 and all((a == b).all() for a, b in zip(*curves, strict=True)), key


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"device": "gpu"}, "Unknown device 'gpu'; expected 'auto', 'cpu', 'cuda'"),
        ({"meta_eval_freq": -5}, r"meta_eval_freq must be an int >= 0 \(0: never\), got -5"),
        ({"meta_eval_freq": 80, "meta_eval_tasks": 0}, "meta_eval_tasks must be an int >= 1, got 0"),
    ],
)
def test_bad_train_arguments_are_refused_before_anything_is_written(tmp_path, kwargs, message):
    with pytest.raises(ValueError, match=message):
        _train_tiny(tmp_path, n_timesteps=80, overrides=TINY, **kwargs)
    assert not any(tmp_path.iterdir())


def test_the_cli_refuses_an_unknown_device_in_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["train", ENV_ID, "--device", "gpu", "--log-folder", str(tmp_path)])
    assert "argument --device: Unknown device 'gpu'" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_resume_skips_a_broken_checkpoint(tmp_path):
    _, run = _train_tiny(tmp_path, n_timesteps=160, overrides=TINY)
    newest = run.folder / "checkpoints" / "rl_model_160_steps.zip"
    newest.write_bytes(newest.read_bytes()[:1000])  # as a kill during an in-place save would leave it
    with pytest.warns(UserWarning, match=r"Skipping checkpoint .*rl_model_160_steps\.zip"):
        model, _ = _train_tiny(tmp_path, n_timesteps=240, resume=True)
    assert model.num_timesteps == 240


def test_resume_refuses_a_folder_in_use(tmp_path):
    from sb3_trmrl.run_folders import RunFolderLock

    _, run = _train_tiny(tmp_path, n_timesteps=80, max_time_s=0, overrides=TINY)
    with RunFolderLock(run.folder), pytest.raises(BlockingIOError, match="in use by a live process"):
        _train_tiny(tmp_path, resume=True)
    with RunFolderLock(run.folder):  # a new run while the first folder is live goes to _2
        _, second = _train_tiny(tmp_path, n_timesteps=80, overrides=TINY)
    assert second.folder.name == f"{ENV_ID}_0_2"


def test_kill_at_a_checkpoint_then_resume(tmp_path):
    """kill -9 the moment a checkpoint file appears: the checkpoint is whole and --resume goes on from it."""
    command = [
        sys.executable, "-m", "sb3_trmrl", "train", ENV_ID, "--timesteps", "4000", "--save-freq", "80",
        "--log-folder", str(tmp_path), "--no-progress", "--verbose", "0", "--params", *_cli_params(TINY),
    ]  # fmt: skip
    process = subprocess.Popen(command)
    checkpoints = tmp_path / "trmrl" / f"{ENV_ID}_0" / "checkpoints"
    deadline = time.monotonic() + 120
    while not list(checkpoints.glob("rl_model_*_steps.zip")) and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.01)
    process.kill()
    process.wait()
    assert list(checkpoints.glob("rl_model_*_steps.zip")), "no checkpoint appeared"
    main(["train", ENV_ID, "--resume", "--timesteps", "400", "--log-folder", str(tmp_path), "--no-progress", "--verbose", "0"])
    assert PPO.load(checkpoints.parent / "model.zip").num_timesteps == 400


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (["n_step:100"], "Unknown config key(s) ['n_step'] for PPO; allowed:"),
        (["learning_rate:'lin-3e-4'"], "Unknown schedule 'lin-3e-4'; use 'lin_<float>'"),
        (["policy_kwargs:dict(preset='big')"], "Unknown preset 'big'"),
        (["n_steps=100"], "sb3-trmrl: error: Expected key:value, got 'n_steps=100'"),
    ],
)
def test_config_mistakes_are_one_line(tmp_path, params, message):
    command = [sys.executable, "-m", "sb3_trmrl", "train", ENV_ID, "--timesteps", "80", "--log-folder", str(tmp_path)]
    result = subprocess.run([*command, "--params", *params], capture_output=True, text=True)
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr


def test_unknown_env_id_suggests_the_closest(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "sb3_trmrl", "train", "TrMRL-HalfCheetah-v0"], capture_output=True, text=True
    )
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert "did you mean 'TrMRL-HalfCheetahVel-v0'" in result.stderr


def test_yaml_without_the_id_is_one_line(tmp_path):
    conf = tmp_path / "other.yml"
    conf.write_text("TrMRL-AntDir-v0:\n  policy: TrMRLPolicy\n")
    result = subprocess.run(
        [sys.executable, "-m", "sb3_trmrl", "train", ENV_ID, "--conf-file", str(conf)], capture_output=True, text=True
    )
    assert "Traceback" not in result.stderr and "has no entry" in result.stderr and "TrMRL-AntDir-v0" in result.stderr


def test_a_config_yml_that_train_did_not_write_is_named(tmp_path):
    saved = {"env_id": ENV_ID, "method": "trmrl", "algo": "ppo", "hyperparams": dict(TINY), "seed": 0}
    (tmp_path / "config.yml").write_text(yaml.safe_dump({key: value for key, value in saved.items() if key != "algo"}))
    with pytest.raises(ValueError, match=r"config\.yml lacks \['algo'\]: it is not a config\.yml that sb3-trmrl train wrote"):
        Run.from_folder(tmp_path)
    (tmp_path / "config.yml").write_text(yaml.safe_dump({**saved, "algo": "pppo"}))
    with pytest.raises(ValueError, match=r"Unknown algo in .*config\.yml: 'pppo'; expected one of \['ppo', 'ppo_lstm'\]"):
        Run.from_folder(tmp_path)


def test_resume_refuses_a_budget_below_the_steps_trained_and_takes_a_named_folder(tmp_path):
    common = {"seed": 0, "log_folder": tmp_path, "save_freq": 80, "progress_bar": False, "verbose": 0}
    _, first = train(ENV_ID, n_timesteps=160, overrides=TINY, **common)
    _, second = train(ENV_ID, n_timesteps=160, overrides=TINY, **common)  # a finished run: a new folder, _0_2
    assert second.folder.name == f"{ENV_ID}_0_2"
    with pytest.raises(ValueError, match=r"--resume --timesteps 80: the run in .* has trained 160 env steps already"):
        train(ENV_ID, n_timesteps=80, resume=True, **common)
    assert yaml.safe_load((second.folder / "config.yml").read_text())["n_timesteps"] == 160, "nothing rewritten"
    resumed, run = train(ENV_ID, n_timesteps=320, resume=first.folder, **common)  # the older run, by name
    assert run.folder == first.folder and resumed.num_timesteps == 320
    with pytest.raises(ValueError, match=r"the run there trains 'TrMRL-PointGoal-v0', not 'TrMRL-HalfCheetahVel-v0'"):
        train("TrMRL-HalfCheetahVel-v0", n_timesteps=320, resume=first.folder, **common)


def test_sigterm_stops_training_with_how_to_resume(tmp_path):
    command = [
        sys.executable, "-m", "sb3_trmrl", "train", ENV_ID, "--timesteps", "1e6", "--save-freq", "80",
        "--log-folder", str(tmp_path), "--no-progress", "--verbose", "0", "--params", *_cli_params(TINY),
    ]  # fmt: skip
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    checkpoints = tmp_path / "trmrl" / f"{ENV_ID}_0" / "checkpoints"
    deadline = time.monotonic() + 120
    while not list(checkpoints.glob("rl_model_*_steps.zip")) and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    process.terminate()
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert f"Resume with: sb3-trmrl train {ENV_ID} --resume {checkpoints.parent}" in err and "Traceback" not in err
