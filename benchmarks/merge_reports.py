"""Several ``learning.py`` reports of one env, budget and protocol as one report.

A results table is often measured in pieces: the baselines in one ``learning.py`` call, a slow RL² run in
another (with its own ``--params``), a late seed in a third, and the run folders of earlier pieces may be gone
(they are not committed), so ``learning.py`` cannot rebuild the whole report from its runs. This script joins
the pieces' per-seed results, as measured, into one JSON of the same layout (``methods``, ``summary``,
``wall_time_s``, ``commands``), and redraws the two plots a report's numbers allow:

- ``.adaptation.png``: return per episode index, the mean over seeds with the seeds' standard deviation as
  error bars (``learning.py``'s plot pools tasks instead: its per-task returns are not in the reports);
- ``.online.png``: each method's per-timestep reward curve of its first seed, first two episodes.

Learning curves need the run folders: the merged report lists the pieces' ``.learning.png`` plots instead.

A method's seeds must all come with the same ``params`` (one configuration per method), a (method, seed) pair
may appear only once, and every piece must share env, budget, env kwargs and protocol. ``REPORT:m1,m2`` takes
only those methods of a report (e.g. a baseline kept from a report whose other runs are superseded).

Usage:
  python benchmarks/merge_reports.py benchmarks/results/halfcheetahvel_envs20.json \\
      benchmarks/results/halfcheetahvel_envs20_mlp.json --output benchmarks/results/halfcheetahvel.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from learning import mean_online_curves, summarize

from sb3_trmrl.plots import plot_adaptation, plot_online_reward

#: keys every piece must share (``env_kwargs`` absent = none)
SHARED = ("env_id", "budget_steps", "env_kwargs", "protocol")
#: keys that older reports lack, checked where two pieces record them (a row that then lacks the per-seed lists
#: they come with is refused by :func:`_check_rows`)
OPTIONAL = ("ood", "paper_metaworld_protocol")
#: the per-seed lists of a method entry, one item per seed where present
PER_SEED = (
    "meta_test_returns",
    "meta_test_success",
    "ood_returns",
    "metaworld_evaluation",
    "paper_metaworld_success",  # MetaWorld envs: the official code's MetaEvaluator protocol
    "paper_metaworld_success_per_episode",
    "selected_steps",  # a "<method>_best" row (learning.py --validation-tasks): its pick, score and curve
    "validation_score",
    "validation_curve",
)


def _shared(report: dict[str, Any], key: str) -> Any:
    return report.get(key) or {} if key == "env_kwargs" else report.get(key)


def _machines(report: dict[str, Any]) -> list[str]:
    machine = report.get("machine", [])
    return [machine] if isinstance(machine, str) else list(machine)


def check_same_table(pieces: list[tuple[str, dict[str, Any]]]) -> None:
    """:raises SystemExit: if two pieces differ in a :data:`SHARED` key, or two that record an :data:`OPTIONAL` one"""
    first_path, first = pieces[0]
    for path, report in pieces:
        for key in SHARED:
            if _shared(report, key) != _shared(first, key):
                raise SystemExit(
                    f"{path} has {key} {_shared(report, key)!r}, {first_path} has {_shared(first, key)!r}: not one table"
                )
    for key in OPTIONAL:
        recorded = [(path, report[key]) for path, report in pieces if key in report]
        for path, value in recorded:
            if value != recorded[0][1]:
                raise SystemExit(f"{path} has {key} {value!r}, {recorded[0][0]} has {recorded[0][1]!r}: not one table")


def _check_rows(methods: dict[str, dict[str, Any]]) -> None:
    """:raises SystemExit: if a merged method has a per-seed list whose length is not its number of seeds"""
    for method, merged in methods.items():
        for key in PER_SEED:
            if key in merged and len(merged[key]) != len(merged["seeds"]):
                raise SystemExit(
                    f"{method}: {len(merged[key])} {key} for {len(merged['seeds'])} seeds (a piece lacks them): "
                    "its rows would not match its seeds"
                )


def merge(pieces: list[tuple[str, dict[str, Any]]]) -> dict[str, Any]:
    """
    :param pieces: ``(path, report)`` pairs, each report a ``learning.py`` JSON
    :return: one report with every piece's methods and seeds, each method entry carrying its ``params``
    :raises SystemExit: if the pieces differ in env, budget, env kwargs or protocol, a method's seeds come
        with different params, or a (method, seed) pair appears twice
    """
    if not pieces:
        raise SystemExit("Give at least one report to merge")
    check_same_table(pieces)
    first = pieces[0][1]
    methods: dict[str, dict[str, Any]] = {}
    origin: dict[str, str] = {}  # the piece each method's params came from
    wall_time: dict[str, float] = {}
    for path, report in pieces:
        for method, entry in report["methods"].items():
            piece_params = entry.get("params", report.get("params") or {})
            merged = methods.setdefault(method, {"seeds": [], "params": piece_params})
            origin.setdefault(method, path)
            if merged["params"] != piece_params:
                raise SystemExit(
                    f"{method} has params {piece_params!r} in {path} but {merged['params']!r} in {origin[method]}: "
                    "one configuration per method"
                )
            if merged["seeds"] and merged.get("selection") != entry.get("selection"):  # "<method>_best" rows
                raise SystemExit(
                    f"{method} is selected by {entry.get('selection')!r} in {path} but by {merged.get('selection')!r} "
                    f"in {origin[method]}: one selection rule per method"
                )
            if "selection" in entry:
                merged["selection"] = entry["selection"]
            for seed in entry["seeds"]:
                if seed in merged["seeds"]:
                    raise SystemExit(f"{method} seed {seed} appears twice ({path} and an earlier report)")
            merged["seeds"].extend(entry["seeds"])
            for key in PER_SEED:
                if key in entry:
                    merged.setdefault(key, []).extend(entry[key])
            if "reward_per_step_first_seed" in entry and "reward_per_step_first_seed" not in merged:
                merged["reward_per_step_first_seed"] = entry["reward_per_step_first_seed"]
                merged["online_seed"] = entry.get("online_seed", entry["seeds"][0])
        wall_time.update(report.get("wall_time_s", {}))
    _check_rows(methods)
    for merged in methods.values():  # seeds in ascending order, whatever the order of the pieces
        order = sorted(range(len(merged["seeds"])), key=merged["seeds"].__getitem__)
        for key in ("seeds", *PER_SEED):
            if key in merged:
                merged[key] = [merged[key][index] for index in order]
    all_params = [merged["params"] for merged in methods.values()]
    return {
        **{key: _shared(first, key) for key in SHARED},
        **{key: report[key] for _, report in pieces for key in OPTIONAL if key in report},  # equal where recorded
        **({"params": all_params[0]} if all_params[0] and all(p == all_params[0] for p in all_params) else {}),
        "commands": [report["commands"] for _, report in pieces if "commands" in report],
        "merged_from": [path for path, _ in pieces],
        "wall_time_s": wall_time,
        "machine": sorted({machine for _, report in pieces for machine in _machines(report)}),
        "learning_curves": [str(Path(path).with_suffix(".learning.png")) for path, _ in pieces],
        "methods": methods,
        "summary": summarize(methods),
    }


def read_piece(spec: str) -> tuple[str, dict[str, Any]]:
    """
    :param spec: ``path`` or ``path:method,method`` (only those methods of the report)
    :return: ``(spec, report)``
    :raises SystemExit: if a named method is not in the report
    """
    path, _, wanted = spec.partition(":")
    report = json.loads(Path(path).read_text())
    if wanted:
        names = wanted.split(",")
        missing = [name for name in names if name not in report["methods"]]
        if missing:
            raise SystemExit(f"{path} has no method {missing[0]!r} (it has {sorted(report['methods'])})")
        report["methods"] = {name: report["methods"][name] for name in names}
        report["wall_time_s"] = {  # a run's time is "<method>:<seed>", also when only its "<method>_best" row is named
            run: seconds
            for run, seconds in report.get("wall_time_s", {}).items()
            if {run.split(":")[0], run.split(":")[0] + "_best"} & set(names)
        }
    return spec, report


def seed_adaptation(report: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Per method, its per-episode-index return: the mean over seeds, their standard deviation (and success)."""
    curves = {}
    for method, entry in report["methods"].items():
        returns = np.array(entry["meta_test_returns"], dtype=np.float64)
        n_seeds = len(returns)
        success = entry.get("meta_test_success")
        curves[f"{method} ({n_seeds} seed{'s' if n_seeds > 1 else ''}, std over seeds)"] = {
            "n_episodes": returns.shape[1],
            "returns_per_episode": returns.mean(axis=0).tolist(),
            "returns_std_per_episode": returns.std(axis=0).tolist(),
            "success_per_episode": np.mean(success, axis=0).tolist() if success else None,
        }
    return curves


def first_seed_online(report: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Per method, its first seed's per-timestep reward over the first two episodes of the trial."""
    firsts = {
        method: [{"reward_per_step": entry["reward_per_step_first_seed"], "n_episodes": len(entry["meta_test_returns"][0])}]
        for method, entry in report["methods"].items()
        if "reward_per_step_first_seed" in entry
    }
    curves = mean_online_curves(firsts)
    return {
        f"{method} (seed {report['methods'][method]['online_seed']})": curve
        for method, curve in zip(firsts, curves.values(), strict=True)
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "reports",
        nargs="+",
        help="learning.py JSON reports of one env, budget and protocol (REPORT:m1,m2: only those methods)",
    )
    parser.add_argument("--output", type=Path, required=True)
    args = parser.parse_args()
    report = merge([read_piece(spec) for spec in args.reports])
    report["commands"].append("python " + " ".join(sys.argv))
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(report, indent=2))
    plot_adaptation(seed_adaptation(report), args.output.with_suffix(".adaptation.png"), spread="std over seeds")
    plot_online_reward(first_seed_online(report), args.output.with_suffix(".online.png"))
    print(json.dumps(report["summary"], indent=2))


if __name__ == "__main__":
    main()
