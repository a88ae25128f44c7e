"""Hyper-parameter variants side by side: one method's per-seed meta-test result in several ``learning.py`` reports.

Each report (``benchmarks/results/*.json`` written by ``benchmarks/learning.py``, e.g. one with ``--params``) gives
one column: the method's episode-1 return of every seed (the meta-test's first episode, 20 held-out tasks) and,
when the report has them, its OOD episode-1 returns. The other methods of the first report (the memoryless MLP,
the oracle, RL²) are drawn as reference lines at their seed means. Writes a PNG and a JSON with the same numbers,
and prints a markdown table.

Usage:
  python benchmarks/analysis/compare_variants.py "8 envs=benchmarks/results/halfcheetahvel_envs8.json" \\
      "n_envs 20=benchmarks/results/halfcheetahvel_envs20.json" --output benchmarks/results/halfcheetahvel.variants.png
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np


def variant_rows(reports: list[tuple[str, dict[str, Any]]], method: str) -> list[dict[str, Any]]:
    """
    :param reports: ``(label, report)`` pairs, a report being a ``learning.py`` JSON
    :param method: the method to compare (a key of each report's ``methods``)
    :return: per report, its label, params, budget, seeds and the method's per-seed episode-1 returns (and OOD)
    :raises SystemExit: if a report lacks the method, or the reports are of different envs or budgets
    """
    rows = []
    for label, report in reports:
        if method not in report["methods"]:
            raise SystemExit(f"Report {label!r} has no method {method!r} (it has {sorted(report['methods'])})")
        if (report["env_id"], report["budget_steps"]) != (reports[0][1]["env_id"], reports[0][1]["budget_steps"]):
            raise SystemExit(
                f"Report {label!r} is {report['env_id']} at {report['budget_steps']} steps, not "
                f"{reports[0][1]['env_id']} at {reports[0][1]['budget_steps']}: not comparable"
            )
        entry = report["methods"][method]
        episode_1 = [float(returns[0]) for returns in entry["meta_test_returns"]]
        ood = [float(returns[0]) for returns in entry.get("ood_returns", [])]
        rows.append(
            {
                "label": label,
                "params": report.get("params") or {},
                "seeds": entry["seeds"],
                "episode_1": episode_1,
                "episode_1_mean": float(np.mean(episode_1)),
                "ood_episode_1": ood,
                "ood_episode_1_mean": float(np.mean(ood)) if ood else None,
            }
        )
    return rows


def references(report: dict[str, Any], method: str) -> dict[str, dict[str, float | None]]:
    """
    The other methods' seed means (episode 1, and OOD episode 1 when present) of ``report``; the compared method's
    own ``<method>_best`` row (``learning.py --validation-tasks``: another model of the same runs) is not one.
    """
    means: dict[str, dict[str, float | None]] = {}
    for name, entry in report["methods"].items():
        if name in (method, f"{method}_best"):
            continue
        ood = entry.get("ood_returns") or []
        means[name] = {
            "episode_1_mean": float(np.mean([returns[0] for returns in entry["meta_test_returns"]])),
            "ood_episode_1_mean": float(np.mean([returns[0] for returns in ood])) if ood else None,
        }
    return means


def table(rows: list[dict[str, Any]], reference: dict[str, dict[str, float | None]]) -> str:
    """A markdown table: one line per variant, then one per reference method."""
    lines = [
        "| variant | seeds | episode 1 (per seed) | mean | OOD episode 1 (per seed) | OOD mean |",
        "|---|---|---|---|---|---|",
    ]
    for row in rows:
        ood = ", ".join(f"{value:.1f}" for value in row["ood_episode_1"]) or "-"
        ood_mean = f"{row['ood_episode_1_mean']:.1f}" if row["ood_episode_1_mean"] is not None else "-"
        per_seed = ", ".join(f"{value:.1f}" for value in row["episode_1"])
        lines.append(f"| {row['label']} | {row['seeds']} | {per_seed} | {row['episode_1_mean']:.1f} | {ood} | {ood_mean} |")
    for name, means in reference.items():
        ood_mean = f"{means['ood_episode_1_mean']:.1f}" if means["ood_episode_1_mean"] is not None else "-"
        lines.append(f"| {name} (reference) | | | {means['episode_1_mean']:.1f} | | {ood_mean} |")
    return "\n".join(lines)


def plot(rows: list[dict[str, Any]], reference: dict[str, dict[str, float | None]], output: Path, title: str) -> None:
    """Per-seed returns by variant (dots, seed mean as a bar), reference methods as dashed lines."""
    from sb3_trmrl.plots import pyplot  # here, so that reading reports does not import torch and SB3

    plt = pyplot()

    panels = [("episode_1", "meta-test return, episode 1")]
    if all(row["ood_episode_1"] for row in rows):
        panels.append(("ood_episode_1", "OOD return, episode 1"))
    figure, axes_list = plt.subplots(1, len(panels), figsize=(4.5 * len(panels) + 1, 4), squeeze=False)
    for axes, (key, ylabel) in zip(axes_list[0], panels, strict=True):
        for index, row in enumerate(rows):
            values = row[key]
            axes.scatter([index] * len(values), values, color="C0", zorder=3)
            axes.hlines(np.mean(values), index - 0.25, index + 0.25, color="C0", linewidth=2)
        for color, (name, means) in enumerate(reference.items(), start=1):
            value = means[f"{key}_mean"]
            if value is not None:
                axes.axhline(value, color=f"C{color}", linestyle="--", linewidth=1, label=f"{name} (mean)")
        axes.set_xticks(range(len(rows)), [row["label"] for row in rows], rotation=15, fontsize=8)
        axes.set_xlim(-0.6, len(rows) - 0.4)
        axes.set_ylabel(ylabel)
        axes.grid(alpha=0.3)
        axes.legend(fontsize=7)
    figure.suptitle(title, fontsize=9)
    figure.tight_layout()
    figure.savefig(output, dpi=120)
    plt.close(figure)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "reports", nargs="+", help="LABEL=PATH of a learning.py JSON; the first one's other methods are the references"
    )
    parser.add_argument("--method", default="trmrl")
    parser.add_argument("--output", type=Path, required=True, help="a .png; the JSON goes next to it")
    args = parser.parse_args()
    reports = []
    for spec in args.reports:
        label, separator, path = spec.rpartition("=")
        if not separator or not label:
            raise SystemExit(f"Expected LABEL=PATH, got {spec!r}")
        reports.append((label, json.loads(Path(path).read_text())))
    rows = variant_rows(reports, args.method)
    reference = references(reports[0][1], args.method)
    print(table(rows, reference))
    first = reports[0][1]
    summary = {
        "env_id": first["env_id"],
        "budget_steps": first["budget_steps"],
        "method": args.method,
        "reports": {label: spec.rpartition("=")[2] for (label, _), spec in zip(reports, args.reports, strict=True)},
        "command": "python " + " ".join(sys.argv),
        "variants": rows,
        "references": reference,
    }
    args.output.with_suffix(".json").write_text(json.dumps(summary, indent=2) + "\n")
    plot(rows, reference, args.output, f"{first['env_id']}, {args.method}, {first['budget_steps']} steps per seed")
    print(f"Wrote {args.output} and {args.output.with_suffix('.json')}")


if __name__ == "__main__":
    main()
