"""
Export finished runs as shipped agents (``trained_agents/``, the RL Zoo's layout; ``sb3_trmrl.agents``) and meta-test
each under the results record's protocol (20 held-out tasks x 6 episodes, mean actions, seed 0): its
``meta_test.json`` is what the regression test (``tests/test_agents.py``) compares a fresh meta-test with.

Usage:
  python benchmarks/export_agents.py benchmarks/runs_halfcheetahvel/trmrl/TrMRL-HalfCheetahVel-v0_0
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sb3_trmrl.agents import AGENTS_FOLDER, export_agent
from sb3_trmrl.cli import main as cli


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="finished run folders")
    parser.add_argument("--folder", type=Path, default=AGENTS_FOLDER, help="the agents' root (default: trained_agents/)")
    args = parser.parse_args()
    for run in args.runs:
        target = export_agent(run, args.folder)
        env_id = target.name.rpartition("_")[0]
        cli(["evaluate", str(target / f"{env_id}.zip"), env_id, "--device", "cpu"])
        size = sum(path.stat().st_size for path in target.rglob("*") if path.is_file())
        print(f"{run} -> {target} ({size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
