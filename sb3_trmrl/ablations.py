"""The paper's ablation studies (Melo 2022, Appendix D) as grid studies that many machines share.

``sb3-trmrl ablate STUDY ENV_ID`` works through the unfinished (variant, seed) points of a study's grid on a
fault-tolerant Optuna study (:mod:`sb3_trmrl.studies`): start it on several machines with one shared storage and they
share the grid; a killed worker's point is re-run by the next worker and resumes from its last checkpoint. Each point
is an ordinary run folder (``sb3-trmrl evaluate`` / ``plot`` read it). ``--report OUT.json`` writes the finished
points' learning curves (mean and 95 % bootstrap interval over seeds) and held-out meta-tests, and ``OUT.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import shutil
import socket
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import torch as th
import yaml
from optuna.trial import FrozenTrial, TrialState

from sb3_trmrl.studies import DEFAULT_HEARTBEAT_INTERVAL, fail_stale_trials, make_storage, record_worker, retry_callback
from sb3_trmrl.utils import check_choice

__all__ = ["STUDIES", "AblationStudy", "Variant", "main", "point_status", "report", "run_points", "study_variants"]

#: study -> (the paper's values, what they set)
STUDIES: dict[str, tuple[tuple[str, ...], str]] = {
    "tfixup": (("tfixup", "post_ln", "pre_ln", "none"), "initialisation and normalisation (Appendix D.1)"),
    "window": (("1", "5", "10", "25", "50"), "working-memory length N, env kwarg n_transitions (Appendix D.2)"),
    "layers": (("1", "4", "8", "12"), "encoder layers, policy kwarg n_layers (Appendix D.3)"),
    "heads": (("1", "2", "4", "8"), "attention heads, policy kwarg n_heads (Appendix D.4; must divide d_model)"),
}
#: the tfixup study's variants: T-Fixup without LayerNorm (the paper's), standard Xavier init with post- or pre-LN,
#: and standard init without any normalisation
_TFIXUP_VARIANTS: dict[str, dict[str, Any]] = {
    "tfixup": {"tfixup": True, "layer_norm": None},
    "post_ln": {"tfixup": False, "layer_norm": "post"},
    "pre_ln": {"tfixup": False, "layer_norm": "pre"},
    "none": {"tfixup": False, "layer_norm": None},
}


@dataclass(frozen=True)
class Variant:
    """
    One line of an ablation figure.

    :param label: its name (a value of ``--values``)
    :param policy_kwargs: entries merged into the config entry's ``policy_kwargs``
    :param env_kwargs: entries merged into the config entry's ``env_kwargs``
    """

    label: str
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def params(self) -> dict[str, Any]:
        """What the variant changes, as the report records it."""
        return {
            **({"policy_kwargs": self.policy_kwargs} if self.policy_kwargs else {}),
            **({"env_kwargs": self.env_kwargs} if self.env_kwargs else {}),
        }


def _positive_ints(study: str, values: Sequence[str]) -> list[int]:
    numbers = []
    for value in values:
        try:
            number = int(value)
        except ValueError:
            number = 0
        if number < 1:
            raise ValueError(f"{study} values must be whole numbers >= 1, got {value!r}")
        numbers.append(number)
    return numbers


def study_variants(study: str, values: Sequence[str] | None = None, d_model: int | None = None) -> list[Variant]:
    """
    The variants of an ablation study.

    >>> [variant.label for variant in study_variants("layers")]
    ['1', '4', '8', '12']
    >>> study_variants("window", ["5"])[0].env_kwargs
    {'n_transitions': 5}

    :param study: one of :data:`STUDIES`
    :param values: the variants (default: the study's values in :data:`STUDIES`)
    :param d_model: the base architecture's d_model, to refuse head counts that do not divide it
    :raises ValueError: naming the bad study or value and the allowed ones
    """
    check_choice("study", study, tuple(STUDIES))
    values = list(values) if values else list(STUDIES[study][0])
    if len(set(values)) != len(values):
        raise ValueError(f"--values lists a variant twice: {values!r}")
    if study == "tfixup":
        for value in values:
            check_choice("tfixup variant", value, tuple(_TFIXUP_VARIANTS))
        return [Variant(value, policy_kwargs=dict(_TFIXUP_VARIANTS[value])) for value in values]
    numbers = _positive_ints(study, values)
    if study == "window":
        return [Variant(str(n), env_kwargs={"n_transitions": n}) for n in numbers]
    if study == "layers":
        return [Variant(str(n), policy_kwargs={"n_layers": n}) for n in numbers]
    if d_model is not None:
        bad = [n for n in numbers if d_model % n]
        if bad:
            raise ValueError(f"heads values {bad!r} do not divide the base architecture's d_model {d_model}")
    return [Variant(str(n), policy_kwargs={"n_heads": n}) for n in numbers]


@dataclass
class AblationStudy:
    """
    An ablation grid: variants × seeds of one env at one budget, its storage and where its run folders live.

    :param study: one of :data:`STUDIES`
    :param env_id: the env id
    :param variants: the variants (:func:`study_variants`)
    :param seeds: the seeds of every variant
    :param budget: env steps per run
    :param storage: the study storage (a ``.log`` journal file, ``postgresql://…``, ``sqlite:///…``)
    :param log_folder: the root of the run folders: ``<log_folder>/<study>_<env_id>/<variant>/trmrl/<env_id>_<seed>``
    :param save_freq: checkpoint interval of each run (env steps)
    :param heartbeat_interval: seconds between a worker's heartbeats
    :param study_name: the Optuna study's name (default ``ablate-<study>-<env_id>-<budget>``)
    """

    study: str
    env_id: str
    variants: list[Variant]
    seeds: list[int]
    budget: int
    storage: str
    log_folder: Path = Path("logs/ablations")
    save_freq: int = 50_000
    heartbeat_interval: int = DEFAULT_HEARTBEAT_INTERVAL
    study_name: str | None = None

    def __post_init__(self) -> None:
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"--seeds must list distinct seeds, got {self.seeds!r}")
        if not (isinstance(self.budget, int) and self.budget > 0):
            raise ValueError(f"--budget must be a positive number of env steps, got {self.budget!r}")
        self.log_folder = Path(self.log_folder)
        self.name = self.study_name or f"ablate-{self.study}-{self.env_id}-{self.budget}"

    @property
    def labels(self) -> list[str]:
        return [variant.label for variant in self.variants]

    def variant(self, label: str) -> Variant:
        return next(variant for variant in self.variants if variant.label == label)

    def run_folder(self, label: str, seed: int) -> Path:
        """The run folder of one point."""
        return self.log_folder / f"{self.study}_{self.env_id}" / label / "trmrl" / f"{self.env_id}_{seed}"

    def open(self) -> optuna.Study:
        """The Optuna study (created on first use); a worker with another grid for the same name is refused."""
        grid = {"study": self.study, "env_id": self.env_id, "budget": self.budget, "labels": self.labels, "seeds": self.seeds}
        study = optuna.create_study(
            study_name=self.name,
            storage=make_storage(self.storage, self.heartbeat_interval),
            direction="maximize",
            sampler=optuna.samplers.GridSampler({"variant": self.labels, "seed": self.seeds}, seed=0),
            load_if_exists=True,
        )
        saved = study.user_attrs.get("grid")
        if saved is None:
            study.set_user_attr("grid", grid)
        elif saved != grid:
            raise ValueError(
                f"The study {self.name!r} in {self.storage!r} holds another grid: {saved!r}; this call's: {grid!r}"
            )
        return study


def _point_states(study: optuna.Study) -> dict[tuple[str, int], list[TrialState]]:
    states: dict[tuple[str, int], list[TrialState]] = {}
    for trial in study.get_trials(deepcopy=False):
        if "variant" in trial.params and "seed" in trial.params:
            states.setdefault((trial.params["variant"], trial.params["seed"]), []).append(trial.state)
    return states


def _untried_points(grid: AblationStudy, study: optuna.Study) -> list[tuple[str, int]]:
    states = _point_states(study)
    return [(label, seed) for label in grid.labels for seed in grid.seeds if (label, seed) not in states]


def _saved_config(folder: Path) -> dict[str, Any]:
    """A run folder's ``config.yml`` ({} when it has none)."""
    path = folder / "config.yml"
    return (yaml.safe_load(path.read_text()) or {}) if path.exists() else {}


def _settings(config: dict[str, Any]) -> Any:
    """What a run trains, from its ``config.yml`` content: defaults, presets and registered env kwargs filled in."""
    from sb3_trmrl.envs import effective_env_kwargs
    from sb3_trmrl.policies import effective_policy_kwargs
    from sb3_trmrl.training import evaluate_string

    hyperparams = dict(config["hyperparams"])
    hyperparams["policy_kwargs"] = effective_policy_kwargs(evaluate_string(hyperparams.get("policy_kwargs")) or {})
    hyperparams["env_kwargs"] = effective_env_kwargs(config["env_id"], hyperparams.get("env_kwargs") or {})
    settings = {key: config[key] for key in ("env_id", "method", "algo", "seed", "n_timesteps")}
    return json.loads(json.dumps({**settings, "hyperparams": hyperparams}, default=str))  # tuples as lists


def _same_finished_run(grid: AblationStudy, folder: Path, config: dict[str, Any]) -> Path | None:
    """
    A finished point of any study in ``grid.log_folder`` that trains what ``config`` trains (the base architecture is
    a variant of several studies: 8 heads, N = 5 and T-Fixup are the same run), or None.
    """
    from sb3_trmrl.evaluation import MetaEvalResult

    wanted = _settings(config)
    pattern = f"*_{grid.env_id}/*/trmrl/{folder.name}"
    for candidate in sorted(grid.log_folder.glob(pattern)):
        if candidate == folder or not all((candidate / name).exists() for name in ("model.zip", "meta_test.json")):
            continue
        try:
            saved = _saved_config(candidate)
            same = not saved.get("same_run_as") and _settings(saved) == wanted
            if same:
                MetaEvalResult.from_dict(json.loads((candidate / "meta_test.json").read_text()))
        except Exception as error:  # a foreign or damaged folder is no source, and stops no point
            print(f"ablate: {candidate} is not a run to copy ({type(error).__name__}: {error}); skipped", flush=True)
            continue
        if same:
            return candidate
    return None


def _copy_finished_run(source: Path, folder: Path, record: dict[str, Any], log_folder: Path) -> None:
    """
    Copy a finished run into ``folder`` (held by the caller's lock) without its checkpoints, with the files' times:
    its model last and its meta-test after it, each written atomically, so a kill mid-copy leaves a point that is
    copied again or re-tested. ``config.yml`` records the source as ``same_run_as``, relative to ``log_folder``.
    """
    from sb3_trmrl.checkpoints import write_atomically

    def copy(path: Path) -> None:
        target = folder / path.relative_to(source)
        with open(path, "rb") as original:
            write_atomically(target, lambda file: shutil.copyfileobj(original, file))
        shutil.copystat(path, target)  # the progress segments' times order them (plots.read_progress)

    last = ("model.zip", "meta_test.json")
    for path in sorted(source.rglob("*")):
        parts = path.relative_to(source).parts
        if path.is_file() and parts[0] not in ("checkpoints", ".lock", *last) and not path.name.startswith("."):
            copy(path)
    config = _saved_config(source)
    config.update(record, same_run_as=source.relative_to(log_folder).as_posix())
    write_atomically(folder / "config.yml", lambda file: file.write(yaml.safe_dump(config).encode()))
    for name in last:
        copy(source / name)


def _remove_unfinished_copy(folder: Path) -> None:
    """Empty ``folder`` (but its lock) when it holds a copy cut before its model: what it holds belongs to no run."""
    if (folder / "model.zip").exists() or not _saved_config(folder).get("same_run_as"):
        return
    for path in folder.iterdir():
        if path.name != ".lock":
            shutil.rmtree(path) if path.is_dir() else path.unlink()


def _check_budgets(grid: AblationStudy) -> None:
    """Refuse a grid whose run folders hold runs of another budget (the folders' paths do not name the budget)."""
    for label in grid.labels:
        for seed in grid.seeds:
            folder = grid.run_folder(label, seed)
            saved = _saved_config(folder).get("n_timesteps")
            if saved is not None and int(saved) != grid.budget:
                raise ValueError(
                    f"{folder} holds a run of {int(saved)} env steps, not this grid's --budget {grid.budget}:"
                    " give each budget its own --log-folder"
                )


def _train_point(grid: AblationStudy, trial: optuna.Trial, device: str) -> float:
    """
    One point: train (or resume) its run, meta-test its final model under the paper's protocol; the trial's value.
    A point that trains what a finished point of another study trained is a copy of that run.
    """
    from sb3_trmrl.checkpoints import find_checkpoints
    from sb3_trmrl.evaluation import META_TEST_PROTOCOLS, MetaEvalResult, evaluate_meta
    from sb3_trmrl.run_folders import RunFolderLock
    from sb3_trmrl.training import CONFIG_DIR, METHODS, Run, evaluate_string, load_hyperparams, train

    label = trial.suggest_categorical("variant", grid.labels)
    seed = trial.suggest_categorical("seed", grid.seeds)
    variant = grid.variant(label)
    folder = grid.run_folder(label, seed)
    name = f"ablate {grid.study} {grid.env_id}: {label}, seed {seed}"
    record_worker(trial, folder)
    log_folder = folder.parent.parent  # train() puts the run in <log_folder>/trmrl/<env_id>_<seed>
    started = time.monotonic()
    if not (folder / "model.zip").exists():
        lock = RunFolderLock(folder)
        if not lock.try_acquire():  # another worker took the same point at the same moment: it finishes it
            raise optuna.TrialPruned(f"{folder} is in use by a live process ({lock.holder()})")
        record = {"ablation": {"study": grid.study, "variant": label, **variant.params()}}
        entry = load_hyperparams(CONFIG_DIR / METHODS["trmrl"][1], grid.env_id)
        overrides = {
            "policy_kwargs": {**(evaluate_string(entry.get("policy_kwargs")) or {}), **variant.policy_kwargs},
            "env_kwargs": {**(entry.get("env_kwargs") or {}), **variant.env_kwargs},
        }
        algo = METHODS["trmrl"][0]
        config = {"env_id": grid.env_id, "method": "trmrl", "algo": algo, "seed": seed, "n_timesteps": grid.budget}
        try:
            _remove_unfinished_copy(folder)
            checkpoints = find_checkpoints(folder / "checkpoints")
            same = None
            if not checkpoints:
                same = _same_finished_run(grid, folder, {**config, "hyperparams": {**entry, **overrides}})
            if same is not None:
                _copy_finished_run(same, folder, record, grid.log_folder)
        finally:
            lock.release()
        if same is not None:
            print(f"{name}: the same settings as {same}, copied", flush=True)
        else:
            print(f"{name}: training from step {checkpoints[0].steps if checkpoints else 0} of {grid.budget}", flush=True)
            train(
                grid.env_id,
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
            )
    result_path = folder / "meta_test.json"
    if not result_path.exists():
        run = Run.from_folder(folder)
        model = run.load_model(device=device)
        result = evaluate_meta(model, grid.env_id, **META_TEST_PROTOCOLS["paper"].kwargs(), **run.meta_test_kwargs())
        result.save(result_path)
    score = MetaEvalResult.from_dict(json.loads(result_path.read_text())).score()
    print(f"{name}: held-out meta-test {score:.4g} ({time.monotonic() - started:.0f} s)", flush=True)
    return score


def _retry_failed(study: optuna.Study, trial: FrozenTrial) -> None:
    """Re-queue a point whose trial raised (as a killed worker's is re-queued), up to ``studies.MAX_RETRY`` times."""
    if trial.state == TrialState.FAIL:
        retry_callback()(study, trial)


def run_points(grid: AblationStudy, device: str = "auto", max_points: int | None = None) -> int:
    """
    Work through the grid's unfinished points until none is left (or ``max_points`` were run): queued retries of
    killed or failed points first, then untried points (Optuna's ``GridSampler`` picks them).

    :param grid: the ablation grid
    :param device: torch device
    :param max_points: stop after this many points (None: until the grid is done)
    :return: the number of points this call ran
    """
    _check_budgets(grid)
    study = grid.open()
    done = 0
    while max_points is None or done < max_points:
        fail_stale_trials(study)  # a dead worker's point is queued again before the grid is read
        waiting = study.get_trials(deepcopy=False, states=(TrialState.WAITING,))
        untried = _untried_points(grid, study)
        if not waiting and not untried:
            break
        print(f"ablate {grid.study} {grid.env_id}: {len(untried)} untried, {len(waiting)} queued points", flush=True)
        study.optimize(
            lambda trial: _train_point(grid, trial, device),
            n_trials=1,
            catch=(Exception,),
            callbacks=[_retry_failed],
        )
        done += 1
    states = _point_states(study)
    running = sum(TrialState.RUNNING in s and TrialState.COMPLETE not in s for s in states.values())
    complete = sum(TrialState.COMPLETE in s for s in states.values())
    print(
        f"ablate {grid.study} {grid.env_id}: {complete} of {len(grid.labels) * len(grid.seeds)} points complete,"
        f" {running} running on other workers; this call ran {done}",
        flush=True,
    )
    return done


def _worker_alive(trial: FrozenTrial) -> bool | None:
    """Whether a running trial's worker process lives (None when it runs on another host)."""
    if trial.user_attrs.get("host") != socket.gethostname() or "pid" not in trial.user_attrs:
        return None
    try:
        os.kill(int(trial.user_attrs["pid"]), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


#: which of a point's trials says where it stands: a finished one, else a live or queued one, else the latest other
#: (a pruned trial is a worker that found the point taken by another)
_STATE_RANK = {TrialState.COMPLETE: 3, TrialState.RUNNING: 2, TrialState.WAITING: 2}


def point_status(grid: AblationStudy) -> list[dict[str, Any]]:
    """
    Where each (variant, seed) point of the grid stands: its state (``complete``, ``running``, ``queued``, ``failed``,
    ``untried``; ``running, worker dead`` for a killed worker on this host, which the next worker re-runs), the env
    steps its run has logged, its last training speed, its worker and its held-out meta-test.

    :param grid: the ablation grid
    :return: one dict per point, in grid order
    :raises ValueError: when the storage holds no such study (the status creates nothing)
    """
    from sb3_trmrl.evaluation import MetaEvalResult
    from sb3_trmrl.plots import read_progress

    try:
        study = optuna.load_study(study_name=grid.name, storage=make_storage(grid.storage, grid.heartbeat_interval))
    except KeyError:
        raise ValueError(
            f"No study {grid.name!r} in {grid.storage!r}: no worker has started this grid (same study, env and --budget)"
        ) from None
    trials: dict[tuple[str, int], list[FrozenTrial]] = {}
    for trial in study.get_trials(deepcopy=False):
        if "variant" in trial.params and "seed" in trial.params:
            trials.setdefault((trial.params["variant"], trial.params["seed"]), []).append(trial)
    names = {TrialState.COMPLETE: "complete", TrialState.RUNNING: "running", TrialState.WAITING: "queued"}
    rows = []
    for label in grid.labels:
        for seed in grid.seeds:
            folder = grid.run_folder(label, seed)
            history = trials.get((label, seed), [])
            latest = max(history, key=lambda trial: (_STATE_RANK.get(trial.state, 0), trial.number), default=None)
            state = "untried" if latest is None else names.get(latest.state, "failed")
            if latest is not None and latest.state == TrialState.RUNNING and _worker_alive(latest) is False:
                state = "running, worker dead"
            steps, fps = read_progress(folder, "time/fps")
            result = folder / "meta_test.json"
            rows.append(
                {
                    "variant": label,
                    "seed": seed,
                    "state": state,
                    "steps": int(steps[-1]) if len(steps) else 0,
                    "fps": float(fps[-1]) if len(fps) else None,
                    "worker": f"{latest.user_attrs.get('host')}:{latest.user_attrs.get('pid')}" if latest else None,
                    "meta_test": (
                        MetaEvalResult.from_dict(json.loads(result.read_text())).score() if result.exists() else None
                    ),
                }
            )
    return rows


def _print_status(grid: AblationStudy) -> None:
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
    rates = [row["fps"] for row in rows if row["fps"]]
    hours = f", about {left / np.mean(rates) / 3600:.1f} h of one worker at the logged speeds" if rates and left else ""
    done = sum(row["state"] == "complete" for row in rows)
    print(f"{done} of {len(rows)} points complete; {format_env_steps(left)} env steps left{hours}")


def _bootstrap_interval(values: np.ndarray, n_resamples: int = 2000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """95 % percentile-bootstrap interval of the mean over seeds (axis 0), per column."""
    generator = np.random.default_rng(seed)
    picks = generator.integers(0, len(values), size=(n_resamples, len(values)))
    means = values[picks].mean(axis=1)  # (n_resamples, n_points)
    return np.percentile(means, 2.5, axis=0), np.percentile(means, 97.5, axis=0)


def _mean_and_interval(values: list[float]) -> dict[str, Any]:
    """The mean over seeds and its 95 % bootstrap interval (None below two seeds: one seed has no spread to show)."""
    if not values:
        return {"mean": None, "interval": None}
    if len(values) < 2:
        return {"mean": round(float(values[0]), 6), "interval": None}
    low, high = _bootstrap_interval(np.array(values, dtype=float)[:, None])
    return {"mean": round(float(np.mean(values)), 6), "interval": [round(float(low[0]), 6), round(float(high[0]), 6)]}


def _separated(variants: list[dict[str, Any]], quantity: str) -> list[list[str]]:
    """
    The pairs ``[a, b]`` of variants whose 95 % bootstrap intervals of ``quantity`` do not overlap, ``a`` above ``b``
    (variants with fewer than two seeds have no interval and are in no pair).

    >>> variants = [{"label": label, "summary": {"final": {"interval": interval}}}
    ...             for label, interval in (("x", [1, 2]), ("y", [3, 4]), ("z", [1.5, 3.5]), ("w", None))]
    >>> _separated(variants, "final")
    [['y', 'x']]
    """
    intervals = {v["label"]: v["summary"][quantity]["interval"] for v in variants if v["summary"][quantity]["interval"]}
    return [[a, b] for a, (low, _) in intervals.items() for b, (_, high) in intervals.items() if low > high]


def report(
    grid: AblationStudy, output: str | Path, n_points: int = 50, references: dict[str, float] | None = None
) -> dict[str, Any]:
    """
    ``OUT.json`` and ``OUT.png`` from the finished points: per variant, the meta-training curve of each seed on a common
    grid of env steps, and the held-out meta-test of each seed's final model (the paper's protocol). The figure's
    left panel draws the curves (mean over seeds, 95 % bootstrap band), its right panel each seed's meta-test with
    the ``references`` as grey dashed, dotted or dash-dotted lines.

    :param grid: the ablation grid
    :param output: the JSON path (the PNG goes beside it)
    :param n_points: points of the common step grid
    :param references: label -> meta-test score of a reference (a memoryless policy, an oracle), drawn on the
        meta-test panel and recorded in the JSON
    :return: the report
    """
    from sb3_trmrl.evaluation import MetaEvalResult
    from sb3_trmrl.plots import read_progress

    _check_budgets(grid)
    output = Path(output)
    metaworld = "ML1" in grid.env_id or "ML45" in grid.env_id
    key = "rollout/success_rate" if metaworld else "rollout/ep_rew_mean"
    finished: dict[str, list[tuple[int, tuple[np.ndarray, np.ndarray], float]]] = {}
    copies: dict[str, dict[int, str]] = {}
    for variant in grid.variants:
        for seed in grid.seeds:
            folder = grid.run_folder(variant.label, seed)
            if not (folder / "model.zip").exists() or not (folder / "meta_test.json").exists():
                continue
            curve = read_progress(folder, key)
            if not len(curve[0]):
                continue
            final = MetaEvalResult.from_dict(json.loads((folder / "meta_test.json").read_text()))
            finished.setdefault(variant.label, []).append((seed, curve, round(final.score(), 6)))
            source = _saved_config(folder).get("same_run_as")
            if source:
                copies.setdefault(variant.label, {})[seed] = source
    # one grid of env steps for every line, from the first step that every run has logged (its first update)
    first = max([int(curve[0][0]) for points in finished.values() for _, curve, _ in points], default=grid.budget)
    steps = np.unique(np.linspace(first, grid.budget, n_points).round().astype(int))
    variants = []
    for variant in grid.variants:
        points = finished.get(variant.label, [])
        curves = [np.interp(steps, *curve).round(6) for _, curve, _ in points]
        finals = [final for _, _, final in points]
        ends = [round(float(curve[steps >= 0.9 * grid.budget].mean()), 6) for curve in curves]
        variants.append(
            {
                "label": variant.label,
                "params": variant.params(),
                "seeds": [seed for seed, _, _ in points],
                "steps": steps.tolist(),
                "curves": [curve.tolist() for curve in curves],
                "final": finals,
                "end_of_training": ends,
                "summary": {"final": _mean_and_interval(finals), "end_of_training": _mean_and_interval(ends)},
                "same_run_as": copies.get(variant.label, {}),
            }
        )
    result = {
        "study": grid.study,
        "env_id": grid.env_id,
        "budget_steps": grid.budget,
        "metric": (
            f"meta-training {'success rate' if metaworld else 'return per trial'} on training tasks ({key}, mean over the"
            " last 100 trials); final: held-out meta-test of the final model, 20 tasks x 6 episodes, mean over episodes;"
            " end_of_training: the curve's mean over the last 10 % of the budget; summary: mean over seeds and its 95 %"
            " bootstrap interval; separated: pairs [a, b] whose intervals do not overlap, a above b"
        ),
        "variants": variants,
        "separated": {quantity: _separated(variants, quantity) for quantity in ("final", "end_of_training")},
        "references": dict(references or {}),
        "command": shlex.join(["sb3-trmrl", "ablate", *sys.argv[2:]] if sys.argv[1:2] == ["ablate"] else sys.argv),
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor(),
            "torch": th.__version__,
            "threads": th.get_num_threads(),
        },
    }
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps(result, indent=2))
    _plot_report(result, output.with_suffix(".png"), metaworld)
    return result


def _plot_report(result: dict[str, Any], output: Path, metaworld: bool) -> None:
    """The report's figure: meta-training curves on the left, each seed's held-out meta-test on the right."""
    from sb3_trmrl.plots import pyplot, set_env_steps_axis

    plt = pyplot()
    figure, (curves, finals) = plt.subplots(1, 2, figsize=(10, 4.5), gridspec_kw={"width_ratios": [2.2, 1]})
    labels = []
    for index, entry in enumerate(result["variants"]):
        color = f"C{index % 10}"
        labels.append(entry["label"])
        if entry["curves"]:
            values = np.array(entry["curves"])
            seeds = f"{len(values)} seed{'s' * (len(values) != 1)}"
            curves.plot(entry["steps"], values.mean(axis=0), color=color, label=f"{entry['label']} ({seeds})")
            if len(values) > 1:
                low, high = _bootstrap_interval(values)
                curves.fill_between(entry["steps"], low, high, color=color, alpha=0.2)
        if entry["final"]:
            finals.scatter([index] * len(entry["final"]), entry["final"], color=color, alpha=0.6, s=18)
            finals.plot([index - 0.3, index + 0.3], [np.mean(entry["final"])] * 2, color=color, linewidth=2)
    for number, (label, value) in enumerate(result["references"].items()):
        finals.axhline(value, color="0.4", linestyle=("--", ":", "-.")[number % 3], linewidth=1, label=label)
    metric = "success rate" if metaworld else "return per trial"
    curves.set(
        title=f"{result['study']} ablation on {result['env_id']}: meta-training\nmean over seeds, band: 95 % bootstrap",
        ylabel=f"training {metric}",
    )
    set_env_steps_axis(curves)
    finals.set(
        title="held-out meta-test of the final models\ndots: seeds, bars: mean",
        ylabel="success rate" if metaworld else "return per episode",
        xticks=range(len(labels)),
        xticklabels=labels,
        xlim=(-0.6, len(labels) - 0.4),
    )
    for axis in (curves, finals):
        axis.grid(alpha=0.3)
        axis.title.set_fontsize(9)
    if curves.lines:
        curves.legend(title=STUDIES[result["study"]][1].split(" (")[0], fontsize=8)
    if result["references"]:
        finals.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(output, dpi=120)
    plt.close(figure)


def _seeds(text: str) -> list[int]:
    try:
        return [int(part) for part in text.split(",") if part.strip()]
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"not a comma-separated list of seeds: {text!r}") from error


def _reference(text: str) -> tuple[str, float]:
    label, _, value = text.rpartition("=")
    try:
        score = float(value)
        if not label.strip() or not np.isfinite(score):
            raise ValueError
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"not LABEL=SCORE with a finite SCORE: {text!r}") from error
    return label.strip(), score


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sb3-trmrl ablate",
        description="The paper's ablation studies (Appendix D) as grid studies that many machines share.",
    )
    parser.add_argument("study", choices=sorted(STUDIES), help="; ".join(f"{k}: {v[1]}" for k, v in STUDIES.items()))
    parser.add_argument("env_id")
    parser.add_argument("--values", default=None, help="comma-separated variants (default: the paper's)")
    parser.add_argument("--seeds", type=_seeds, default=[0, 1, 2], help="comma-separated seeds (default 0,1,2)")
    parser.add_argument("--budget", type=int, default=1_000_000, help="env steps per run (default 1 M)")
    parser.add_argument(
        "--storage",
        default=None,
        help="a .log journal file (default <log-folder>/ablations.log), postgresql://… or sqlite:///…",
    )
    parser.add_argument("--study-name", default=None, help="default: ablate-<study>-<env_id>-<budget>")
    parser.add_argument("--log-folder", default="logs/ablations", help="root of the points' run folders")
    parser.add_argument("--save-freq", type=int, default=50_000, help="checkpoint every N env steps")
    parser.add_argument("--heartbeat-interval", type=int, default=DEFAULT_HEARTBEAT_INTERVAL, help="seconds (default 60)")
    parser.add_argument("--max-points", type=int, default=None, help="run at most this many points, then stop")
    parser.add_argument("--report", default=None, help="write OUT.json and OUT.png from the finished points; train nothing")
    parser.add_argument(
        "--reference",
        action="append",
        type=_reference,
        default=[],
        metavar="LABEL=SCORE",
        help="with --report: a reference meta-test score to draw (repeatable), e.g. 'memoryless MLP=-204.9'",
    )
    parser.add_argument("--status", action="store_true", help="print where each point stands; train nothing")
    parser.add_argument("--device", default="auto")
    return parser


def main(argv: list[str] | None = None) -> None:
    """``sb3-trmrl ablate``: run the grid's unfinished points, or write its report."""
    import sb3_trmrl  # noqa: F401  (registers the env ids)
    from sb3_trmrl.evaluation import check_env_id
    from sb3_trmrl.training import CONFIG_DIR, evaluate_string, load_hyperparams

    parser = _parser()
    args = parser.parse_args(argv)
    if args.reference and not args.report:
        parser.error("--reference goes with --report")
    labels = [label for label, _ in args.reference]
    if len(set(labels)) != len(labels):
        parser.error(f"--reference gives a label twice: {labels!r}")
    check_env_id(args.env_id)
    entry = load_hyperparams(CONFIG_DIR / "ppo.yml", args.env_id)
    base = evaluate_string(entry.get("policy_kwargs")) or {}
    from sb3_trmrl.policies import PRESETS

    d_model = base.get("d_model") or PRESETS[base.get("preset", "paper_mujoco")]["d_model"]
    variants = study_variants(args.study, args.values.split(",") if args.values else None, d_model)
    grid = AblationStudy(
        args.study,
        args.env_id,
        variants,
        args.seeds,
        args.budget,
        args.storage or str(Path(args.log_folder) / "ablations.log"),
        Path(args.log_folder),
        args.save_freq,
        args.heartbeat_interval,
        args.study_name,
    )
    if args.status:
        _print_status(grid)
        return
    if args.report:
        result = report(grid, args.report, references=dict(args.reference))
        print(
            f"Wrote {args.report} and {Path(args.report).with_suffix('.png')}: "
            + ", ".join(f"{v['label']} ({len(v['seeds'])} seeds)" for v in result["variants"])
        )
        return
    run_points(grid, args.device, args.max_points)
