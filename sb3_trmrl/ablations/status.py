"""Where each point of an ablation grid stands: its state, steps, speed, worker and meta-test."""

from __future__ import annotations

from typing import Any

import numpy as np
from optuna.trial import TrialState

from sb3_trmrl.ablations.grid import AblationStudy, point_trials
from sb3_trmrl.ablations.results import PROGRESS_ATTR, point_results
from sb3_trmrl.studies import worker_alive

__all__ = ["point_status", "print_status", "seconds_left"]

#: which of a point's trials says where it stands: a finished one, else a live or queued one, else the latest other
_STATE_RANK = {TrialState.COMPLETE: 3, TrialState.RUNNING: 2, TrialState.WAITING: 2}


def point_status(grid: AblationStudy) -> list[dict[str, Any]]:
    """
    Where each (variant, seed) point of the grid stands: its state (``complete``, ``running``, ``queued``, ``failed``,
    ``untried``; ``running, worker dead`` for a trial whose worker's lock is free, which the next worker re-runs;
    on a database, a worker on a machine that shares no file system with this one is failed by its heartbeat), the
    env steps its run has logged, its last training speed, its worker and its held-out meta-test.

    :param grid: the ablation grid
    :return: one dict per point, in grid order
    :raises ValueError: when the storage holds no such study (the status creates nothing)
    """
    from sb3_trmrl.plots import read_progress

    study = grid.load()
    if study is None:
        raise ValueError(
            f"No study {grid.name!r} in {grid.storage!r}: no worker has started this grid (same study, env and --budget)"
        )
    trials = point_trials(study)
    finished = point_results(grid, study)
    names = {TrialState.COMPLETE: "complete", TrialState.RUNNING: "running", TrialState.WAITING: "queued"}
    rows = []
    for label in grid.labels:
        for seed in grid.seeds:
            history = trials.get((label, seed), [])
            latest = max(history, key=lambda trial: (_STATE_RANK.get(trial.state, 0), trial.number), default=None)
            state = "untried" if latest is None else names.get(latest.state, "failed")
            alive = (
                worker_alive(latest, grid.workers_folder, grid.journal, grid.grace)
                if latest is not None and latest.state == TrialState.RUNNING
                else None
            )
            if alive is False:
                state = "running, worker dead"
            result = finished.get((label, seed))
            if result is not None:  # a finished point: what the storage (or its folder) keeps
                state, (done, fps) = "complete", (result.steps[-1], result.fps)
            elif latest is not None and latest.state == TrialState.RUNNING and alive is None:
                line = latest.user_attrs.get(PROGRESS_ATTR, {})  # on another machine: its worker's last progress line
                done, fps = int(line.get("steps", 0)), line.get("fps")
            else:  # a point on its way here (or not started): what its run folder on this machine has logged
                logged, speeds = read_progress(grid.run_folder(label, seed).path, "time/fps")
                done, fps = (int(logged[-1]), float(speeds[-1])) if len(logged) else (0, None)
            rows.append(
                {
                    "variant": label,
                    "seed": seed,
                    "state": state,
                    "steps": done,
                    "fps": fps,
                    "worker": f"{latest.user_attrs.get('host')}:{latest.user_attrs.get('pid')}" if latest else None,
                    "meta_test": None if result is None else result.score(),
                }
            )
    return rows


def print_status(grid: AblationStudy) -> None:
    """
    Print :func:`point_status` as a table, then the env steps left and their cost to one worker at the logged speeds.

    :param grid: the ablation grid
    :raises ValueError: when the storage holds no such study
    """
    from sb3_trmrl.plots import format_env_steps

    rows = point_status(grid)
    print(f"{'variant':<10} {'seed':>4}  {'state':<22} {'env steps':>15} {'steps/s':>8}  {'worker':<24} meta-test")
    for row in rows:
        steps = f"{format_env_steps(row['steps'])} / {format_env_steps(grid.budget)}"
        fps = "" if row["fps"] is None else f"{row['fps']:.0f}"
        worker = row["worker"] if row["state"].startswith("running") else ""
        score = "" if row["meta_test"] is None else f"{row['meta_test']:.4g}"
        print(f"{row['variant']:<10} {row['seed']:>4}  {row['state']:<22} {steps:>15} {fps:>8}  {worker:<24} {score}")
    left = sum(max(0, grid.budget - row["steps"]) for row in rows if row["state"] != "complete")
    seconds = seconds_left(rows, grid.budget)
    hours = "" if seconds is None or not left else f", about {seconds / 3600:.1f} h of one worker at the logged speeds"
    untimed = sorted({row["variant"] for row in rows} - {row["variant"] for row in rows if row["fps"]}, key=grid.labels.index)
    if hours and untimed:
        hours += f" (variant{'s' * (len(untimed) > 1)} {', '.join(untimed)} at the others' mean speed)"
    workers = sum(row["state"] == "running" for row in rows)
    if hours and seconds is not None and workers > 1:
        hours += f"; {seconds / 3600 / workers:.1f} h for the {workers} workers running now"
    done = sum(row["state"] == "complete" for row in rows)
    print(f"{done} of {len(rows)} points complete; {format_env_steps(left)} env steps left{hours}")
    failed = sum(row["state"] == "failed" for row in rows)
    if failed:
        print(f"{failed} point{'s' * (failed > 1)} failed with retries used up: a call with --retry-failed queues them again")


def seconds_left(rows: list[dict[str, Any]], budget: int) -> float | None:
    """
    What the unfinished points of :func:`point_status` cost one worker: each point's steps left at its variant's mean
    logged speed (a variant's cost grows with N or the layers), a variant without one at the mean of all logged speeds.

    >>> rows = [{"variant": "1", "state": "complete", "steps": 100, "fps": 10.0},
    ...         {"variant": "1", "state": "untried", "steps": 0, "fps": None},
    ...         {"variant": "2", "state": "running", "steps": 50, "fps": 5.0},
    ...         {"variant": "3", "state": "untried", "steps": 0, "fps": None}]
    >>> seconds_left(rows, 100)  # 100 / 10 + 50 / 5 + 100 / 7.5
    33.3

    :param rows: the grid's points, as :func:`point_status` gives them
    :param budget: env steps per point
    :return: seconds, or None when no point has logged a speed
    """
    rates: dict[str, list[float]] = {}
    for row in rows:
        if row["fps"]:
            rates.setdefault(row["variant"], []).append(row["fps"])
    if not rates:
        return None
    overall = float(np.mean([rate for values in rates.values() for rate in values]))
    total = sum(
        max(0, budget - row["steps"]) / (float(np.mean(rates[row["variant"]])) if row["variant"] in rates else overall)
        for row in rows
        if row["state"] != "complete"
    )
    return round(total, 1)
