"""
The statistics of the results record's main tables: TrMRL against each baseline on every env, from the committed
``learning.py`` reports alone (``sb3_trmrl.statistics``: the same intervals, tests and verdict rules as the
ablation reports).

Per env and measure, each method's mean and IQM over seeds with 95 % stratified-bootstrap intervals, and the pairs
that the record ranks, Holm-corrected per env and measure:

- ``trmrl > mlp``: a meta-learner above the memoryless MLP (the paper's claim of every env);
- ``trmrl > rl2``: above RL² (the paper's claim);
- ``oracle > trmrl``: the oracle MLP, told the task, as an upper reference (contradicted: the oracle is no upper
  reference at this budget).

Measures: the held-out meta-test's episode 1 return (``episode_1``; MuJoCo) and its mean over the 6 episodes
(``episodes_mean``; the success rate on MetaWorld). A report may hold a piece of an env's seeds (one seed per
``learning.py`` call): give every piece; a (method, seed) pair may appear once.

Usage:
  python benchmarks/main_statistics.py --output benchmarks/results/main_statistics.json \\
      --env HalfCheetahVel benchmarks/results/halfcheetahvel/main.json \\
      --env HalfCheetahDir benchmarks/results/halfcheetahdir/main.json benchmarks/results/halfcheetahdir/trmrl_seed1.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
from merge_reports import check_same_table

from sb3_trmrl.statistics import compare_pairs, interval_estimates

#: the pairs the record ranks, a above b
CLAIMS = (("trmrl", "mlp"), ("trmrl", "rl2"), ("oracle", "trmrl"))
#: the methods compared (a report's ``*_best`` rows are a model selection, not a method)
METHODS = ("trmrl", "mlp", "oracle", "rl2")


def _per_seed(reports: list[dict[str, Any]], env: str) -> dict[str, dict[int, list[float]]]:
    """method -> seed -> the per-episode meta-test scores (success on MetaWorld, else return)."""
    methods: dict[str, dict[int, list[float]]] = {}
    for report in reports:
        for method, entry in report["methods"].items():
            if method not in METHODS:
                continue
            scores = entry.get("meta_test_success") or entry["meta_test_returns"]
            for seed, values in zip(entry["seeds"], scores, strict=True):
                if seed in methods.setdefault(method, {}):
                    raise SystemExit(f"main_statistics.py: {env}: {method} seed {seed} is in two reports")
                methods[method][seed] = list(values)
    return methods


def env_statistics(name: str, paths: list[Path]) -> dict[str, Any]:
    """
    One env's statistics.

    :param name: the env's name in the record
    :param paths: its ``learning.py`` reports (pieces of one table: one env, budget, env kwargs and protocol, as
        ``merge_reports.py`` checks them)
    """
    reports = [json.loads(path.read_text()) for path in paths]
    check_same_table([(str(path), report) for path, report in zip(paths, reports, strict=True)])
    per_seed = _per_seed(reports, name)
    success = any(r["methods"].get(m, {}).get("meta_test_success") for r in reports for m in METHODS)
    measures = {"episodes_mean": lambda v: float(np.mean(v))} | ({} if success else {"episode_1": lambda v: v[0]})
    methods: dict[str, dict[str, Any]] = {}
    comparisons: list[dict[str, Any]] = []
    for measure, reduce in measures.items():
        values = {m: [reduce(v) for _, v in sorted(per_seed[m].items())] for m in METHODS if m in per_seed}
        for method, scores in values.items():
            methods.setdefault(method, {"seeds": sorted(per_seed[method])})[measure] = {
                "per_seed": [round(x, 6) for x in scores],
                **interval_estimates(scores),
            }
        comparisons += compare_pairs(values, measure, CLAIMS, claimed_only=True)
    return {
        "env_id": reports[0]["env_id"],
        "budget_steps": reports[0]["budget_steps"],
        "score": "success rate" if success else "return",
        "reports": [str(path) for path in paths],
        "methods": methods,
        "comparisons": comparisons,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", nargs="+", action="append", required=True, metavar=("NAME", "REPORT"))
    parser.add_argument("--output", type=Path, required=True)
    args = parser.parse_args()
    result: dict[str, Any] = {
        "verdicts": "docs/studies.md (statistics): exact permutation tests, Holm within each env and measure over the "
        "claimed pairs its methods allow",
        "envs": {group[0]: env_statistics(group[0], [Path(p) for p in group[1:]]) for group in args.env},
    }
    args.output.write_text(json.dumps(result, indent=2) + "\n")
    for name, env in result["envs"].items():
        for row in env["comparisons"]:
            print(
                f"{name} {row['measure']}: {row['claim']}: difference {row['mean_difference']:.3g} "
                f"{row['ci95']}, P(a>b) {row['probability_of_improvement']:.2f}, p {row['p_value']:.3g}, "
                f"Holm {row['p_holm']:.3g}, seeds for 80 % power {row['seeds_for_80_power']}: {row['verdict']}"
            )


if __name__ == "__main__":
    main()
