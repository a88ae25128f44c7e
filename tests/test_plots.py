"""sb3_trmrl.plots: what the plots say about the runs they draw."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sb3_trmrl.plots import (
    format_env_steps,
    meta_eval_curve,
    meta_eval_title,
    plot_adaptation,
    pyplot,
    task_scalar,
    training_seconds,
)


def _run(folder: Path, *splits: str) -> Path:
    """A run folder whose ``meta_eval.jsonl`` has one record per split."""
    folder.mkdir()
    lines = [json.dumps({"timesteps": 100 * (k + 1), "split": split}) for k, split in enumerate(splits)]
    (folder / "meta_eval.jsonl").write_text("".join(line + "\n" for line in lines))
    return folder


def test_meta_eval_title_names_the_split(tmp_path: Path) -> None:
    held_out, validated = _run(tmp_path / "test", "test", "test"), _run(tmp_path / "train", "train")
    assert meta_eval_title([held_out]) == "Meta-test (held-out tasks)"
    assert meta_eval_title([validated]) == "Validation (training-distribution tasks)"
    assert meta_eval_title([held_out, validated]) == "Meta-evaluation (held-out or training-distribution tasks)"
    assert meta_eval_title([tmp_path / "no_log"]) == "Meta-test (held-out tasks)"


def test_meta_eval_curve_keeps_the_resumed_evaluations(tmp_path: Path) -> None:
    # evaluated at 100-300, stopped before a checkpoint at 300, resumed from the 100-step checkpoint: 200 and 300 again
    records = [(100, 1.0), (200, 2.0), (300, 3.0), (200, 5.0), (300, 6.0), (400, 7.0)]
    lines = [json.dumps({"timesteps": steps, "returns_per_episode": [value, value]}) for steps, value in records]
    (tmp_path / "meta_eval.jsonl").write_text("".join(line + "\n" for line in lines))
    steps, returns = meta_eval_curve(tmp_path)
    assert steps.tolist() == [100, 200, 300, 400] and returns.tolist() == [1.0, 5.0, 6.0, 7.0]


def test_format_env_steps() -> None:
    assert [format_env_steps(x) for x in (0, 500, 20_000, 800_000, 1_000_000, 1_250_000, 2e7)] == [
        "0",
        "500",
        "20k",
        "800k",
        "1M",
        "1.25M",
        "20M",
    ]


def test_task_scalar_colours_by_what_varies() -> None:
    velocity = [{"task": {"task_index": k, "velocity": 0.5 * k}} for k in range(3)]
    assert task_scalar(velocity) == ("velocity", [0.0, 0.5, 1.0])
    # MetaWorld: no numeric entry but rand_vec; its most varying component (here the goal x, entry 3) colours
    metaworld = [{"task": {"task_index": None, "rand_vec": [0.0, 0.6, 0.02, 0.1 * k, 0.8, 0.01 * k]}} for k in range(3)]
    label, values = task_scalar(metaworld)
    assert label == "rand_vec[3]"
    assert np.allclose(values, [0.0, 0.1, 0.2])
    constant = [{"task": {"task_index": None, "rand_vec": [0.0, 0.6]}} for _ in range(3)]
    assert task_scalar(constant) == ("task index", [0.0, 1.0, 2.0])
    # ML45: rand_vec lengths differ between task classes, so no component is shared: the index colours
    ragged = [{"task": {"rand_vec": [0.1 * k] * (k + 1)}} for k in range(3)]
    assert task_scalar(ragged) == ("task index", [0.0, 1.0, 2.0])


def test_training_seconds_sums_the_resumed_segments(tmp_path: Path) -> None:
    assert training_seconds(tmp_path) is None  # nothing logged
    header = "time/time_elapsed,time/total_timesteps\n"
    (tmp_path / "progress_before_400.csv").write_text(header + "3,200\n7,400\n9,480\n")  # cut after 400: 9 s
    (tmp_path / "progress.csv").write_text(header + "2,600\n5,800\n")
    assert training_seconds(tmp_path) == 14.0


def test_plot_adaptation_keeps_its_legend_off_the_curves(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # three methods whose error bars fill the axes: a legend inside them would hide a curve
    plt = pyplot()
    figures: list[Any] = []
    monkeypatch.setattr(plt, "close", figures.append)
    results = {
        label: {"n_episodes": 6, "returns_per_episode": [mean] * 6, "returns_std_per_episode": [40.0] * 6}
        for label, mean in (("trmrl (3 seeds)", 300.0), ("mlp (2 seeds)", 200.0), ("oracle (2 seeds)", 450.0))
    }
    plot_adaptation(results, tmp_path / "adaptation.png", spread="std over seeds")
    (figure,) = figures
    figure.canvas.draw()
    (axis,) = figure.axes
    legend, frame = axis.get_legend().get_window_extent(), axis.get_window_extent()
    monkeypatch.undo()
    plt.close(figure)
    assert legend.y1 <= frame.y0 and (tmp_path / "adaptation.png").stat().st_size > 0
