"""``sb3-trmrl ablate``: run an ablation grid's unfinished points, print where they stand, or write its report."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from sb3_trmrl.ablations.grid import STUDIES, AblationStudy, base_entry, study_variants
from sb3_trmrl.ablations.reports import report
from sb3_trmrl.ablations.runner import PointsFailedError, run_points
from sb3_trmrl.ablations.status import print_status
from sb3_trmrl.arguments import OneLineParser, add_device_argument
from sb3_trmrl.studies import DEFAULT_HEARTBEAT_INTERVAL

__all__ = ["main"]


def _seeds(text: str) -> list[int]:
    try:
        return [int(part) for part in text.split(",") if part.strip()]
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"not a comma-separated list of seeds: {text!r}") from error


def _reference(text: str) -> tuple[str, float]:
    label, _, value = text.rpartition("=")
    try:
        score = float(value)
        if not label.strip() or not np.isfinite(score):
            raise ValueError
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"not LABEL=SCORE with a finite SCORE: {text!r}") from error
    return label.strip(), score


def _parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="sb3-trmrl ablate",
        description="The paper's ablation studies (Appendix D) as grid studies that many machines share.",
    )
    parser.add_argument("study", choices=sorted(STUDIES), help="; ".join(f"{k}: {v[1]}" for k, v in STUDIES.items()))
    parser.add_argument("env_id")
    parser.add_argument("--values", default=None, help="comma-separated variants (default: the paper's)")
    parser.add_argument("--seeds", type=_seeds, default=[0, 1, 2], help="comma-separated seeds (default 0,1,2)")
    parser.add_argument("--budget", type=int, default=1_000_000, help="env steps per run (default 1 M)")
    parser.add_argument(
        "--storage",
        default=None,
        help="a .log journal file (default <log-folder>/ablations.log), postgresql://… or sqlite:///…",
    )
    parser.add_argument("--study-name", default=None, help="default: ablate-<study>-<env_id>-<budget>")
    parser.add_argument(
        "--conf-file",
        default=None,
        help="the RL-Zoo yaml whose entry for ENV_ID is the base every variant changes (default: the packaged ppo.yml;"
        " zoo_configs/ppo_paper.yml for the paper's model); give each its own --log-folder",
    )
    parser.add_argument("--log-folder", default="logs/ablations", help="root of the points' run folders")
    parser.add_argument("--save-freq", type=int, default=50_000, help="checkpoint every N env steps")
    parser.add_argument("--heartbeat-interval", type=int, default=DEFAULT_HEARTBEAT_INTERVAL, help="seconds (default 60)")
    parser.add_argument("--max-points", type=int, default=None, help="run at most this many points, then stop")
    parser.add_argument(
        "--retry-failed",
        action="store_true",
        help="first queue again the points whose retries are used up (killed, interrupted or failed more than 3 times);"
        " run it from one worker",
    )
    parser.add_argument(
        "--wait",
        action="store_true",
        help="with no point left to start, wait while points run on other workers and take over any whose worker dies;"
        " stop once none runs",
    )
    parser.add_argument("--report", default=None, help="write OUT.json and OUT.png from the finished points; train nothing")
    parser.add_argument(
        "--reference",
        action="append",
        type=_reference,
        default=[],
        metavar="LABEL=SCORE",
        help="with --report: a reference meta-test score to draw (repeatable), e.g. 'memoryless MLP=-204.9'",
    )
    parser.add_argument("--status", action="store_true", help="print where each point stands; train nothing")
    add_device_argument(parser)
    return parser


def main(argv: list[str] | None = None) -> None:
    """``sb3-trmrl ablate``: run the grid's unfinished points, or write its report."""
    import sb3_trmrl  # noqa: F401  (registers the env ids)
    from sb3_trmrl.evaluation import check_env_id
    from sb3_trmrl.training import evaluate_string

    parser = _parser()
    args = parser.parse_args(argv)
    if args.reference and not args.report:
        parser.error("--reference goes with --report")
    for flag, given in (("--retry-failed", args.retry_failed), ("--wait", args.wait)):
        if given and (args.report or args.status):
            parser.error(f"{flag} goes with a call that trains, not with --report or --status")
    labels = [label for label, _ in args.reference]
    if len(set(labels)) != len(labels):
        parser.error(f"--reference gives a label twice: {labels!r}")
    if args.max_points is not None and args.max_points < 1:
        parser.error(f"--max-points must be >= 1 (leave it out to run until the grid is done), got {args.max_points}")
    check_env_id(args.env_id)
    from sb3_trmrl.policies import effective_policy_kwargs

    base = evaluate_string(base_entry(args.env_id, args.conf_file).get("policy_kwargs")) or {}
    d_model = effective_policy_kwargs(base)["d_model"]
    grid = AblationStudy(
        args.study,
        args.env_id,
        study_variants(args.study, args.values.split(",") if args.values else None, d_model),
        args.seeds,
        args.budget,
        args.storage or str(Path(args.log_folder) / "ablations.log"),
        Path(args.log_folder),
        args.save_freq,
        args.heartbeat_interval,
        args.study_name,
        args.conf_file,
    )
    if args.status:
        print_status(grid)
        return
    if args.report:
        result = report(grid, args.report, references=dict(args.reference))
        print(
            f"Wrote {args.report} and {Path(args.report).with_suffix('.png')}: "
            + ", ".join(f"{v['label']} ({len(v['seeds'])} seeds)" for v in result["variants"])
        )
        return
    try:
        run_points(grid, args.device, args.max_points, args.retry_failed, args.wait)
    except PointsFailedError as error:
        raise SystemExit(f"sb3-trmrl ablate: error: {error}") from None
