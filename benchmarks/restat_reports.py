"""
Recompute the statistics of committed ablation reports from their per-seed values, and redraw their figures.

A report whose journal is committed is rebuilt from the journal by ``sb3-trmrl ablate ... --report`` (the test
suite checks that both agree); the T-Fixup, heads and HalfCheetahVel window reports lost their journal, so their
per-seed values are all that is left of them. ``add_statistics`` needs nothing else.

Usage:
  python benchmarks/restat_reports.py benchmarks/results/ablations/*.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sb3_trmrl.ablations.reports import add_statistics, write_report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("reports", nargs="+", type=Path, help="ablation report JSONs, rewritten in place")
    for path in parser.parse_args().reports:
        result = add_statistics(json.loads(path.read_text()))
        write_report(result, path)
        trend = result["trend"]
        verdicts = [f"{row['a']} vs {row['b']} ({row['measure']}): {row['verdict']}" for row in result["comparisons"]]
        print(f"{path}: trend {trend and trend['verdict']}; " + "; ".join(verdicts))


if __name__ == "__main__":
    main()
