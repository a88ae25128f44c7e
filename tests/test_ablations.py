"""Ablation studies: variants, a shared grid that survives a killed worker, the report and its figure."""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("optuna")

from optuna.distributions import CategoricalDistribution
from optuna.trial import TrialState, create_trial

from sb3_trmrl.ablations import AblationStudy, point_status, report, run_points, runner, study_variants
from sb3_trmrl.ablations.reports import add_statistics
from sb3_trmrl.ablations.results import PROGRESS_ATTR, PointResult, point_results, result_key, store_results
from sb3_trmrl.ablations.runner import requeue_failed
from sb3_trmrl.ablations.shared_runs import copy_finished_run, remove_unfinished_copy
from sb3_trmrl.ablations.status import print_status
from sb3_trmrl.cli import main
from sb3_trmrl.plots import read_progress
from sb3_trmrl.studies import record_worker
from sb3_trmrl.training import CONFIG_DIR

ENV_ID = "TrMRL-PointGoal-v0"


def test_variants():
    assert [v.policy_kwargs for v in study_variants("tfixup")] == [
        {"tfixup": True, "layer_norm": None},
        {"tfixup": False, "layer_norm": "post"},
        {"tfixup": False, "layer_norm": "pre"},
        {"tfixup": False, "layer_norm": None},
    ]
    assert [v.env_kwargs for v in study_variants("window", ["1", "50"])] == [{"n_transitions": 1}, {"n_transitions": 50}]
    assert [v.label for v in study_variants("layers")] == ["1", "4", "8", "12"]
    with pytest.raises(ValueError, match="Unknown study 'depth'"):
        study_variants("depth")
    with pytest.raises(ValueError, match="Unknown tfixup variant 'ln'"):
        study_variants("tfixup", ["ln"])
    with pytest.raises(ValueError, match="layers values must be whole numbers >= 1, got '0'"):
        study_variants("layers", ["0"])
    with pytest.raises(ValueError, match=r"heads values \[3\] do not divide the base architecture's d_model 64"):
        study_variants("heads", ["2", "3"], d_model=64)


@pytest.mark.parametrize("conf_file, d_model", [(None, 64), ("ppo_paper.yml", 128)])
def test_the_heads_are_checked_against_the_base_configs_d_model(tmp_path, conf_file, d_model):
    """The packaged ppo.yml's HalfCheetahVel entry is the ``cpu`` preset; the paper's yaml its MuJoCo model."""
    command = ["ablate", "heads", "TrMRL-HalfCheetahVel-v0", "--values", "3", "--storage", str(tmp_path / "s.log")]
    conf = ["--conf-file", str(Path(CONFIG_DIR) / conf_file)] if conf_file else []
    with pytest.raises(SystemExit, match=rf"heads values \[3\] do not divide the base architecture's d_model {d_model}"):
        main([*command, *conf, "--status"])
    assert not any(tmp_path.iterdir())


def test_ablate_and_report_on_a_clean_folder(tmp_path, monkeypatch, capsys):
    """The issue's command: two variants, one seed, two updates each, then the report and its figure."""
    monkeypatch.chdir(tmp_path)
    command = ["ablate", "heads", ENV_ID, "--values", "1,2", "--seeds", "0", "--budget", "1280", "--storage", "s.log"]
    main(command)
    point_lines = [line for line in capsys.readouterr().out.splitlines() if " env steps (" in line]  # one per point
    assert sorted(line.split(", ")[:2] for line in point_lines) == [  # Optuna's grid sampler picks the order
        [f"ablate heads {ENV_ID}: {label}", "seed 0: 1280 of 1280 env steps (100 %)"] for label in ("1", "2")
    ]
    main([*command, "--report", "r.json"])
    report = json.loads((tmp_path / "r.json").read_text())
    assert set(report) == {
        "study", "env_id", "budget_steps", "metric", "variants", "claim", "comparisons", "trend", "references",
        "command", "machine"
    }  # fmt: skip
    assert report["study"] == "heads" and report["budget_steps"] == 1280
    assert [v["label"] for v in report["variants"]] == ["1", "2"]
    for variant in report["variants"]:
        assert variant["seeds"] == [0] and len(variant["final"]) == 1
        assert len(variant["curves"]) == 1 and len(variant["curves"][0]) == len(variant["steps"])
        assert variant["steps"][-1] == 1280
        one = {"n": 1, "mean": variant["final"][0], "mean_ci95": None, "iqm": variant["final"][0], "iqm_ci95": None}
        assert variant["summary"]["final"] == one  # one seed: no interval
        assert len(variant["end_of_training"]) == 1
        assert len(variant["train_seconds"]) == 1 and variant["train_seconds"][0] >= 0  # SB3 logs whole seconds
    # heads 2 above 1 is the paper's claim; one seed each carries no verdict
    assert [(c["a"], c["b"], c["measure"], c["verdict"]) for c in report["comparisons"]] == [
        ("2", "1", measure, "inconclusive at 1 seed") for measure in ("final", "end_of_training")
    ]
    assert report["trend"]["n_points"] == 2 and report["trend"]["verdict"] == "inconclusive at 2 points"
    assert (tmp_path / "r.png").stat().st_size > 10_000
    # each point is an ordinary run folder
    folder = tmp_path / "logs" / "ablations" / f"heads_{ENV_ID}" / "2" / "trmrl" / f"{ENV_ID}_0"
    assert (folder / "model.zip").exists() and (folder / "meta_test.json").exists()
    main(["evaluate", str(folder / "model.zip"), ENV_ID, "--n-tasks", "1", "--n-episodes", "1"])
    capsys.readouterr()
    main(["plot", str(folder)])  # its training curve and its held-out meta-test (meta_test.json)
    assert {"learning_curve.png", "adaptation.png", "online_reward.png"} <= {p.name for p in (folder / "plots").iterdir()}
    capsys.readouterr()
    main([*command, "--status"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split()[:5] == ["1", "0", "complete", "1.28k", "/"] and lines[-1].startswith("2 of 2 points complete")
    # the grid is done: another call trains nothing
    assert run_points(_grid(tmp_path, ["1", "2"], [0], 1280)) == 0
    # another grid under its own name reads the finished points from their folders instead of retraining them
    trained = folder / "model.zip"
    before = trained.stat().st_mtime_ns
    other = _grid(tmp_path, ["2"], [0], 1280, study_name="other")
    assert run_points(other) == 0, "its result is stored from the folder: nothing to run"
    assert trained.stat().st_mtime_ns == before and [row["state"] for row in point_status(other)] == ["complete"]
    # the folders do not name the budget: another budget in the same log folder is refused, not mixed in
    with pytest.raises(ValueError, match=r"holds a run of 1280 env steps, not this grid's --budget 2560"):
        run_points(_grid(tmp_path, ["1", "2"], [0], 2560))
    with pytest.raises(ValueError, match="No study 'ablate-heads-TrMRL-PointGoal-v0-2560'"):
        point_status(_grid(tmp_path, ["1", "2"], [0], 2560))
    elsewhere = tmp_path / "elsewhere"
    with pytest.raises(SystemExit, match="sb3-trmrl: error: No study 'ablate-heads-TrMRL-PointGoal-v0-1280'"):
        main([*command[:-2], "--log-folder", str(elsewhere), "--storage", str(elsewhere / "s.log"), "--status"])
    assert not elsewhere.exists(), "the status of a grid nobody started creates nothing"


def test_a_point_that_another_study_ran_is_copied_not_trained(tmp_path, monkeypatch):
    """T-Fixup is the base architecture's init and 8 its heads: the tfixup study's ``tfixup`` point is heads' ``8``."""
    monkeypatch.chdir(tmp_path)
    common = ["--seeds", "0", "--budget", "1280", "--storage", "s.log"]
    main(["ablate", "heads", ENV_ID, "--values", "8", *common])
    main(["ablate", "tfixup", ENV_ID, "--values", "tfixup,none", *common])
    studies = tmp_path / "logs" / "ablations"
    heads, tfixup, none = (
        studies / f"{study}_{ENV_ID}" / label / "trmrl" / f"{ENV_ID}_0"
        for study, label in (("heads", "8"), ("tfixup", "tfixup"), ("tfixup", "none"))
    )
    config = yaml.safe_load((tfixup / "config.yml").read_text())
    assert config["same_run_as"] == f"heads_{ENV_ID}/8/trmrl/{ENV_ID}_0"
    record = {"study": "tfixup", "variant": "tfixup", "policy_kwargs": {"tfixup": True, "layer_norm": None}}
    assert config["ablation"] == record
    assert (tfixup / "model.zip").read_bytes() == (heads / "model.zip").read_bytes()
    assert (tfixup / "meta_test.json").read_text() == (heads / "meta_test.json").read_text()
    assert not (tfixup / "checkpoints").exists()
    assert "same_run_as" not in yaml.safe_load((none / "config.yml").read_text())
    references = ["--reference", "memoryless bound=-14.63", "--reference", "oracle=-3"]
    main(["ablate", "tfixup", ENV_ID, "--values", "tfixup,none", *common, "--report", "r.json", *references])
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["references"] == {"memoryless bound": -14.63, "oracle": -3.0}
    assert [v["same_run_as"] for v in report["variants"]] == [{"0": f"heads_{ENV_ID}/8/trmrl/{ENV_ID}_0"}, {}]
    for bad in (["oracle"], ["oracle=nan"], ["oracle=1", "oracle=2"]):
        with pytest.raises(SystemExit):
            main(["ablate", "tfixup", ENV_ID, *common, "--report", "r.json", *(f"--reference={x}" for x in bad)])


def test_a_report_of_a_grid_no_worker_started_is_refused(tmp_path, monkeypatch):
    """The flags of a grid left out: the default grid is another study, so no empty report is written."""
    monkeypatch.chdir(tmp_path)
    grid = ["--values", "1", "--seeds", "0", "--budget", "1280"]
    main(["ablate", "heads", ENV_ID, *grid, "--storage", "s.log", "--log-folder", "logs"])
    with pytest.raises(SystemExit, match=r"No study 'ablate-heads-.*-1000000' in 's.log': no worker has started"):
        main(["ablate", "heads", ENV_ID, "--storage", "s.log", "--report", "r.json"])
    assert not (tmp_path / "r.json").exists()


def test_a_copy_keeps_the_order_of_a_resumed_runs_segments(tmp_path):
    """A resumed source's curve is its segments in time order (the later wins): the copy must read the same curve."""
    source, copy = tmp_path / "source", tmp_path / "copy"
    header = "time/total_timesteps,rollout/ep_rew_mean\n"
    for name, rows, mtime in (
        ("progress_before_100.csv", "100,1\n200,-999\n", 1000),
        ("progress.csv", "200,2\n300,3\n", 2000),
    ):
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        (source / name).write_text(header + rows)
        os.utime(source / name, (mtime, mtime))
    for name in ("config.yml", "model.zip", "meta_test.json"):
        (source / name).write_text("{}")
    copy_finished_run(source, copy, {"ablation": {}}, tmp_path)
    assert [list(a) for a in read_progress(copy)] == [list(a) for a in read_progress(source)] == [[100, 200, 300], [1, 2, 3]]
    assert yaml.safe_load((copy / "config.yml").read_text())["same_run_as"] == "source"


def test_a_copy_cut_before_its_model_is_emptied(tmp_path):
    folder = tmp_path / "point"
    (folder / "monitor").mkdir(parents=True)
    (folder / "monitor" / "0.monitor.csv").write_text("x")
    (folder / "vecnormalize.pkl").write_text("x")
    (folder / ".lock").write_text("")
    (folder / "config.yml").write_text(yaml.safe_dump({"same_run_as": "other"}))
    remove_unfinished_copy(folder)
    assert [path.name for path in folder.iterdir()] == [".lock"]
    (folder / "config.yml").write_text(yaml.safe_dump({"seed": 0}))  # a trained run's folder is left alone
    remove_unfinished_copy(folder)
    assert (folder / "config.yml").exists()


def _grid(tmp_path, values, seeds, budget, heartbeat_interval=60, study_name=None) -> AblationStudy:
    variants, storage, logs = study_variants("heads", values), str(tmp_path / "s.log"), tmp_path / "logs" / "ablations"
    return AblationStudy("heads", ENV_ID, variants, seeds, budget, storage, logs, 640, heartbeat_interval, study_name)


def test_a_killed_workers_point_resumes_from_its_checkpoint(tmp_path):
    command = [
        sys.executable, "-m", "sb3_trmrl", "ablate", "heads", ENV_ID, "--values", "2", "--seeds", "0", "--budget", "6400",
        "--save-freq", "640", "--heartbeat-interval", "1", "--storage", str(tmp_path / "s.log"),
        "--log-folder", str(tmp_path / "logs" / "ablations"),
    ]  # fmt: skip
    worker = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    checkpoints = tmp_path / "logs" / "ablations" / f"heads_{ENV_ID}" / "2" / "trmrl" / f"{ENV_ID}_0" / "checkpoints"
    deadline = time.monotonic() + 120
    while not list(checkpoints.glob("rl_model_*_steps.zip")) and time.monotonic() < deadline and worker.poll() is None:
        time.sleep(0.05)
    os.kill(worker.pid, signal.SIGKILL)
    worker.wait()
    assert list(checkpoints.glob("rl_model_*_steps.zip"))
    (row,) = point_status(_grid(tmp_path, ["2"], [0], 6400, heartbeat_interval=1))
    assert row["state"] == "running, worker dead" and 0 < row["steps"] < 6400 and row["meta_test"] is None
    time.sleep(2.5)  # past the grace period
    assert run_points(_grid(tmp_path, ["2"], [0], 6400, heartbeat_interval=1)) == 1
    folder = checkpoints.parent
    assert list(folder.glob("progress_before_*.csv")), "the retry resumed from the checkpoint, not from step 0"
    study = _grid(tmp_path, ["2"], [0], 6400).open()
    assert [t.state.name for t in study.trials] == ["FAIL", "COMPLETE"]
    assert study.trials[1].user_attrs["run_folder"] == str(folder)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--seeds", "0,-1"], "sb3-trmrl: error: --seeds must be an int >= 0 \\(and < 2\\*\\*32\\), got -1"),
        (["--save-freq", "0"], "sb3-trmrl: error: --save-freq must be a positive number of env steps, got 0"),
        (["--max-points", "0"], None),  # argparse's usage error: exit status 2, the message on stderr
    ],
)
def test_bad_grid_options_are_refused_before_the_grid_is_created(tmp_path, capsys, options, message):
    command = ["ablate", "heads", ENV_ID, "--values", "1", "--seeds", "0", "--budget", "640", *options]
    with pytest.raises(SystemExit, match=message):
        main([*command, "--log-folder", str(tmp_path / "logs"), "--storage", str(tmp_path / "s.log")])
    if message is None:
        assert "--max-points must be >= 1" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_another_grid_under_the_same_name_is_refused(tmp_path):
    _grid(tmp_path, ["1"], [0], 640).open()
    with pytest.raises(ValueError, match=r"holds another grid.*Give this grid its own --study-name"):
        AblationStudy(
            "heads",
            ENV_ID,
            study_variants("heads", ["1"]),
            [0, 1],
            640,
            str(tmp_path / "s.log"),
            study_name="ablate-heads-TrMRL-PointGoal-v0-640",
        ).open()
    # a reader may name part of the grid, not another grid
    assert _grid(tmp_path, ["1"], [0], 640).load() is not None
    with pytest.raises(ValueError, match=r"holds another grid"):
        _grid(tmp_path, ["1"], [0], 1280, study_name="ablate-heads-TrMRL-PointGoal-v0-640").load()
    with pytest.raises(ValueError, match=r"holds another grid"):
        _grid(tmp_path, ["1", "2"], [0], 640).load()


def test_the_python_example_of_the_docs_runs(tmp_path, monkeypatch):
    """docs/studies.md's ablation grid from Python: its one ``python`` block, run as written."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "studies.md").read_text()
    (block,) = re.findall(r"```python\n(.*?)```", text, flags=re.DOTALL)
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "docs/studies.md", "exec"), {})
    result = json.loads((tmp_path / "heads.json").read_text())
    assert [(v["label"], v["seeds"]) for v in result["variants"]] == [("1", [0]), ("2", [0])]
    assert (tmp_path / "heads.png").exists()


def test_a_conf_file_is_the_base_and_its_run_folders_are_kept_apart(tmp_path, monkeypatch):
    """``--conf-file`` replaces the packaged ppo.yml as the base; a grid of another base is refused in its folders."""
    monkeypatch.chdir(tmp_path)
    entry = yaml.safe_load((CONFIG_DIR / "ppo.yml").read_text())[ENV_ID]
    (tmp_path / "mine.yml").write_text(yaml.safe_dump({ENV_ID: {**entry, "gamma": 0.5}}))
    command = ["ablate", "heads", ENV_ID, "--values", "1", "--seeds", "0", "--budget", "1280", "--storage", "s.log"]
    main([*command, "--conf-file", "mine.yml"])
    folder = tmp_path / "logs" / "ablations" / f"heads_{ENV_ID}" / "1" / "trmrl" / f"{ENV_ID}_0"
    saved = yaml.safe_load((folder / "config.yml").read_text())
    assert saved["hyperparams"]["gamma"] == 0.5 and saved["ablation"]["conf_file"] == "mine.yml"
    assert re.fullmatch(r"[0-9a-f]{12}", saved["ablation"]["base"]) and (folder / "meta_test.json").exists()
    held = rf"holds a run of mine.yml \(base {saved['ablation']['base']}\), not of this grid's the packaged ppo.yml"
    with pytest.raises(SystemExit, match=held + ": give each --conf-file its own --log-folder"):
        main(command)


def test_the_storage_alone_holds_the_finished_points(tmp_path, monkeypatch, capsys):
    """Workers with run folders on their own disks, or a committed journal: the report needs no run folder."""
    monkeypatch.chdir(tmp_path)
    command = ["ablate", "heads", ENV_ID, "--values", "1", "--seeds", "0", "--budget", "1280", "--storage", "s.log"]
    main(command)
    study = _grid(tmp_path, ["1"], [0], 1280).open()
    (trial,) = study.trials
    stored = PointResult.from_dict(study.user_attrs[result_key("1", 0)])
    assert stored.steps[-1] == 1280 and len(stored.values) == len(stored.steps) and stored.fps > 0
    assert stored.score() == pytest.approx(trial.value)
    assert trial.user_attrs[PROGRESS_ATTR]["steps"] == 1280 and trial.user_attrs[PROGRESS_ATTR]["fps"] > 0
    main([*command, "--report", "with_folders.json"])
    # a trial without a stored result (an older worker's) or a lost storage: the run folders are read
    older = _grid(tmp_path, ["1"], [0], 1280, study_name="older")
    folders_only = report(older, tmp_path / "folders_only.json")
    # a worker stores what its storage lacks from the run folders (once)
    assert store_results(older, older.open()) == [("1", 0)] and store_results(older, older.open()) == []
    # a run folder is the run: a meta-test written again counts, and the next worker stores it
    folder = tmp_path / "logs" / "ablations" / f"heads_{ENV_ID}" / "1" / "trmrl" / f"{ENV_ID}_0"
    original = (folder / "meta_test.json").read_text()
    meta_test = json.loads(original)
    meta_test["returns_per_episode"] = [value + 1.0 for value in meta_test["returns_per_episode"]]
    (folder / "meta_test.json").write_text(json.dumps(meta_test))
    grid = _grid(tmp_path, ["1"], [0], 1280)
    assert point_results(grid, grid.load())["1", 0].score() == pytest.approx(trial.value + 1.0)
    assert store_results(grid, grid.open()) == [("1", 0)] and store_results(grid, grid.open()) == []
    (folder / "meta_test.json").write_text("{")  # a damaged folder: the stored result stands in, with a warning
    assert point_results(grid, grid.load())["1", 0].score() == pytest.approx(trial.value + 1.0)
    assert "holds no readable result" in capsys.readouterr().out
    (folder / "meta_test.json").write_text(original)
    assert store_results(grid, grid.open()) == [("1", 0)]
    (tmp_path / "logs").rename(tmp_path / "elsewhere")
    main([*command, "--report", "alone.json"])
    with_folders, storage_only = (json.loads((tmp_path / f"{name}.json").read_text()) for name in ("with_folders", "alone"))
    assert storage_only["variants"] == with_folders["variants"] == folders_only["variants"]
    assert storage_only["variants"][0]["seeds"] == [0]
    capsys.readouterr()
    main([*command, "--status"])
    row = capsys.readouterr().out.splitlines()[1].split()
    assert row[:5] == ["1", "0", "complete", "1.28k", "/"] and float(row[-1]) == pytest.approx(trial.value, rel=1e-3)
    # a damaged stored result stops no report: it is named, and so is the complete point it leaves out
    grid.open().set_user_attr(result_key("1", 0), {"steps": [1], "values": [1.0], "meta_test": {}})
    with pytest.raises(SystemExit, match=r"No point of the study .* has a readable result: nothing to report"):
        main([*command, "--report", "damaged.json"])  # its only point: no empty report
    out = capsys.readouterr().out
    assert "the stored result of 1, seed 0 cannot be read" in out
    assert "1, seed 0 is complete but its result is neither stored nor here: not reported" in out


def test_points_whose_retries_are_used_up_are_queued_again(tmp_path, capsys):
    grid = _grid(tmp_path, ["1", "2"], [0], 1280)
    study = grid.open()
    distributions = {"variant": CategoricalDistribution(["1", "2"]), "seed": CategoricalDistribution([0])}
    for _ in range(4):  # a first run and its three retries, each killed
        study.add_trial(
            create_trial(
                state=TrialState.FAIL,
                params={"variant": "1", "seed": 0},
                distributions=distributions,
                user_attrs={"run_folder": str(grid.run_folder("1", 0))},
            )
        )
    print_status(grid)
    out = capsys.readouterr().out
    assert "1 point failed with retries used up: a call with --retry-failed queues them again" in out
    assert requeue_failed(grid, study) == [("1", 0)]
    assert requeue_failed(grid, study) == [], "a queued point is not queued twice"
    assert [row["state"] for row in point_status(grid)] == ["queued", "untried"]
    assert run_points(grid) == 2  # the queued point, then the untried one: each once
    assert [row["state"] for row in point_status(grid)] == ["complete", "complete"]
    complete = [trial.params for trial in grid.open().trials if trial.state == TrialState.COMPLETE]
    assert sorted(params["variant"] for params in complete) == ["1", "2"]
    assert run_points(grid, retry_failed=True) == 0, "a finished point is not queued again"
    # a point whose trial failed after its result was stored is finished, not failed
    other = _grid(tmp_path, ["1"], [0], 1280, study_name="other")
    other.open().add_trial(
        create_trial(state=TrialState.FAIL, params={"variant": "1", "seed": 0}, distributions=distributions)
    )
    assert store_results(other, other.open()) == [("1", 0)]
    assert [row["state"] for row in point_status(other)] == ["complete"]
    assert requeue_failed(other, other.open()) == []
    capsys.readouterr()
    with pytest.raises(SystemExit, match="2"):  # argparse's usage error
        main(["ablate", "heads", ENV_ID, "--storage", str(tmp_path / "s.log"), "--retry-failed", "--status"])
    assert "--retry-failed goes with a call that trains, not with --report or --status" in capsys.readouterr().err


def test_machines_with_their_own_run_folders_share_a_grid_on_postgresql(tmp_path, postgres):
    """Two workers, each with its run folders on its own disk, and a third machine that writes the report."""
    machines = [tmp_path / name for name in ("a", "b", "c")]
    grids = [
        AblationStudy("heads", ENV_ID, study_variants("heads", ["1", "2"]), [0], 1280, postgres, machine, 640)
        for machine in machines
    ]
    assert run_points(grids[0], max_points=1) == run_points(grids[1], max_points=1) == 1
    assert [row["state"] for row in point_status(grids[2])] == ["complete", "complete"]
    result = report(grids[2], tmp_path / "r.json")
    assert [variant["seeds"] for variant in result["variants"]] == [[0], [0]]
    # a queued retry of a point finished elsewhere takes its stored result instead of training it again
    grids[2].open().enqueue_trial({"variant": "1", "seed": 0})
    assert run_points(grids[2]) == 1
    assert not machines[2].exists(), "the report and the retry need no run folder"


def test_the_status_shows_a_point_running_on_another_machine(tmp_path, capsys):
    grid = _grid(tmp_path, ["1"], [0], 1280)
    distributions = {"variant": CategoricalDistribution(["1"]), "seed": CategoricalDistribution([0])}
    grid.open().add_trial(
        create_trial(
            state=TrialState.RUNNING,
            params={"variant": "1", "seed": 0},
            distributions=distributions,
            user_attrs={"host": "elsewhere", "pid": 1, PROGRESS_ATTR: {"steps": 640, "fps": 123.0}},
        )
    )
    (row,) = point_status(grid)
    assert (row["state"], row["steps"], row["fps"], row["worker"]) == ("running", 640, 123.0, "elsewhere:1")
    print_status(grid)
    assert "h for the" not in capsys.readouterr().out.splitlines()[-1], "one worker: the plain estimate"
    # a second trial of the point (two workers queued it at one moment) leaves it to the older one
    grid.open().enqueue_trial({"variant": "1", "seed": 0})
    assert run_points(grid, max_points=1) == 1
    assert [trial.state for trial in grid.open().trials] == [TrialState.RUNNING, TrialState.PRUNED]
    assert not grid.run_folder("1", 0).exists()


def test_a_journal_carried_to_a_fresh_machine_goes_on_with_its_grid(tmp_path):
    """A committed journal on a clean clone: no run folders, one point finished, one running when its machine went."""
    grid = _grid(tmp_path, ["1", "2"], [0], 1280, heartbeat_interval=1)
    study = grid.open()
    study.enqueue_trial({"variant": "1", "seed": 0})
    assert run_points(grid, max_points=1) == 1
    distributions = {"variant": CategoricalDistribution(["1", "2"]), "seed": CategoricalDistribution([0])}
    params = {"variant": "2", "seed": 0}
    study.add_trial(create_trial(state=TrialState.RUNNING, params=params, distributions=distributions))
    fresh = tmp_path / "clone"
    fresh.mkdir()
    shutil.copy(tmp_path / "s.log", fresh / "s.log")
    time.sleep(2.5)  # past the dead machine's grace period
    carried = AblationStudy("heads", ENV_ID, grid.variants, [0], 1280, str(fresh / "s.log"), fresh / "logs", 640, 1)
    assert [row["state"] for row in point_status(carried)] == ["complete", "running, worker dead"]  # its heartbeat
    assert run_points(carried) == 1, "the dead machine's point is retried; the finished one is not trained again"
    result = report(carried, fresh / "r.json")
    assert [variant["seeds"] for variant in result["variants"]] == [[0], [0]]
    assert not (fresh / "logs" / f"heads_{ENV_ID}" / "1").exists()


def _foreign_running_trial(study, label, seed):
    """A point that another machine runs: a RUNNING trial this process did not start (it beats only if told to)."""
    distributions = {"variant": CategoricalDistribution([label]), "seed": CategoricalDistribution([seed])}
    params = {"variant": label, "seed": seed}
    study.add_trial(create_trial(state=TrialState.RUNNING, params=params, distributions=distributions))
    return study.trials[-1]


def test_a_waiting_worker_takes_over_a_point_whose_worker_dies(tmp_path, capsys):
    grid = _grid(tmp_path, ["1"], [0], 1280, heartbeat_interval=1)
    _foreign_running_trial(grid.open(), "1", 0)
    assert run_points(grid) == 0, "without --wait a worker leaves the running point to its worker"
    assert "1 running on other workers; this call ran 0" in capsys.readouterr().out
    assert run_points(grid, wait=True) == 1, "its worker never beats: stale after 2 s, then run here"
    assert "waiting while 1 points run on other workers" in capsys.readouterr().out
    assert [row["state"] for row in point_status(grid)] == ["complete"]


def test_a_waiting_worker_stops_when_the_other_workers_point_is_done(tmp_path):
    grid = _grid(tmp_path, ["1"], [0], 1280, heartbeat_interval=1)
    study = grid.open()
    trial = _foreign_running_trial(study, "1", 0)

    def other_worker():  # beats well inside the grace period, then finishes the point
        for _ in range(15):
            study._storage.record_heartbeat(trial._trial_id)
            time.sleep(0.2)
        study.tell(trial.number, 1.0)

    thread = threading.Thread(target=other_worker)
    thread.start()
    try:
        assert run_points(grid, wait=True) == 0
        assert [t.state for t in grid.open().trials] == [TrialState.COMPLETE], "it returned once the point was done"
    finally:
        thread.join()
    with pytest.raises(SystemExit, match="2"):
        main(["ablate", "heads", ENV_ID, "--storage", str(tmp_path / "s.log"), "--wait", "--report", "r.json"])


def test_a_point_only_pruned_is_untried_and_a_trial_of_no_point_is_pruned(tmp_path):
    grid = _grid(tmp_path, ["1"], [0], 1280)
    study = grid.open()
    distributions = {"variant": CategoricalDistribution(["1"]), "seed": CategoricalDistribution([0])}
    params = {"variant": "1", "seed": 0}
    study.add_trial(create_trial(state=TrialState.PRUNED, params=params, distributions=distributions))
    assert [row["state"] for row in point_status(grid)] == ["untried"]
    # a trial Optuna made because another worker took the queued one: it belongs to no point
    study.optimize(lambda trial: runner._train_point(grid, trial, "cpu"), n_trials=1)
    assert study.trials[-1].state == TrialState.PRUNED and not study.trials[-1].params
    assert run_points(grid) == 1 and [row["state"] for row in point_status(grid)] == ["complete"]


def test_an_interrupted_point_is_queued_again(tmp_path, monkeypatch):
    grid = _grid(tmp_path, ["1"], [0], 1280)

    def interrupted(grid, trial, device):
        trial.suggest_categorical("variant", grid.labels), trial.suggest_categorical("seed", grid.seeds)
        record_worker(trial)
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "_train_point", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_points(grid)
    assert [trial.state for trial in grid.open().trials] == [TrialState.FAIL, TrialState.WAITING]
    assert [row["state"] for row in point_status(grid)] == ["queued"]


COMMITTED = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "ablations"


def _reports_of_committed_journals() -> list[Path]:
    """The committed reports whose command names a committed journal (grids that outlive their machines)."""
    reports = []
    for path in sorted(COMMITTED.glob("*.json")):
        command = shlex.split(json.loads(path.read_text())["command"])
        if "--storage" in command and (COMMITTED.parents[2] / command[command.index("--storage") + 1]).is_file():
            reports.append(path)
    return reports


@pytest.mark.parametrize("committed", _reports_of_committed_journals(), ids=lambda path: path.name)
def test_a_committed_report_is_rebuilt_from_its_committed_journal(committed, tmp_path):
    """A clean clone has the journal and no run folder: its report is the committed one, verdicts included."""
    expected = json.loads(committed.read_text())
    command = shlex.split(expected["command"])[1:]
    replace = {
        "--storage": shutil.copy(COMMITTED.parents[2] / command[command.index("--storage") + 1], tmp_path / "s.log"),
        "--log-folder": tmp_path / "no_run_folders",
        "--report": tmp_path / "r.json",
    }
    for option, value in replace.items():
        if option in command:
            command[command.index(option) + 1] = str(value)
        else:
            command += [option, str(value)]
    main(command)
    rebuilt = json.loads((tmp_path / "r.json").read_text())
    for key in ("study", "env_id", "budget_steps", "claim", "comparisons", "trend", "references"):
        assert rebuilt[key] == expected[key], key
    for ours, theirs in zip(rebuilt["variants"], expected["variants"], strict=True):
        for key in ("label", "params", "seeds", "steps", "final", "end_of_training", "summary", "train_seconds"):
            assert ours[key] == theirs[key], (ours["label"], key)
        assert np.allclose(ours["curves"], theirs["curves"], atol=1e-6)


@pytest.mark.parametrize("committed", sorted(COMMITTED.glob("*.json")), ids=lambda path: path.name)
def test_a_committed_reports_statistics_follow_from_its_per_seed_values(committed):
    """Every committed report, journal or not: its summaries, comparisons and trend are its seeds' statistics."""
    expected = json.loads(committed.read_text())
    stripped = {key: value for key, value in expected.items() if key not in ("claim", "comparisons", "trend")}
    stripped["variants"] = [{k: v for k, v in variant.items() if k != "summary"} for variant in expected["variants"]]
    rebuilt = add_statistics(stripped)
    for key in ("claim", "comparisons", "trend"):
        assert rebuilt[key] == expected[key], key
    assert [v["summary"] for v in rebuilt["variants"]] == [v["summary"] for v in expected["variants"]]


def test_a_worker_whose_points_all_fail_exits_non_zero_with_the_reason(tmp_path, monkeypatch):
    """A full disk, say: each retry backs off, and the batch script sees a failure, not 'this call ran 4'."""

    def disk_full(grid, trial, device):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(runner, "_train_point", disk_full)
    sleeps: list[float] = []
    monkeypatch.setattr(runner.time, "sleep", sleeps.append)
    command = ["ablate", "heads", ENV_ID, "--values", "1", "--seeds", "0", "--budget", "1280"]
    command += ["--storage", str(tmp_path / "s.log"), "--log-folder", str(tmp_path / "logs"), "--heartbeat-interval", "5"]
    with pytest.raises(SystemExit, match=r"all 4 points this call ran failed; the last: OSError: \[Errno 28\] No space"):
        main(command)
    assert sleeps == [1.0, 2.0, 4.0, 5.0], "1, 2, 4 s, then at most one heartbeat interval"


def test_a_worker_whose_trial_was_failed_while_it_was_away_stops_cleanly(tmp_path, monkeypatch, capsys):
    """SIGSTOP past the grace period: another worker fails the trial as stale; the resumed worker must not crash."""
    grid = _grid(tmp_path, ["1"], [0], 1280, heartbeat_interval=1)
    train_point = runner._train_point

    def away(grid_, trial, device):
        value = train_point(grid_, trial, device)
        other = grid_.open()  # meanwhile, another worker found it stale and failed it
        frozen = next(t for t in other.get_trials(deepcopy=False) if t.number == trial.number)
        other.tell(frozen.number, state=TrialState.FAIL)
        return value

    monkeypatch.setattr(runner, "_train_point", away)
    run_points(grid, max_points=1)
    assert "was failed as stale while this worker was away" in capsys.readouterr().out
    monkeypatch.undo()
    capsys.readouterr()
    assert run_points(grid) == 0, "nothing is trained again: its run folder holds the finished point"
    assert [row["state"] for row in point_status(grid)] == ["complete"]
    assert "1 of 1 points complete" in capsys.readouterr().out, "the worker's summary counts as --status does"
