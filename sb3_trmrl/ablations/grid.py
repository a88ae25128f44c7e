"""Ablation grids (Melo 2022, Appendix D): the studies, their variants, and variants x seeds of one env and budget."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import FrozenTrial

from sb3_trmrl.points import Point
from sb3_trmrl.run_folders import RunFolder
from sb3_trmrl.studies import DEFAULT_HEARTBEAT_INTERVAL, make_storage, storage_file_missing, workers_folder
from sb3_trmrl.utils import check_choice, check_env_steps, check_seed

__all__ = ["STUDIES", "AblationStudy", "Variant", "point_trials", "study_variants"]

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


def base_entry(env_id: str, conf_file: str | None = None) -> dict[str, Any]:
    """
    The entry of ``env_id`` in an ablation's base config file.

    :param env_id: the env id
    :param conf_file: an RL-Zoo yaml (default: the packaged ``ppo.yml``)
    """
    from sb3_trmrl.training import CONFIG_DIR, METHODS, load_hyperparams

    return load_hyperparams(conf_file or CONFIG_DIR / METHODS["trmrl"][1], env_id)


def _base_label(conf_file: str | None, base_id: str | None) -> str:
    """A base config as messages name it."""
    return "the packaged ppo.yml" if base_id is None else f"{conf_file} (base {base_id})"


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
    :param log_folder: the root of the points' run folders, ``<log_folder>/trmrl/<env_id>_<seed>_<digest>``
        (:class:`~sb3_trmrl.points.Point`: studies that train the same settings share the folder)
    :param save_freq: checkpoint interval of each run (env steps)
    :param heartbeat_interval: seconds between a worker's heartbeats
    :param study_name: the Optuna study's name (default ``ablate-<study>-<env_id>-<budget>``)
    :param conf_file: the RL-Zoo yaml whose ``env_id`` entry is the base every variant changes (default: the packaged
        ``zoo_configs/ppo.yml``; ``zoo_configs/ppo_paper.yml`` ablates the paper's model). A grid with a ``conf_file``
        is told apart by a digest of that entry (:attr:`base_id`), which its study records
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
    conf_file: str | None = None

    def __post_init__(self) -> None:
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"--seeds must list distinct seeds, got {self.seeds!r}")
        for seed in self.seeds:
            check_seed("--seeds", seed)
        check_env_steps("--budget", self.budget)
        check_env_steps("--save-freq", self.save_freq)
        self.log_folder = Path(self.log_folder)
        self.name = self.study_name or f"ablate-{self.study}-{self.env_id}-{self.budget}"
        #: None for the packaged ``ppo.yml``, else the first 12 hex digits of the SHA-256 of the base entry
        self.base_id: str | None = None
        if self.conf_file is not None:
            entry = json.dumps(self.base_entry(), sort_keys=True, default=str)
            self.base_id = hashlib.sha256(entry.encode()).hexdigest()[:12]

    def base_entry(self) -> dict[str, Any]:
        """The env's entry in the base config file (:func:`base_entry` of :attr:`conf_file`)."""
        return base_entry(self.env_id, self.conf_file)

    def base_label(self) -> str:
        """The base config as messages name it."""
        return _base_label(self.conf_file, self.base_id)

    @property
    def labels(self) -> list[str]:
        return [variant.label for variant in self.variants]

    def variant(self, label: str) -> Variant:
        return next(variant for variant in self.variants if variant.label == label)

    def point(self, label: str, seed: int) -> Point:
        """The training run of one (variant, seed) point."""
        variant = self.variant(label)
        return Point(
            self.env_id,
            "trmrl",
            seed,
            self.budget,
            self.conf_file,
            policy_kwargs=variant.policy_kwargs,
            env_kwargs=variant.env_kwargs,
        )

    def run_folder(self, label: str, seed: int) -> RunFolder:
        """The run folder of one point (:meth:`Point.folder <sb3_trmrl.points.Point.folder>`)."""
        return self.point(label, seed).folder(self.log_folder)

    @property
    def workers_folder(self) -> Path:
        """Where the grid's workers hold their liveness locks (:func:`~sb3_trmrl.studies.workers_folder`)."""
        return workers_folder(self.storage, self.log_folder)

    @property
    def grace(self) -> float:
        """Seconds a trial may run before it records its worker: twice the heartbeat interval."""
        return 2.0 * self.heartbeat_interval

    @property
    def journal(self) -> bool:
        """Whether the grid's storage is a journal file."""
        return str(self.storage).endswith(".log")

    def _grid_record(self) -> dict[str, Any]:
        """What the study records of its grid (its ``grid`` user attribute)."""
        grid = {"study": self.study, "env_id": self.env_id, "budget": self.budget, "labels": self.labels, "seeds": self.seeds}
        if self.base_id is not None:  # grids on the packaged ppo.yml record no base (as before --conf-file existed)
            grid["base"] = self.base_id
        return grid

    def load(self) -> optuna.Study | None:
        """
        The Optuna study if a worker has created it, else None; creates no study and no journal file (an empty
        database gets Optuna's tables). A reader may name a part of the grid (fewer variants or seeds).

        :raises ValueError: when the study holds a grid of another study, env, budget or base, or lacks a variant or
            seed of this one
        """
        if storage_file_missing(self.storage):  # opening it would create it
            return None
        try:
            study = optuna.load_study(study_name=self.name, storage=make_storage(self.storage, self.heartbeat_interval))
        except KeyError:
            return None
        saved, wanted = study.user_attrs.get("grid"), self._grid_record()
        if saved is not None:
            same = all(saved.get(key) == wanted.get(key) for key in ("study", "env_id", "budget", "base"))
            if not same or not (set(self.labels) <= set(saved["labels"]) and set(self.seeds) <= set(saved["seeds"])):
                raise ValueError(
                    f"The study {self.name!r} in {self.storage!r} holds another grid: {saved!r}; this call's: {wanted!r}"
                )
        return study

    def open(self) -> optuna.Study:
        """The Optuna study (created on first use); a worker with another grid for the same name is refused."""
        grid = self._grid_record()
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
                f"The study {self.name!r} in {self.storage!r} holds another grid: {saved!r}; this call's: {grid!r}."
                " Give this grid its own --study-name: the points it shares with that grid are read from their run"
                " folders, not retrained"
            )
        return study


def point_trials(study: optuna.Study) -> dict[tuple[str, int], list[FrozenTrial]]:
    """
    A grid study's trials by (variant, seed) point, oldest first; a trial queued with ``enqueue_trial`` counts as
    its fixed parameters' point.

    :param study: the Optuna study of an ablation grid (:meth:`AblationStudy.open`)
    """
    trials: dict[tuple[str, int], list[FrozenTrial]] = {}
    for trial in study.get_trials(deepcopy=False):
        params = {**trial.system_attrs.get("fixed_params", {}), **trial.params}  # a queued trial's are fixed first
        if "variant" in params and "seed" in params:
            trials.setdefault((params["variant"], params["seed"]), []).append(trial)
    return trials
