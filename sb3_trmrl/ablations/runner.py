"""The grid runner: a worker that trains the unfinished points of an ablation grid, one Optuna trial per point.

The study's ``GridSampler`` picks the points: the study's trials 0 to n - 1 are the grid's n points, in order, so
workers that start together never pick the same one, and a later trial takes a point that no trial has finished or
runs. A dead worker's trial (its :class:`~sb3_trmrl.studies.WorkerLock` free, or its heartbeat stale on a database) is
failed and queued again by :func:`~sb3_trmrl.studies.fail_dead_trials`, and a trial that raises is queued again by
:func:`~sb3_trmrl.studies.retry_callback`, at most three times each, after a back-off. Either way the retry trains
in the point's own run folder (:class:`~sb3_trmrl.points.Point`) and resumes from its newest checkpoint.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState

from sb3_trmrl.ablations.grid import AblationStudy, point_trials
from sb3_trmrl.ablations.results import PROGRESS_ATTR, RESULT_ATTR, PointResult, point_results
from sb3_trmrl.studies import WorkerLock, fail_dead_trials, record_worker, retry_callback, worker_alive

__all__ = ["PointsFailedError", "requeue_failed", "run_points"]


class PointsFailedError(RuntimeError):
    """Points of the grid failed (after their retries): the worker exits non-zero with the reason."""


class DuplicatePointError(RuntimeError):
    """The sampler gave a trial a point that another live trial runs (two workers at one moment): it ends at once."""


def _progress_callback(trial: optuna.Trial, every: int, total: int, prefix: str) -> Any:
    """The point's progress lines, each also recorded on its trial, so that ``--status`` on any machine shows it."""
    from sb3_trmrl.callbacks import ProgressLineCallback

    class PointProgress(ProgressLineCallback):
        def _print(self, steps: int) -> None:
            super()._print(steps)
            _record_progress(trial, steps, self.speed(steps))

    return PointProgress(every, total, prefix)


def _record_progress(trial: optuna.Trial, steps: int, fps: float | None) -> None:
    """Record a point's progress on its trial; a storage error is printed, never raised into training."""
    try:
        trial.set_user_attr(PROGRESS_ATTR, {"steps": steps, "fps": fps, "time": time.time()})
    except Exception as error:  # e.g. a database that is briefly away, or the trial failed while its worker was away
        print(f"ablate: progress of trial {trial.number} not recorded ({type(error).__name__}: {error})", flush=True)


class PointObjective:
    """
    A worker's objective: the trial's point, trained (or resumed, or found finished) and meta-tested; its result is
    recorded on the trial, and the held-out meta-test is the trial's value.

    :param grid: the ablation grid
    :param worker: the lock this worker holds
    :param device: torch device
    """

    def __init__(self, grid: AblationStudy, worker: WorkerLock, device: str = "auto") -> None:
        self.grid, self.worker, self.device = grid, worker, device
        self.errors: list[str] = []
        self.duplicates: list[int] = []  # the trials that found their point run by another live trial
        self.current: int | None = None  # the number of the trial this worker runs now

    def __call__(self, trial: optuna.Trial) -> float:
        self.current = trial.number
        try:
            return self._run(trial)
        except DuplicatePointError as error:  # not a failure of the point: the trial ends, and is not retried
            self.duplicates.append(trial.number)
            print(f"{error}: trial {trial.number} ends", flush=True)
            raise
        except Exception as error:  # Optuna fails the trial (catch=) and the callback queues its retry
            self.errors.append(f"{type(error).__name__}: {error}")
            raise

    def _run(self, trial: optuna.Trial) -> float:
        from sb3_trmrl.points import meta_test_point, train_point

        grid = self.grid
        record_worker(trial, None, self.worker)  # first: until then the trial's worker cannot be told alive
        label = trial.suggest_categorical("variant", grid.labels)
        seed = trial.suggest_categorical("seed", grid.seeds)
        name = f"ablate {grid.study} {grid.env_id}: {label}, seed {seed}"
        others = [t for t in point_trials(trial.study).get((label, seed), []) if t.state == TrialState.RUNNING]
        if any(
            t.number != trial.number and worker_alive(t, grid.workers_folder, grid.journal, grid.grace) is not False
            for t in others
        ):
            raise DuplicatePointError(f"{name}: another live trial runs this point")
        folder = grid.run_folder(label, seed)
        trial.set_user_attr("run_folder", str(folder.path))
        elsewhere = point_results(grid, trial.study).get((label, seed)) if not folder.is_finished() else None
        if elsewhere is not None:  # finished by a worker with its own run folders
            print(f"{name}: finished on another machine, held-out meta-test {elsewhere.score():.4g} (stored)", flush=True)
            trial.set_user_attr(RESULT_ATTR, elsewhere.to_dict())
            return elsewhere.score()
        started = time.monotonic()
        if not folder.is_finished(grid.budget):
            start = max((checkpoint.steps for checkpoint in folder.checkpoints()), default=0)
            print(f"{name}: training from step {start} of {grid.budget}", flush=True)
        train_point(
            grid.point(label, seed),
            grid.log_folder,
            say=lambda text: print(f"{name}: {text}", flush=True),
            save_freq=grid.save_freq,
            progress_bar=False,
            device=self.device,
            verbose=0,
            callback=_progress_callback(trial, grid.save_freq, grid.budget, f"{name}: "),
        )
        score = meta_test_point(folder, self.device)
        print(f"{name}: held-out meta-test {score:.4g} ({time.monotonic() - started:.0f} s)", flush=True)
        result = PointResult.from_run_folder(folder, grid.env_id)
        try:
            if result is not None:
                trial.set_user_attr(RESULT_ATTR, result.to_dict())  # a report anywhere needs no run folder
        except optuna.exceptions.UpdateFinishedTrialError:
            pass  # failed as stale while this worker was away: its retry stores the result (see _run_one_point)
        return score


def _trial(study: optuna.Study, number: int) -> FrozenTrial:
    return next(trial for trial in study.get_trials(deepcopy=True) if trial.number == number)


class _RetryFailed:
    """Optuna's callback: queue again a point whose trial raised (as a dead worker's), at most three times."""

    def __init__(self, objective: PointObjective) -> None:
        self.objective = objective

    def __call__(self, study: optuna.Study, trial: FrozenTrial) -> None:
        duplicate = self.objective.duplicates and self.objective.duplicates[-1] == trial.number
        if trial.state == TrialState.FAIL and not duplicate:
            retry_callback()(study, _trial(study, trial.number))


def _run_one_point(grid: AblationStudy, study: optuna.Study, objective: PointObjective) -> bool:
    """
    One trial of the study: a queued retry, else the sampler's next point.

    :return: whether the point failed
    """
    before = len(objective.errors)
    objective.current = None
    try:
        study.optimize(objective, n_trials=1, catch=(Exception,), callbacks=[_RetryFailed(objective)])
    except KeyboardInterrupt:  # Optuna fails the trial and skips its callbacks: queue it again, as a kill does
        if objective.current is not None and _trial(study, objective.current).state == TrialState.FAIL:
            retry_callback()(study, _trial(study, objective.current))
        raise
    except (ValueError, AssertionError, optuna.exceptions.UpdateFinishedTrialError):
        # Optuna 5.1 reports "Cannot tell a FAIL trial" as an AssertionError: the trial was failed as stale while this
        # worker was away (a database out of reach longer than the grace period); its retry finds the run folder
        if objective.current is None or _trial(study, objective.current).state == TrialState.RUNNING:
            raise
        print(
            f"ablate {grid.study} {grid.env_id}: trial {objective.current} was failed as stale while this worker was"
            " away; its run folder holds what it trained, and its retry takes it from there",
            flush=True,
        )
    return len(objective.errors) > before


def _open_points(grid: AblationStudy, study: optuna.Study) -> tuple[int, int, int]:
    """
    How many points a worker can start (queued retries, and points no trial has tried) and how many run elsewhere.

    :return: (queued, untried, running)
    """
    trials = point_trials(study)
    queued = sum(trial.state == TrialState.WAITING for history in trials.values() for trial in history)
    untried = sum((label, seed) not in trials for label in grid.labels for seed in grid.seeds)
    running = sum(
        any(t.state == TrialState.RUNNING for t in history) and all(t.state != TrialState.COMPLETE for t in history)
        for history in trials.values()
    )
    return queued, untried, running


def requeue_failed(grid: AblationStudy, study: optuna.Study) -> list[tuple[str, int]]:
    """
    Queue again each point whose retries are used up (no trial of it finished, runs or waits, and one failed), as a
    copy of its last trial with a new count of retries; it resumes from the point's newest checkpoint. Run it from
    one worker: two calls at one moment queue a point twice (the second trial then finds the point finished).

    :param grid: the ablation grid
    :param study: its Optuna study
    :return: the points queued again
    """
    queued, trials = [], point_trials(study)
    for label, seed in _failed_points(grid, study):
        last = trials[label, seed][-1]
        system_attrs = {k: v for k, v in last.system_attrs.items() if k not in ("failed_trial", "retry_history")}
        user_attrs = {k: v for k, v in last.user_attrs.items() if k != PROGRESS_ATTR}
        study.add_trial(
            optuna.trial.create_trial(
                state=TrialState.WAITING,
                params=last.params,
                distributions=last.distributions,
                user_attrs=user_attrs,
                system_attrs=system_attrs,
            )
        )
        queued.append((label, seed))
    return queued


def run_points(
    grid: AblationStudy,
    device: str = "auto",
    max_points: int | None = None,
    retry_failed: bool = False,
    wait: bool = False,
    sleep: Callable[[float], None] | None = None,
) -> int:
    """
    Work through the grid's unfinished points until none is left (or ``max_points`` were run).

    :param grid: the ablation grid
    :param device: torch device
    :param max_points: stop after this many points (None: until the grid is done)
    :param retry_failed: first queue again the points whose retries are used up (:func:`requeue_failed`)
    :param wait: with no point left to start, wait while points run on other workers, looking every heartbeat
        interval, and take over any whose worker dies; return once none runs
    :param sleep: how the worker waits (default ``time.sleep``; a test's stand-in)
    :return: the number of points this call ran
    :raises PointsFailedError: when every point this call ran failed (after its retries, each after a back-off of
        1, 2, 4, ... seconds, at most one heartbeat interval), naming the last error
    """
    sleep = sleep or time.sleep
    study = grid.open()
    done, failures, waited = 0, 0, False
    with WorkerLock(grid.workers_folder) as worker:
        objective = PointObjective(grid, worker, device)
        if retry_failed:
            for label, seed in requeue_failed(grid, study):
                print(f"ablate {grid.study} {grid.env_id}: {label}, seed {seed}: queued again", flush=True)
        while max_points is None or done < max_points:
            fail_dead_trials(study, grid.workers_folder, grid.journal, grid.grace)
            queued, untried, running = _open_points(grid, study)
            if not queued and not untried:
                if not (wait and running):
                    break
                if not waited:
                    print(f"ablate {grid.study} {grid.env_id}: waiting while {running} points run elsewhere", flush=True)
                waited = True
                sleep(grid.heartbeat_interval)
                continue
            waited = False
            print(f"ablate {grid.study} {grid.env_id}: {untried} untried, {queued} queued points", flush=True)
            failures = failures + 1 if _run_one_point(grid, study, objective) else 0
            done += 1
            if failures:  # a retry at once would fail the same way: back off
                sleep(min(float(grid.heartbeat_interval), 2.0 ** (failures - 1)))
    complete = len(point_results(grid, study))
    print(
        f"ablate {grid.study} {grid.env_id}: {complete} of {len(grid.labels) * len(grid.seeds)} points complete,"
        f" {_open_points(grid, study)[2]} running elsewhere; this call ran {done}",
        flush=True,
    )
    ran = done - len(objective.duplicates)
    if ran and len(objective.errors) >= ran:
        raise PointsFailedError(f"all {ran} points this call ran failed; the last: {objective.errors[-1]}")
    failed = _failed_points(grid, study)
    if failed:
        last = f"; the last error here: {objective.errors[-1]}" if objective.errors else ""
        names = ", ".join(f"{label}, seed {seed}" for label, seed in failed)
        raise PointsFailedError(
            f"{len(failed)} point{'s' * (len(failed) > 1)} failed with retries used up ({names}){last};"
            " a call with --retry-failed queues them again"
        )
    return done


def _failed_points(grid: AblationStudy, study: optuna.Study) -> list[tuple[str, int]]:
    """The grid's points whose retries are used up: one trial failed, none finished, runs or waits."""
    live = (TrialState.COMPLETE, TrialState.RUNNING, TrialState.WAITING)
    trials = point_trials(study)
    return [
        (label, seed)
        for label in grid.labels
        for seed in grid.seeds
        if (label, seed) in trials and not any(t.state in live for t in trials[label, seed])
    ]
