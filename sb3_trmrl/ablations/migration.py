"""Journals of the former grid layout, rewritten: each finished point becomes one complete trial with its result.

The former layout kept a finished point's result as the study's user attribute
``result <variant> seed <seed>``; now the trial that finishes a point records it (:data:`RESULT_ATTR`).
``python -m sb3_trmrl.ablations.migration OLD.log NEW.log`` writes a journal of the present layout with every study of
the old one: its ``grid`` record and, per finished point, one complete trial whose value is the held-out meta-test.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import optuna
from optuna.distributions import BaseDistribution, CategoricalDistribution
from optuna.storages import JournalStorage
from optuna.trial import TrialState, create_trial

from sb3_trmrl.ablations.results import RESULT_ATTR, PointResult
from sb3_trmrl.studies import make_storage

__all__ = ["migrate_journal"]

_OLD_PREFIX = "result "


def _old_results(study: optuna.Study) -> dict[tuple[str, int], PointResult]:
    """The points that an old-layout study stored as ``result <variant> seed <seed>``."""
    results = {}
    for key, value in study.user_attrs.items():
        if key.startswith(_OLD_PREFIX) and " seed " in key:
            label, seed = key[len(_OLD_PREFIX) :].rsplit(" seed ", 1)
            results[label, int(seed)] = PointResult.from_dict(value)
    return results


def migrate_journal(old: str | os.PathLike, new: str | os.PathLike) -> list[str]:
    """
    Write ``new``, a journal of the present layout, from ``old``, one of the former layout.

    :param old: the former journal (read only)
    :param new: the journal to write (must not exist)
    :return: the names of the studies migrated
    :raises FileExistsError: when ``new`` exists
    """
    if Path(new).exists():
        raise FileExistsError(f"{new} exists: migrate into a new file")
    source = make_storage(old)
    target: JournalStorage = make_storage(new)  # type: ignore[assignment]
    names = []
    for summary in optuna.get_all_study_summaries(source):
        study = optuna.load_study(study_name=summary.study_name, storage=source)
        grid = study.user_attrs.get("grid")
        migrated = optuna.create_study(study_name=summary.study_name, storage=target, direction="maximize")
        if grid is not None:
            migrated.set_user_attr("grid", grid)
        results = _old_results(study)
        labels = grid["labels"] if grid else sorted({label for label, _ in results})
        seeds = grid["seeds"] if grid else sorted({seed for _, seed in results})
        distributions: dict[str, BaseDistribution] = {
            "variant": CategoricalDistribution(labels),
            "seed": CategoricalDistribution(seeds),
        }
        for (label, seed), result in sorted(results.items(), key=lambda item: (labels.index(item[0][0]), item[0][1])):
            migrated.add_trial(
                create_trial(
                    state=TrialState.COMPLETE,
                    value=result.score(),
                    params={"variant": label, "seed": seed},
                    distributions=distributions,
                    user_attrs={RESULT_ATTR: result.to_dict()},
                )
            )
        names.append(summary.study_name)
    return names


def main(argv: list[str] | None = None) -> None:
    """``python -m sb3_trmrl.ablations.migration OLD.log NEW.log``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", help="a journal of the former layout")
    parser.add_argument("new", help="the journal to write")
    args = parser.parse_args(argv)
    for name in migrate_journal(args.old, args.new):
        print(f"migrated {name}")


if __name__ == "__main__":
    main()
