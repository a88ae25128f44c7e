"""An ablation grid's report: curves, meta-tests and their 95 % bootstrap intervals, as ``OUT.json`` and ``OUT.png``."""

from __future__ import annotations

import json
import platform
import shlex
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from optuna.trial import TrialState

from sb3_trmrl.ablations.claims import paper_claim
from sb3_trmrl.ablations.grid import STUDIES, AblationStudy, point_trials
from sb3_trmrl.ablations.results import curve_key, point_results
from sb3_trmrl.statistics import compare_pairs, interval_estimates, trend_test

__all__ = ["MEASURES", "add_statistics", "report", "write_report"]


#: the two measures of every point: the held-out meta-test of the final model, and the training curve's end
MEASURES = ("final", "end_of_training")


def _curve_interval(values: np.ndarray, n_resamples: int = 2000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The figure's band: 95 % percentile-bootstrap interval of the mean curve over seeds (axis 0), per step."""
    generator = np.random.default_rng(seed)
    picks = generator.integers(0, len(values), size=(n_resamples, len(values)))
    means = values[picks].mean(axis=1)  # (n_resamples, n_points)
    return np.percentile(means, 2.5, axis=0), np.percentile(means, 97.5, axis=0)


def add_statistics(result: dict[str, Any]) -> dict[str, Any]:
    """
    A report's statistics, from its variants' per-seed values alone (``sb3_trmrl.statistics``): each variant's
    ``summary`` (mean and IQM with 95 % stratified-bootstrap intervals, per measure), ``claim`` (the paper's),
    ``comparisons`` (every pair on each measure, Holm-corrected per measure, with its verdict) and, for a study whose
    claim ranks its variants, ``trend`` (Kendall's tau between claimed rank and held-out meta-test over every point).

    :param result: a report with ``study``, ``env_id`` and ``variants`` (each with ``label``, ``final`` and
        ``end_of_training``); updated in place
    :return: ``result``
    """
    claim = paper_claim(result["study"], result["env_id"])
    for variant in result["variants"]:
        variant["summary"] = {measure: interval_estimates(variant[measure]) for measure in MEASURES}
    result["claim"] = {"text": claim.text, "better": [list(pair) for pair in claim.better], "ranks": claim.ranks}
    result["comparisons"] = [
        row
        for measure in MEASURES
        for row in compare_pairs({v["label"]: v[measure] for v in result["variants"]}, measure, claim.better)
    ]
    ranked = [(claim.ranks[v["label"]], x) for v in result["variants"] if v["label"] in claim.ranks for x in v["final"]]
    result["trend"] = (
        trend_test([rank for rank, _ in ranked], [value for _, value in ranked], "final") if claim.ranks else None
    )
    result.pop("separated", None)
    return result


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
    :raises ValueError: when no point of the grid has finished (or no worker has started it)
    """
    output = Path(output)
    key = curve_key(grid.env_id)
    metaworld = key == "rollout/success_rate"
    study = grid.load()
    results = point_results(grid, study)
    for (label, seed), trials in point_trials(study).items() if study is not None else []:
        complete = any(trial.state == TrialState.COMPLETE for trial in trials)
        if complete and label in grid.labels and seed in grid.seeds and (label, seed) not in results:
            print(f"ablate: {label}, seed {seed} is complete but its result is neither stored nor here: not reported")
    if not results:  # a grid under other flags, or one no point of which has finished: no empty report
        raise ValueError(
            f"No study {grid.name!r} in {grid.storage!r}: no worker has started this grid (same study, env and --budget)"
            if study is None
            else f"No point of the study {grid.name!r} in {grid.storage!r} has a readable result: nothing to report"
        )
    # one grid of env steps for every line, from the first step that every run has logged (its first update)
    first = max([result.steps[0] for result in results.values()], default=grid.budget)
    steps = np.unique(np.linspace(first, grid.budget, n_points).round().astype(int))
    variants = []
    for variant in grid.variants:
        points = {seed: results[variant.label, seed] for seed in grid.seeds if (variant.label, seed) in results}
        curves = [np.interp(steps, point.steps, point.values).round(6) for point in points.values()]
        finals = [round(point.score(), 6) for point in points.values()]
        ends = [round(float(curve[steps >= 0.9 * grid.budget].mean()), 6) for curve in curves]
        variants.append(
            {
                "label": variant.label,
                "params": variant.params(),
                "seeds": list(points),
                "steps": steps.tolist(),
                "curves": [curve.tolist() for curve in curves],
                "final": finals,
                "end_of_training": ends,
                "train_seconds": [point.train_seconds for point in points.values()],
            }
        )
    result = {
        "study": grid.study,
        "env_id": grid.env_id,
        "budget_steps": grid.budget,
        "metric": (
            f"meta-training {'success rate' if metaworld else 'return per trial'} on training tasks ({key}, mean over the"
            " last 100 trials); final: held-out meta-test of the final model, 20 tasks x 6 episodes, mean over episodes;"
            " end_of_training: the curve's mean over the last 10 % of the budget; summary: mean and IQM over seeds with"
            " their 95 % stratified-bootstrap intervals (rliable); comparisons: every pair per measure, exact"
            " permutation test, Holm-corrected per measure; trend: Kendall's tau between the claimed rank and the final"
            " score over every point, permutation p-value; verdicts: docs/studies.md; train_seconds: wall seconds of"
            " training per seed, summed over resumed segments; a point that several studies share is one run"
        ),
        "variants": variants,
        "references": dict(references or {}),
        "command": shlex.join(["sb3-trmrl", "ablate", *sys.argv[2:]] if sys.argv[1:2] == ["ablate"] else sys.argv),
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor(),
            "torch": th.__version__,
            "threads": th.get_num_threads(),
        },
    }
    add_statistics(result)
    write_report(result, output)
    return result


def write_report(result: dict[str, Any], output: str | Path) -> None:
    """
    ``OUT.json`` and its figure ``OUT.png``.

    :param result: a report with its statistics (:func:`add_statistics`)
    :param output: the JSON path
    """
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps(result, indent=2) + "\n")
    _plot_report(result, output.with_suffix(".png"), curve_key(result["env_id"]) == "rollout/success_rate")


def _trend_line(trend: dict[str, Any] | None) -> str:
    """The meta-test panel's second title line: what it draws, and the trend test's outcome."""
    what = "dots: seeds; bar, whiskers: mean, 95 % CI"
    if trend is None:
        return what
    return f"{what}\ntrend: tau {trend['statistic']:.2f}, p {trend['p_value']:.3g}, {trend['verdict']}"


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
                low, high = _curve_interval(values)
                curves.fill_between(entry["steps"], low, high, color=color, alpha=0.2)
        if entry["final"]:
            finals.scatter([index] * len(entry["final"]), entry["final"], color=color, alpha=0.6, s=18)
            summary = entry["summary"]["final"]
            finals.plot([index - 0.3, index + 0.3], [summary["mean"]] * 2, color=color, linewidth=2)
            if summary["mean_ci95"] is not None:  # rliable's interval estimate of the mean, beside the seeds
                finals.errorbar(
                    index + 0.15,
                    summary["mean"],
                    yerr=[[summary["mean"] - summary["mean_ci95"][0]], [summary["mean_ci95"][1] - summary["mean"]]],
                    color=color,
                    capsize=4,
                    linewidth=1.5,
                )
    for number, (label, value) in enumerate(result["references"].items()):
        finals.axhline(value, color="0.4", linestyle=("--", ":", "-.")[number % 3], linewidth=1, label=label)
    finals.margins(y=0.15)  # a reference line at the edge of the data stays clear of the frame and the legend
    metric = "success rate" if metaworld else "return per trial"
    curves.set(
        title=f"{result['study']} ablation on {result['env_id']}: meta-training\nmean over seeds, band: 95 % bootstrap",
        ylabel=f"training {metric}",
    )
    set_env_steps_axis(curves)
    finals.set(
        title="held-out meta-test of the final models\n" + _trend_line(result["trend"]),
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
