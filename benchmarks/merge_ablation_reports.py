"""
Several reports of one ablation study (same study, env and budget; seeds measured apart) as one report, with its
statistics computed afresh over all the seeds (``sb3_trmrl.ablations.reports.add_statistics``) and its figure.

A study is often measured in pieces: two seeds on one grid whose journal is gone, more seeds later on a grid of
their own. Each piece's per-seed values are kept as measured; the curves of later pieces are interpolated onto
the first piece's grid of env steps. A variant's params must agree across the pieces that hold it, and a
(variant, seed) pair may appear only once: ``FILE#tfixup=5`` takes only seed 5 of variant ``tfixup`` from a piece
(``#tfixup=5,6+post_ln=3`` several), e.g. a point of a larger grid that another piece does not hold. The merged
report lists every piece's command and machine.

Usage:
  python benchmarks/merge_ablation_reports.py benchmarks/results/ablations/tfixup_halfcheetahvel_seeds0_1.json \\
      benchmarks/results/ablations/tfixup_halfcheetahvel_seeds2_4.json \\
      --output benchmarks/results/ablations/tfixup_halfcheetahvel.json
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path
from typing import Any

import numpy as np

from sb3_trmrl.ablations.reports import add_statistics, write_report

#: keys every piece must share
SHARED = ("study", "env_id", "budget_steps")
#: per-seed lists of a variant, joined in seed order of the pieces
PER_SEED = ("seeds", "final", "end_of_training", "train_seconds")


def select(piece: dict[str, Any], selection: str) -> dict[str, Any]:
    """
    The piece with only the selected seeds of the selected variants (``tfixup=5,6+post_ln=3``).

    :raises ValueError: for a selection that names a variant or seed the piece does not hold
    """
    wanted: dict[str, list[int]] = {}
    for part in selection.split("+"):
        label, _, seeds = part.partition("=")
        wanted[label] = [int(seed) for seed in seeds.split(",") if seed]
    variants = []
    for entry in piece["variants"]:
        if entry["label"] not in wanted:
            continue
        missing = sorted(set(wanted[entry["label"]]) - set(entry["seeds"]))
        if missing:
            raise ValueError(f"variant {entry['label']!r} has no seeds {missing!r} (it has {entry['seeds']!r})")
        keep = [index for index, seed in enumerate(entry["seeds"]) if seed in wanted[entry["label"]]]
        chosen = {key: [entry[key][index] for index in keep] for key in (*PER_SEED, "curves") if entry.get(key)}
        variants.append({**entry, **chosen})
    unknown = sorted(set(wanted) - {entry["label"] for entry in variants})
    if unknown:
        raise ValueError(f"no variants {unknown!r} in the piece")
    return {**piece, "variants": variants}


def merge(pieces: list[dict[str, Any]], names: list[str]) -> dict[str, Any]:
    """
    One report of ``pieces`` (without statistics: :func:`add_statistics` adds them).

    :param pieces: ablation reports of one study, env and budget
    :param names: the pieces' file names, for messages and the merged command
    :return: the merged report
    :raises ValueError: naming the piece and key that disagree, or the (variant, seed) pair given twice
    """
    first = pieces[0]
    for name, piece in zip(names[1:], pieces[1:], strict=True):
        for key in SHARED:
            if piece[key] != first[key]:
                raise ValueError(f"{name}: {key} {piece[key]!r} differs from {names[0]}'s {first[key]!r}")
    steps = np.asarray(first["variants"][0]["steps"])
    variants: dict[str, dict[str, Any]] = {}
    for name, piece in zip(names, pieces, strict=True):
        for entry in piece["variants"]:
            label = entry["label"]
            merged = variants.setdefault(
                label, {"label": label, "params": entry["params"], "steps": steps.tolist(), "curves": []}
            )
            if entry["params"] != merged["params"]:
                raise ValueError(f"{name}: variant {label!r} has params {entry['params']!r}, not {merged['params']!r}")
            repeated = sorted(set(entry["seeds"]) & set(merged.get("seeds", [])))
            if repeated:
                raise ValueError(f"{name}: variant {label!r} seeds {repeated!r} are in an earlier piece too")
            for key in PER_SEED:
                merged[key] = merged.get(key, []) + list(entry.get(key) or [None] * len(entry["seeds"]))
            merged["curves"] += [np.interp(steps, entry["steps"], curve).round(6).tolist() for curve in entry["curves"]]
    references: dict[str, float] = {}
    for piece in pieces:
        references.update(piece.get("references") or {})
    return {
        "study": first["study"],
        "env_id": first["env_id"],
        "budget_steps": first["budget_steps"],
        "metric": first["metric"] + "; merged from pieces measured apart (pieces), curves on the first piece's steps",
        "variants": list(variants.values()),
        "references": references,
        "pieces": [
            {"file": name, "command": piece["command"], "machine": piece["machine"]}
            for name, piece in zip(names, pieces, strict=True)
        ],
        "command": shlex.join(["python", "benchmarks/merge_ablation_reports.py", *sys.argv[1:]]),
        "machine": [piece["machine"] for piece in pieces],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "reports", nargs="+", help="the pieces (FILE or FILE#label=seed,...), first the one whose step grid is kept"
    )
    parser.add_argument("--output", type=Path, required=True, help="the merged report JSON (its PNG beside it)")
    args = parser.parse_args()
    try:
        pieces = []
        for name in args.reports:
            path, _, selection = name.partition("#")
            piece = json.loads(Path(path).read_text())
            pieces.append(select(piece, selection) if selection else piece)
        result = add_statistics(merge(pieces, args.reports))
    except ValueError as error:
        sys.exit(f"merge_ablation_reports: {error}")
    write_report(result, args.output)
    for variant in result["variants"]:
        print(f"{variant['label']}: seeds {variant['seeds']}, meta-test {variant['final']}")
    for row in result["comparisons"]:
        print(f"{row['a']} vs {row['b']} ({row['measure']}): p {row['p_value']}, Holm {row['p_holm']}, {row['verdict']}")
    print(f"Wrote {args.output}")


if __name__ == "__main__":
    main()
