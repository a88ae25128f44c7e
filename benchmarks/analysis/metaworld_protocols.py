"""MetaWorld's own evaluators on a finished ML1 run: ``evaluation`` (multi-task) and ``metalearning`` (meta-RL).

Both count the first episodes to *finish* across parallel envs and end an episode at its first success, so
they over-sample short, successful episodes (benchmarks/results/README.md, ML1-Reach); quote them only next to results
computed the same way. ``benchmarks/learning.py`` already records ``evaluation``; this adds the meta-RL one.

Usage:
  python benchmarks/analysis/metaworld_protocols.py benchmarks/runs/trmrl/TrMRL-ML1-Reach-v0_0 reach-v3 \\
      --protocol metalearning --output benchmarks/results/ml1_reach.metaworld_metalearning.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from sb3_trmrl.metaworld_evaluation import METAWORLD_PROTOCOLS, evaluate_metaworld
from sb3_trmrl.training import Run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", help="run folder of a TrMRL-ML1-* model")
    parser.add_argument("name", help="MetaWorld task name, e.g. reach-v3")
    parser.add_argument("--protocol", default="metalearning", choices=METAWORLD_PROTOCOLS)
    parser.add_argument("--output", required=True)
    args = parser.parse_args()
    run = Run.from_folder(args.run)
    start = time.perf_counter()
    model, stats = run.load_model(device="cpu"), run.normalization()
    result = evaluate_metaworld(model, args.name, protocol=args.protocol, normalization=stats)
    report = {
        "run": args.run,
        "command": "python benchmarks/analysis/metaworld_protocols.py "
        + " ".join([args.run, args.name, "--protocol", args.protocol, "--output", args.output]),
        "settings": "evaluate_metaworld defaults: num_episodes=50 (evaluation); num_evals=10, adaptation_episodes=10, "
        "evaluation_episodes=3 (metalearning); meta_batch_size=10; seed=0",
        "wall_time_s": round(time.perf_counter() - start, 1),
        "result": result,
    }
    Path(args.output).write_text(json.dumps(report, indent=2, default=float))
    print(json.dumps(report, indent=2, default=float))


if __name__ == "__main__":
    main()
