"""Ablation studies: variants, a shared grid that survives killed, suspended and failing workers, the report."""

from __future__ import annotations

import contextlib
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import optuna
import pytest
import yaml

pytest.importorskip("optuna")

from optuna.trial import TrialState

from sb3_trmrl.ablations import AblationStudy, point_status, report, run_points, runner, study_variants
from sb3_trmrl.ablations.migration import migrate_journal
from sb3_trmrl.ablations.reports import add_statistics
from sb3_trmrl.ablations.results import PROGRESS_ATTR, RESULT_ATTR, PointResult, point_results
from sb3_trmrl.ablations.runner import PointsFailedError, requeue_failed
from sb3_trmrl.ablations.status import print_status
from sb3_trmrl.cli import main
from sb3_trmrl.studies import make_storage
from sb3_trmrl.training import CONFIG_DIR

ENV_ID = "TrMRL-PointGoal-v0"
#: a committed journal (already of the present layout)
JOURNAL = (
    Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "ablations" / "storage" / "layers_halfcheetahvel.log"
)


def _grid(tmp_path, values, seeds, budget, heartbeat_interval=60, study_name=None, storage=None) -> AblationStudy:
    variants, logs = study_variants("heads", values), tmp_path / "logs" / "ablations"
    storage = storage or str(tmp_path / "s.log")
    return AblationStudy("heads", ENV_ID, variants, seeds, budget, storage, logs, 640, heartbeat_interval, study_name)


def _ablate(tmp_path, *options: str) -> list[str]:
    """``sb3-trmrl ablate heads`` in a subprocess, on the grid of :func:`_grid`."""
    command = [sys.executable, "-m", "sb3_trmrl", "ablate", "heads", ENV_ID, "--save-freq", "640"]
    command += ["--storage", str(tmp_path / "s.log"), "--log-folder", str(tmp_path / "logs" / "ablations"), *options]
    return command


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
    assert sorted(line.split(", ")[:2] for line in point_lines) == [
        [f"ablate heads {ENV_ID}: {label}", "seed 0: 1280 of 1280 env steps (100 %)"] for label in ("1", "2")
    ]
    study = _grid(tmp_path, ["1", "2"], [0], 1280).open()
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 2, "the grid sampler's trials: one per point"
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
    # each point is an ordinary run folder, named by its settings
    folder = _grid(tmp_path, ["2"], [0], 1280).run_folder("2", 0).path
    assert re.fullmatch(rf"{ENV_ID}_0_[0-9a-f]{{12}}", folder.name) and folder.parent.name == "trmrl"
    assert (folder / "model.zip").exists() and (folder / "meta_test.json").exists()
    main(["evaluate", str(folder / "model.zip"), ENV_ID, "--n-tasks", "1", "--n-episodes", "1"])
    capsys.readouterr()
    main(["plot", str(folder)])  # its training curve and its held-out meta-test (meta_test.json)
    assert {"learning_curve.png", "adaptation.png", "online_reward.png"} <= {p.name for p in (folder / "plots").iterdir()}
    capsys.readouterr()
    main([*command, "--status"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split()[:5] == ["1", "0", "complete", "1.28k", "/"] and lines[-1].startswith("2 of 2 points complete")
    # the grid is done: another call trains nothing, and creates no trial
    assert run_points(_grid(tmp_path, ["1", "2"], [0], 1280)) == 0
    assert len(_grid(tmp_path, ["1", "2"], [0], 1280).open().trials) == 2
    # another grid under its own name finds the finished points in their folders instead of retraining them
    trained = folder / "model.zip"
    before = trained.stat().st_mtime_ns
    other = _grid(tmp_path, ["2"], [0], 1280, study_name="other")
    assert run_points(other) == 1 and trained.stat().st_mtime_ns == before
    assert [row["state"] for row in point_status(other)] == ["complete"]
    # another budget in the same log folder is another run folder: nothing is mixed in
    assert _grid(tmp_path, ["2"], [0], 2560).run_folder("2", 0).path != folder
    with pytest.raises(ValueError, match="No study 'ablate-heads-TrMRL-PointGoal-v0-2560'"):
        point_status(_grid(tmp_path, ["1", "2"], [0], 2560))
    elsewhere = tmp_path / "elsewhere"
    with pytest.raises(SystemExit, match="sb3-trmrl: error: No study 'ablate-heads-TrMRL-PointGoal-v0-1280'"):
        main([*command[:-2], "--log-folder", str(elsewhere), "--storage", str(elsewhere / "s.log"), "--status"])
    assert not elsewhere.exists(), "the status of a grid nobody started creates nothing"


def test_a_point_that_another_study_ran_is_its_run_not_trained_again(tmp_path, monkeypatch):
    """T-Fixup is the base architecture's init and 8 its heads: the tfixup study's ``tfixup`` point is heads' ``8``."""
    monkeypatch.chdir(tmp_path)
    common = ["--seeds", "0", "--budget", "1280", "--storage", "s.log"]
    main(["ablate", "heads", ENV_ID, "--values", "8", *common])
    heads = _grid(tmp_path, ["8"], [0], 1280).run_folder("8", 0)
    before = heads.model_path.stat().st_mtime_ns
    main(["ablate", "tfixup", ENV_ID, "--values", "tfixup,none", *common])
    tfixup = AblationStudy("tfixup", ENV_ID, study_variants("tfixup", ["tfixup", "none"]), [0], 1280, "s.log")
    assert tfixup.run_folder("tfixup", 0) == heads and heads.model_path.stat().st_mtime_ns == before
    assert tfixup.run_folder("none", 0) != heads
    assert len(list((tmp_path / "logs" / "ablations" / "trmrl").iterdir())) == 2
    references = ["--reference", "memoryless bound=-14.63", "--reference", "oracle=-3"]
    main(["ablate", "tfixup", ENV_ID, "--values", "tfixup,none", *common, "--report", "r.json", *references])
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["references"] == {"memoryless bound": -14.63, "oracle": -3.0}
    assert report["variants"][0]["final"] == [round(heads.meta_test().score(), 6)]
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


def test_a_conf_file_is_the_base_and_its_points_are_runs_of_their_own(tmp_path, monkeypatch):
    """``--conf-file`` replaces the packaged ppo.yml as the base; its points are other run folders, named by digest."""
    monkeypatch.chdir(tmp_path)
    entry = yaml.safe_load((CONFIG_DIR / "ppo.yml").read_text())[ENV_ID]
    (tmp_path / "mine.yml").write_text(yaml.safe_dump({ENV_ID: {**entry, "gamma": 0.5}}))
    command = ["ablate", "heads", ENV_ID, "--values", "1", "--seeds", "0", "--budget", "1280", "--storage", "s.log"]
    main([*command, "--conf-file", "mine.yml"])
    mine = AblationStudy("heads", ENV_ID, study_variants("heads", ["1"]), [0], 1280, "s.log", conf_file="mine.yml")
    assert re.fullmatch(r"[0-9a-f]{12}", mine.base_id or "") and mine.name == f"ablate-heads-{ENV_ID}-1280"
    folder = mine.run_folder("1", 0)
    assert folder.config()["hyperparams"]["gamma"] == 0.5 and folder.meta_test() is not None
    packaged = AblationStudy("heads", ENV_ID, study_variants("heads", ["1"]), [0], 1280, "s.log")
    assert packaged.run_folder("1", 0) != folder
    with pytest.raises(SystemExit, match=r"holds another grid"):  # same study name, another base
        main(command)


def test_the_storage_alone_holds_the_finished_points(tmp_path, monkeypatch, capsys):
    """Workers with run folders on their own disks, or a committed journal: the report needs no run folder."""
    monkeypatch.chdir(tmp_path)
    command = ["ablate", "heads", ENV_ID, "--values", "1", "--seeds", "0", "--budget", "1280", "--storage", "s.log"]
    main(command)
    grid = _grid(tmp_path, ["1"], [0], 1280)
    (trial,) = grid.open().trials
    stored = PointResult.from_dict(trial.user_attrs[RESULT_ATTR])
    assert stored.steps[-1] == 1280 and len(stored.values) == len(stored.steps) and stored.fps > 0
    assert stored.score() == pytest.approx(trial.value)
    assert trial.user_attrs[PROGRESS_ATTR]["steps"] == 1280 and trial.user_attrs[PROGRESS_ATTR]["fps"] > 0
    main([*command, "--report", "with_folders.json"])
    # a run folder is the run: a meta-test written again counts
    folder = grid.run_folder("1", 0)
    original = folder.meta_test_path.read_text()
    meta_test = json.loads(original)
    meta_test["returns_per_episode"] = [value + 1.0 for value in meta_test["returns_per_episode"]]
    folder.meta_test_path.write_text(json.dumps(meta_test))
    assert point_results(grid, grid.load())["1", 0].score() == pytest.approx(trial.value + 1.0)
    folder.meta_test_path.write_text("{")  # a damaged folder: the stored result stands in, with a warning
    assert point_results(grid, grid.load())["1", 0].score() == pytest.approx(trial.value)
    assert "holds no readable result" in capsys.readouterr().out
    folder.meta_test_path.write_text(original)
    (tmp_path / "logs").rename(tmp_path / "elsewhere")
    main([*command, "--report", "alone.json"])
    with_folders, storage_only = (json.loads((tmp_path / f"{name}.json").read_text()) for name in ("with_folders", "alone"))
    assert storage_only["variants"] == with_folders["variants"]
    capsys.readouterr()
    main([*command, "--status"])
    row = capsys.readouterr().out.splitlines()[1].split()
    assert row[:5] == ["1", "0", "complete", "1.28k", "/"] and float(row[-1]) == pytest.approx(trial.value, rel=1e-3)
    # a damaged stored result stops no report: it is named, and so is the complete point it leaves out
    damaged = _grid(tmp_path, ["1"], [0], 1280, study_name="damaged")
    damaged.open().add_trial(
        optuna.trial.create_trial(
            params={"variant": "1", "seed": 0},
            distributions=trial.distributions,
            value=1.0,
            user_attrs={RESULT_ATTR: {"steps": [1], "values": [1.0], "meta_test": {}}},
        )
    )
    with pytest.raises(SystemExit, match=r"No point of the study 'damaged' .* has a readable result: nothing to report"):
        main([*command, "--study-name", "damaged", "--report", "damaged.json"])
    out = capsys.readouterr().out
    assert "the stored result of 1, seed 0 cannot be read" in out
    assert "1, seed 0 is complete but its result is neither stored nor here: not reported" in out


def _fail_every_point(monkeypatch):
    def disk_full(self, trial):
        trial.suggest_categorical("variant", self.grid.labels), trial.suggest_categorical("seed", self.grid.seeds)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(runner.PointObjective, "_run", disk_full)


def test_a_worker_whose_points_all_fail_exits_non_zero_with_the_reason(tmp_path, monkeypatch):
    """A full disk, say: each retry backs off, and the batch script sees a failure, not 'this call ran 4'."""
    _fail_every_point(monkeypatch)
    sleeps: list[float] = []
    monkeypatch.setattr(runner.time, "sleep", sleeps.append)
    command = ["ablate", "heads", ENV_ID, "--values", "1", "--seeds", "0", "--budget", "1280"]
    command += ["--storage", str(tmp_path / "s.log"), "--log-folder", str(tmp_path / "logs"), "--heartbeat-interval", "5"]
    with pytest.raises(SystemExit, match=r"all 4 points this call ran failed; the last: OSError: \[Errno 28\] No space"):
        main(command)
    assert sleeps == [1.0, 2.0, 4.0, 5.0], "1, 2, 4 s, then at most one heartbeat interval"


def test_points_whose_retries_are_used_up_are_queued_again(tmp_path, monkeypatch, capsys):
    grid = _grid(tmp_path, ["1", "2"], [0], 1280)
    _fail_every_point(monkeypatch)
    with pytest.raises(PointsFailedError):  # a first run and its three retries: the grid's first point
        run_points(grid, max_points=4, sleep=lambda seconds: None)
    monkeypatch.undo()
    print_status(grid)
    out = capsys.readouterr().out
    assert "1 point failed with retries used up: a call with --retry-failed queues them again" in out
    states = {row["variant"]: row["state"] for row in point_status(grid)}
    assert sorted(states.values()) == ["failed", "untried"]
    (failed,) = [label for label, state in states.items() if state == "failed"]
    assert requeue_failed(grid, grid.open()) == [(failed, 0)]
    assert requeue_failed(grid, grid.open()) == [], "a queued point is not queued twice"
    assert sorted(row["state"] for row in point_status(grid)) == ["queued", "untried"]
    assert run_points(grid) == 2  # the queued point, then the untried one: each once
    assert [row["state"] for row in point_status(grid)] == ["complete", "complete"]
    complete = [trial.params for trial in grid.open().trials if trial.state == TrialState.COMPLETE]
    assert sorted(params["variant"] for params in complete) == ["1", "2"]
    assert run_points(grid, retry_failed=True) == 0, "a finished point is not queued again"
    capsys.readouterr()
    with pytest.raises(SystemExit, match="2"):  # argparse's usage error
        main(["ablate", "heads", ENV_ID, "--storage", str(tmp_path / "s.log"), "--retry-failed", "--status"])
    assert "--retry-failed goes with a call that trains, not with --report or --status" in capsys.readouterr().err


def test_an_interrupted_point_is_queued_again(tmp_path, monkeypatch):
    grid = _grid(tmp_path, ["1"], [0], 1280)

    def interrupted(self, trial):
        trial.suggest_categorical("variant", self.grid.labels), trial.suggest_categorical("seed", self.grid.seeds)
        raise KeyboardInterrupt

    monkeypatch.setattr(runner.PointObjective, "_run", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_points(grid)
    assert [trial.state for trial in grid.open().trials] == [TrialState.FAIL, TrialState.WAITING]
    assert [row["state"] for row in point_status(grid)] == ["queued"]


def test_a_second_trial_of_a_point_that_a_live_worker_runs_ends_at_once(tmp_path, capsys):
    """Two workers' trials on one point at one moment: the second neither waits nor trains, and is not retried."""
    from sb3_trmrl.studies import WorkerLock, record_worker

    grid = _grid(tmp_path, ["1"], [0], 1280)
    study = grid.open()
    with WorkerLock(grid.workers_folder) as other:
        live = study.ask()  # another worker's trial of the point, alive
        record_worker(live, None, other)
        live.suggest_categorical("variant", grid.labels), live.suggest_categorical("seed", grid.seeds)
        study.enqueue_trial({"variant": "1", "seed": 0})
        assert run_points(grid, max_points=1) == 1
        states = [t.state for t in grid.open().trials]
        assert states == [TrialState.RUNNING, TrialState.FAIL], "ended, and no retry queued"
        assert "another live trial runs this point: trial 1 ends" in capsys.readouterr().out
        assert [row["state"] for row in point_status(grid)] == ["running"]
    assert not grid.run_folder("1", 0).path.exists(), "nothing was trained"


def test_a_killed_workers_point_resumes_from_its_checkpoint(tmp_path):
    """``kill -9`` mid-point: the next worker fails its trial (its worker lock is free) and resumes the run."""
    worker = subprocess.Popen(
        _ablate(tmp_path, "--values", "2", "--seeds", "0", "--budget", "6400"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    grid = _grid(tmp_path, ["2"], [0], 6400)
    deadline = time.monotonic() + 120
    while not grid.run_folder("2", 0).checkpoints() and time.monotonic() < deadline and worker.poll() is None:
        time.sleep(0.05)
    os.kill(worker.pid, signal.SIGKILL)
    worker.wait()
    folder = grid.run_folder("2", 0)
    assert folder.checkpoints()
    (row,) = point_status(grid)
    assert row["state"] == "running, worker dead" and 0 < row["steps"] < 6400 and row["meta_test"] is None
    assert run_points(grid) == 1, "no grace period to wait for: the dead worker's lock is free"
    assert list(folder.path.glob("progress_before_*.csv")), "the retry resumed from the checkpoint, not from step 0"
    study = grid.open()
    assert [t.state.name for t in study.trials] == ["FAIL", "COMPLETE"]
    assert study.trials[1].user_attrs["run_folder"] == str(folder.path)


def test_a_suspended_worker_keeps_its_point_and_finishes_it(tmp_path):
    """SIGSTOP a worker mid-point, start a second: the second trains nothing; the first, resumed, finishes (exit 0)."""
    first = subprocess.Popen(
        _ablate(tmp_path, "--values", "2", "--seeds", "0", "--budget", "3200", "--heartbeat-interval", "1"),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    grid = _grid(tmp_path, ["2"], [0], 3200, heartbeat_interval=1)
    deadline = time.monotonic() + 120
    while not grid.run_folder("2", 0).checkpoints() and time.monotonic() < deadline and first.poll() is None:
        time.sleep(0.05)
    os.kill(first.pid, signal.SIGSTOP)
    try:
        time.sleep(3)  # longer than any grace period of the 1 s interval
        second = subprocess.run(
            _ablate(tmp_path, "--values", "2", "--seeds", "0", "--budget", "3200", "--heartbeat-interval", "1"),
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert second.returncode == 0, second.stdout + second.stderr
        assert "0 of 1 points complete, 1 running elsewhere; this call ran 0" in second.stdout
        (row,) = point_status(grid)
        assert row["state"] == "running"
    finally:
        os.kill(first.pid, signal.SIGCONT)
    out, _ = first.communicate(timeout=600)
    assert first.returncode == 0, out
    assert [t.state.name for t in grid.open().trials] == ["COMPLETE"]
    assert not list(grid.run_folder("2", 0).path.glob("progress_before_*.csv")), "trained once, never resumed"


def test_a_journal_cut_by_a_kill_in_an_append_stops_no_worker(tmp_path):
    """``truncate -s -7`` of the journal (a worker killed while appending): the next workers and the report go on."""
    grid = ["--values", "1,2", "--seeds", "0", "--budget", "640"]
    assert subprocess.run(_ablate(tmp_path, *grid, "--max-points", "1"), capture_output=True).returncode == 0
    journal = tmp_path / "s.log"
    with open(journal, "r+b") as file:
        file.truncate(journal.stat().st_size - 7)
    for options in ([], ["--status"], ["--report", str(tmp_path / "r.json")]):
        done = subprocess.run(_ablate(tmp_path, *grid, *options), capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
    assert (tmp_path / "s.log.damaged").read_bytes().count(b"\n") == 1, "the cut-off line, set aside once"
    assert [v["seeds"] for v in json.loads((tmp_path / "r.json").read_text())["variants"]] == [[0], [0]]


@pytest.fixture
def full_disk(tmp_path):
    """A 16 MB tmpfs filled to the last byte (a log folder on a full disk); skipped where mounting is not allowed."""
    mount = tmp_path / "full"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(mount)], capture_output=True).returncode:
        pytest.skip("mounting a tmpfs needs CAP_SYS_ADMIN")
    try:
        subprocess.run(["dd", "if=/dev/zero", f"of={mount / 'filler'}", "bs=64k"], capture_output=True)
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


def test_a_log_folder_on_a_full_disk_fails_loudly_and_costs_nothing(tmp_path, full_disk):
    """Every write of the point fails: the worker backs off, exits non-zero naming the error; space freed, it goes on."""
    grid = ["--values", "1", "--seeds", "0", "--budget", "640", "--heartbeat-interval", "1"]
    command = _ablate(tmp_path, *grid)
    command[command.index("--log-folder") + 1] = str(full_disk / "ablations")
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode != 0 and "No space left on device" in done.stderr.splitlines()[-1], done.stderr
    assert "all 4 points this call ran failed" in done.stderr
    status = subprocess.run([*command, "--status"], capture_output=True, text=True)
    assert status.returncode == 0 and "1 point failed with retries used up" in status.stdout
    (full_disk / "filler").unlink()
    retried = subprocess.run([*command, "--retry-failed"], capture_output=True, text=True, timeout=300)
    assert retried.returncode == 0, retried.stderr
    assert "1 of 1 points complete" in retried.stdout


def _until(worker: subprocess.Popen[str], *texts: str) -> None:
    """Read the worker's output until its lines have shown each text, in order."""
    assert worker.stdout is not None
    wanted = list(texts)
    for line in worker.stdout:
        if wanted and wanted[0] in line:
            wanted.pop(0)
        if not wanted:
            return
    raise AssertionError(f"the worker ended before printing {wanted!r}")


def test_a_journal_carried_to_a_fresh_machine_goes_on_with_its_grid(tmp_path):
    """A committed journal on a clean clone: no run folders, one point finished, one running when its machine went."""
    options = ["--values", "1,2", "--seeds", "0", "--budget", "6400"]
    worker = subprocess.Popen(_ablate(tmp_path, *options), stdout=subprocess.PIPE, text=True)
    _until(worker, "held-out meta-test", "training from step 0")  # the first point finished, the second started
    os.kill(worker.pid, signal.SIGKILL)
    worker.wait()
    fresh = tmp_path / "clone"
    fresh.mkdir()
    shutil.copy(tmp_path / "s.log", fresh / "s.log")
    carried = AblationStudy(
        "heads", ENV_ID, study_variants("heads", ["1", "2"]), [0], 6400, str(fresh / "s.log"), fresh / "logs", 640
    )
    assert sorted(row["state"] for row in point_status(carried)) == ["complete", "running, worker dead"]
    assert run_points(carried) == 1, "the dead machine's point is retried; the finished one is not trained again"
    result = report(carried, fresh / "r.json")
    assert [variant["seeds"] for variant in result["variants"]] == [[0], [0]]
    assert len(list((fresh / "logs" / "trmrl").iterdir())) == 1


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
    assert not (machines[2] / "trmrl").exists(), "the report and the retry need no run folder"


def test_a_database_away_longer_than_the_grace_period_costs_no_point(tmp_path, postgres_cluster):
    """PostgreSQL stopped for 4 s under a worker with 1 s heartbeats: it goes on, and nothing is trained twice."""
    postgres = postgres_cluster.url
    worker = subprocess.Popen(
        _ablate(
            tmp_path, "--values", "2", "--seeds", "0", "--budget", "6400", "--heartbeat-interval", "1", "--storage", postgres
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    grid = _grid(tmp_path, ["2"], [0], 6400, heartbeat_interval=1, storage=postgres)
    deadline = time.monotonic() + 120
    while not grid.run_folder("2", 0).checkpoints() and time.monotonic() < deadline and worker.poll() is None:
        time.sleep(0.05)
    postgres_cluster.stop()
    time.sleep(4)
    postgres_cluster.start()
    second = subprocess.run(
        _ablate(
            tmp_path, "--values", "2", "--seeds", "0", "--budget", "6400", "--heartbeat-interval", "1", "--storage", postgres
        ),
        capture_output=True,
        text=True,
        timeout=300,
    )
    out, _ = worker.communicate(timeout=300)
    assert second.returncode == 0 and worker.returncode == 0, out + second.stdout + second.stderr
    states = [t.state for t in grid.open().trials]
    assert TrialState.COMPLETE in states
    assert len(list(grid.run_folder("2", 0).path.glob("progress_before_*.csv"))) <= 1, "never retrained from step 0"


def test_a_worker_whose_trial_was_failed_while_it_was_away_stops_cleanly(tmp_path, monkeypatch, capsys):
    """A database out of reach past the grace period: another machine fails the trial and queues its retry, as
    Optuna's heartbeat check does; this worker must not crash, and the retry takes its finished run folder."""
    from sb3_trmrl.studies import retry_callback

    grid = _grid(tmp_path, ["1"], [0], 1280)
    run = runner.PointObjective._run

    def away(self, trial):
        value = run(self, trial)
        other = grid.open()  # meanwhile, another worker found it stale, failed it and queued its retry
        with contextlib.suppress(RuntimeError):  # the grid sampler stops the study once its grid is spent
            other.tell(trial.number, state=TrialState.FAIL)
        retry_callback()(other, next(t for t in other.get_trials() if t.number == trial.number))
        return value

    monkeypatch.setattr(runner.PointObjective, "_run", away)
    assert run_points(grid, max_points=1) == 1
    assert "was failed as stale while this worker was away" in capsys.readouterr().out
    monkeypatch.undo()
    capsys.readouterr()
    before = grid.run_folder("1", 0).model_path.stat().st_mtime_ns
    assert run_points(grid) == 1, "the retry, which finds the finished run folder"
    assert grid.run_folder("1", 0).model_path.stat().st_mtime_ns == before, "nothing trained again"
    assert [row["state"] for row in point_status(grid)] == ["complete"]
    assert "1 of 1 points complete" in capsys.readouterr().out, "the worker's summary counts as --status does"


def test_a_waiting_worker_takes_over_a_point_whose_worker_dies(tmp_path, monkeypatch, capsys):
    worker = subprocess.Popen(
        _ablate(tmp_path, "--values", "1", "--seeds", "0", "--budget", "64000"), stdout=subprocess.PIPE, text=True
    )
    _until(worker, "training from step 0")
    grid = _grid(tmp_path, ["1"], [0], 64000, heartbeat_interval=1)
    try:
        assert run_points(grid) == 0, "without --wait a worker leaves the running point to its worker"
        assert "1 running elsewhere; this call ran 0" in capsys.readouterr().out
        taken: list[int] = []

        def take(self, trial):  # the point itself is too long for a test: its take-over is what counts
            trial.suggest_categorical("variant", self.grid.labels), trial.suggest_categorical("seed", self.grid.seeds)
            taken.append(trial.number)
            return 0.0

        monkeypatch.setattr(runner.PointObjective, "_run", take)
        looks: list[float] = []

        def sleep(seconds: float) -> None:
            looks.append(seconds)
            assert len(looks) < 50, "the dead worker's point was never taken over"
            if len(looks) == 2:  # its worker dies while this one waits
                os.kill(worker.pid, signal.SIGKILL)
                worker.wait()

        assert run_points(grid, wait=True, sleep=sleep) == 1
    finally:
        worker.kill()
        worker.wait()
    assert "waiting while 1 points run elsewhere" in capsys.readouterr().out and taken == [1]
    assert looks[:2] == [1, 1], "it looks every heartbeat interval"


def test_a_committed_journal_of_the_former_layout_migrates(tmp_path):
    """A journal whose study kept results as ``result <variant> seed <seed>``: one complete trial per point."""
    committed = optuna.load_study(
        study_name=optuna.get_all_study_summaries(make_storage(JOURNAL))[0].study_name, storage=make_storage(JOURNAL)
    )
    result = {**committed.trials[0].user_attrs[RESULT_ATTR], "same_run_as": None}  # a real point's, as it was stored
    old = tmp_path / "old.log"
    study = optuna.create_study(study_name="g", storage=make_storage(old), direction="maximize")
    grid = {"study": "heads", "env_id": ENV_ID, "budget": 1280, "labels": ["1", "2"], "seeds": [0, 1]}
    study.set_user_attr("grid", grid)
    for label, seed in (("1", 0), ("2", 1)):
        study.set_user_attr(f"result {label} seed {seed}", result)
    assert migrate_journal(old, tmp_path / "new.log") == ["g"]
    with pytest.raises(FileExistsError):
        migrate_journal(old, tmp_path / "new.log")
    migrated = optuna.load_study(study_name="g", storage=make_storage(tmp_path / "new.log"))
    assert migrated.user_attrs == {"grid": grid}
    assert [(t.state, t.params) for t in migrated.trials] == [
        (TrialState.COMPLETE, {"variant": "1", "seed": 0}),
        (TrialState.COMPLETE, {"variant": "2", "seed": 1}),
    ]
    assert PointResult.from_dict(migrated.trials[0].user_attrs[RESULT_ATTR]).steps == result["steps"]
    assert migrated.trials[1].value == pytest.approx(PointResult.from_dict(result).score())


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
