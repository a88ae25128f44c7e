"""Workers of an ablation grid: each trains or resumes unfinished (variant, seed) points and meta-tests them."""

from __future__ import annotations

import json
import os
import random
import socket
import time
from typing import TYPE_CHECKING

import optuna
from optuna.trial import FrozenTrial, TrialState

from sb3_trmrl.ablations.grid import AblationStudy, check_run_folders, point_trials
from sb3_trmrl.ablations.results import PROGRESS_ATTR, result_key, store_results, stored_result
from sb3_trmrl.ablations.shared_runs import copy_finished_run, remove_unfinished_copy, same_finished_run
from sb3_trmrl.ablations.status import point_status
from sb3_trmrl.studies import fail_stale_trials, record_worker, retry_callback

if TYPE_CHECKING:
    from stable_baselines3.common.callbacks import BaseCallback

__all__ = ["PointsFailedError", "requeue_failed", "run_points"]


class PointsFailedError(RuntimeError):
    """Every point a worker ran failed (a full disk, a bad config): its batch script must see a non-zero exit."""


def _point_states(study: optuna.Study) -> dict[tuple[str, int], list[TrialState]]:
    return {point: [trial.state for trial in trials] for point, trials in point_trials(study).items()}


def _untried_points(grid: AblationStudy, study: optuna.Study) -> list[tuple[str, int]]:
    """
    The points no trial has run, runs or waits for: never tried, or only pruned (a worker that found the point taken
    by a process that then did not finish it), and without a stored result.
    """
    states, stored = _point_states(study), study.user_attrs  # user_attrs: one read (a deep copy of every result)
    return [
        (label, seed)
        for label in grid.labels
        for seed in grid.seeds
        if set(states.get((label, seed), [])) <= {TrialState.PRUNED} and result_key(label, seed) not in stored
    ]


def _progress_callback(trial: optuna.Trial, every: int, total: int, prefix: str) -> BaseCallback:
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
        trial.set_user_attr(PROGRESS_ATTR, {"steps": steps, "fps": fps})
    except Exception as error:  # e.g. a database that is briefly away, or the trial failed by a stale check
        print(f"ablate: progress of trial {trial.number} not recorded ({type(error).__name__}: {error})", flush=True)


def _train_point(grid: AblationStudy, trial: optuna.Trial, device: str) -> float:
    """
    One point: train (or resume) its run, meta-test its final model under the paper's protocol; the trial's value.
    A point that trains what a finished point of another study trained is a copy of that run.
    """
    from sb3_trmrl.checkpoints import find_checkpoints
    from sb3_trmrl.evaluation import META_TEST_PROTOCOLS, MetaEvalResult, evaluate_meta
    from sb3_trmrl.run_folders import RunFolderLock
    from sb3_trmrl.training import METHODS, Run, evaluate_string, train

    frozen = trial.study._storage.get_trial(trial._trial_id)
    if "fixed_params" not in frozen.system_attrs and not frozen.params:  # a trial that no queued point belongs to
        raise optuna.TrialPruned("another worker ran the point this call had queued")
    label = trial.suggest_categorical("variant", grid.labels)
    seed = trial.suggest_categorical("seed", grid.seeds)
    variant = grid.variant(label)
    folder = grid.run_folder(label, seed)
    name = f"ablate {grid.study} {grid.env_id}: {label}, seed {seed}"
    record_worker(trial, folder)
    running = [t.number for t in point_trials(trial.study).get((label, seed), []) if t.state == TrialState.RUNNING]
    if min(running, default=trial.number) < trial.number:  # two workers queued the point at one moment: the older runs it
        raise optuna.TrialPruned(f"{name}: trial {min(running)} runs this point")
    stored = stored_result(trial.study, label, seed)
    if stored is not None and not (folder / "model.zip").exists():  # finished by a worker with its own run folders
        print(f"{name}: finished on another machine, held-out meta-test {stored.score():.4g} (stored)", flush=True)
        return stored.score()
    log_folder = folder.parent.parent  # train() puts the run in <log_folder>/trmrl/<env_id>_<seed>
    started = time.monotonic()
    if not (folder / "model.zip").exists():
        lock = RunFolderLock(folder)
        if not lock.try_acquire():  # another worker took the same point at the same moment: it finishes it
            raise optuna.TrialPruned(f"{folder} is in use by a live process ({lock.holder()})")
        base = {"base": grid.base_id, "conf_file": grid.conf_file} if grid.base_id is not None else {}
        record = {"ablation": {"study": grid.study, "variant": label, **variant.params(), **base}}
        entry = grid.base_entry()
        overrides = {
            "policy_kwargs": {**(evaluate_string(entry.get("policy_kwargs")) or {}), **variant.policy_kwargs},
            "env_kwargs": {**(entry.get("env_kwargs") or {}), **variant.env_kwargs},
        }
        algo = METHODS["trmrl"][0]
        config = {"env_id": grid.env_id, "method": "trmrl", "algo": algo, "seed": seed, "n_timesteps": grid.budget}
        try:
            remove_unfinished_copy(folder)
            checkpoints = find_checkpoints(folder / "checkpoints")
            same = None
            if not checkpoints:
                same = same_finished_run(grid, folder, {**config, "hyperparams": {**entry, **overrides}})
            if same is not None:
                copy_finished_run(same, folder, record, grid.log_folder)
        finally:
            lock.release()
        if same is not None:
            print(f"{name}: the same settings as {same}, copied", flush=True)
        else:
            start = checkpoints[0].steps if checkpoints else 0
            print(f"{name}: training from step {start} of {grid.budget}", flush=True)
            _record_progress(trial, start, None)  # not the progress of an attempt before this one
            train(
                grid.env_id,
                conf_file=grid.conf_file,
                seed=seed,
                n_timesteps=grid.budget,
                log_folder=log_folder,
                save_freq=grid.save_freq,
                resume=bool(checkpoints),
                progress_bar=False,
                device=device,
                verbose=0,
                overrides=overrides if not checkpoints else None,
                extra_config=record,
                callback=_progress_callback(trial, grid.save_freq, grid.budget, f"{name}: "),
            )
    result_path = folder / "meta_test.json"
    if not result_path.exists():
        run = Run.from_folder(folder)
        model = run.load_model(device=device)
        result = evaluate_meta(model, grid.env_id, **META_TEST_PROTOCOLS["paper"].kwargs(), **run.meta_test_kwargs())
        result.save(result_path)
    score = MetaEvalResult.from_dict(json.loads(result_path.read_text())).score()
    store_results(grid, trial.study, [(label, seed)])  # the storage keeps the result: a report anywhere needs no folder
    print(f"{name}: held-out meta-test {score:.4g} ({time.monotonic() - started:.0f} s)", flush=True)
    return score


def _retry_failed(study: optuna.Study, trial: FrozenTrial) -> None:
    """Re-queue a point whose trial raised (as a killed worker's is re-queued), up to ``studies.MAX_RETRY`` times."""
    if trial.state == TrialState.FAIL:
        retry_callback()(study, trial)


#: a point with a trial in one of these states is done, running or queued: nothing to queue again
_LIVE = (TrialState.COMPLETE, TrialState.RUNNING, TrialState.WAITING)


def requeue_failed(grid: AblationStudy, study: optuna.Study) -> list[tuple[str, int]]:
    """
    Queue again each point of the grid whose retries are used up (no trial of it finished, runs or waits, and one
    failed: killed, interrupted or raising more than ``studies.MAX_RETRY`` times), with its user attributes and a new
    count of retries: where its checkpoints are (the same machine, a shared file system), it resumes from the newest.
    Run it from one worker: two calls at the same moment can queue a point twice.

    :param grid: the ablation grid
    :param study: its Optuna study
    :return: the points queued again
    """
    queued, stored = [], study.user_attrs
    for (label, seed), trials in point_trials(study).items():
        ended = [trial for trial in trials if trial.state == TrialState.FAIL]
        if label not in grid.labels or seed not in grid.seeds or not ended or any(t.state in _LIVE for t in trials):
            continue
        if result_key(label, seed) in stored:  # finished, its trial's end not recorded: nothing to re-run
            continue
        user_attrs = {key: value for key, value in ended[-1].user_attrs.items() if key != PROGRESS_ATTR}
        study.enqueue_trial({"variant": label, "seed": seed}, user_attrs=user_attrs)
        queued.append((label, seed))
    return queued


#: picks the untried point a worker queues: not the ``random`` module, which SB3 seeds with each point's seed
_PICK = random.SystemRandom()


def _retry_interrupted(study: optuna.Study) -> None:
    """Queue again this process's newest trial when an interrupt (Ctrl-C) failed it."""
    mine = [
        trial
        for trial in study.get_trials(deepcopy=False, states=(TrialState.FAIL,))
        if trial.user_attrs.get("pid") == os.getpid() and trial.user_attrs.get("host") == socket.gethostname()
    ]
    if mine:
        retry_callback()(study, mine[-1])


def _running_elsewhere(study: optuna.Study) -> int:
    """The points that run on other workers: a RUNNING trial and none COMPLETE (this process runs none now)."""
    states = _point_states(study)
    return sum(TrialState.RUNNING in s and TrialState.COMPLETE not in s for s in states.values())


class _Attempts:
    """A worker's objective: trains a point, and remembers which trial runs now and why its points failed."""

    def __init__(self, grid: AblationStudy, device: str) -> None:
        self.grid, self.device = grid, device
        self.errors: list[str] = []
        self.current: int | None = None  # the number of the trial this worker runs now

    def __call__(self, trial: optuna.Trial) -> float:
        self.current = trial.number
        try:
            return _train_point(self.grid, trial, self.device)
        except optuna.TrialPruned:  # not a failure: another worker runs the point, or the point is not the grid's
            raise
        except Exception as error:  # Optuna fails the trial (catch=) and its callback queues the retry
            self.errors.append(f"{type(error).__name__}: {error}")
            raise


def _run_one_point(grid: AblationStudy, study: optuna.Study, attempts: _Attempts) -> bool:
    """
    One trial of the study (a queued point), its failures caught and retried by Optuna's callback.

    :return: whether the point failed
    """
    before = len(attempts.errors)
    try:
        study.optimize(attempts, n_trials=1, catch=(Exception,), callbacks=[_retry_failed])
    except KeyboardInterrupt:  # Optuna fails the trial and skips its callbacks: queue it again, as a kill does
        _retry_interrupted(study)
        raise
    except (ValueError, AssertionError):  # Optuna 5.1 hides "Cannot tell a FAIL trial" behind an assert
        ended = [t for t in study.get_trials(deepcopy=False) if t.number == attempts.current and t.state != TrialState.RUNNING]
        if not ended:
            raise
        print(
            f"ablate {grid.study} {grid.env_id}: trial {ended[0].number} was failed as stale while this worker was"
            " away (suspended, or cut from the storage); its run folder holds what it trained, and its retry takes"
            " it from there",
            flush=True,
        )
    return len(attempts.errors) > before


def run_points(
    grid: AblationStudy,
    device: str = "auto",
    max_points: int | None = None,
    retry_failed: bool = False,
    wait: bool = False,
) -> int:
    """
    Work through the grid's unfinished points until none is left (or ``max_points`` were run): queued points first
    (retries of killed or failed points, points queued by hand with ``enqueue_trial``), then an untried point at
    random, which this call queues (so that Optuna's ``GridSampler`` never picks a point a queued trial has run).

    :param grid: the ablation grid
    :param device: torch device
    :param max_points: stop after this many points (None: until the grid is done)
    :param retry_failed: first queue again the points whose retries are used up (:func:`requeue_failed`)
    :param wait: with no point left to start, wait while points run on other workers, checking every heartbeat
        interval, and run any whose worker dies (its heartbeat goes stale); return once none runs. Without it a
        worker returns at once, and a point whose worker dies after that waits for the next call.
    :return: the number of points this call ran
    :raises PointsFailedError: when every point this call ran failed (after its retries, each after a back-off of
        1, 2, 4, ... seconds, at most one heartbeat interval), naming the last error
    """
    check_run_folders(grid)
    study = grid.open()
    store_results(grid, study)  # points that finished before results were stored
    if retry_failed:
        fail_stale_trials(study)  # a dead worker's point with retries left is queued by its retry callback
        for label, seed in requeue_failed(grid, study):
            print(f"ablate {grid.study} {grid.env_id}: {label}, seed {seed}: queued again", flush=True)
    done, waited, failures = 0, False, 0
    attempts = _Attempts(grid, device)
    while max_points is None or done < max_points:
        fail_stale_trials(study)  # a dead worker's point is queued again before the grid is read
        waiting = study.get_trials(deepcopy=False, states=(TrialState.WAITING,))
        untried = _untried_points(grid, study)
        if not waiting and not untried:
            running = _running_elsewhere(study) if wait else 0
            if not running:
                break
            if not waited:
                print(f"ablate {grid.study} {grid.env_id}: waiting while {running} points run on other workers", flush=True)
            waited = True
            time.sleep(grid.heartbeat_interval)  # a dead worker's point is stale after two intervals without a beat
            continue
        waited = False
        print(f"ablate {grid.study} {grid.env_id}: {len(untried)} untried, {len(waiting)} queued points", flush=True)
        if not waiting:  # queue an untried point, picked at random so that workers starting together differ
            label, seed = _PICK.choice(untried)
            study.enqueue_trial({"variant": label, "seed": seed})
        failed = _run_one_point(grid, study, attempts)
        done += 1
        failures = failures + 1 if failed else 0
        if failures:  # a retry at once would fail the same way: back off
            time.sleep(min(float(grid.heartbeat_interval), 2.0 ** (failures - 1)))
    complete = sum(row["state"] == "complete" for row in point_status(grid))  # as --status counts them
    print(
        f"ablate {grid.study} {grid.env_id}: {complete} of {len(grid.labels) * len(grid.seeds)} points complete,"
        f" {_running_elsewhere(study)} running on other workers; this call ran {done}",
        flush=True,
    )
    if done and len(attempts.errors) >= done:
        raise PointsFailedError(f"all {done} points this call ran failed; the last: {attempts.errors[-1]}")
    return done
