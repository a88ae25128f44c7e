"""Command line: ``python -m sb3_trmrl`` / ``sb3-trmrl`` with ``train``, ``evaluate``, ``video``, ``plot`` and ``main``."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sb3_trmrl.arguments import OneLineParser, add_device_argument, duration, env_steps, key_values
from sb3_trmrl.run_folders import META_TEST_FILE, RunFolder
from sb3_trmrl.utils import SPLITS

if TYPE_CHECKING:
    from sb3_trmrl.meta_tests import MetaTestSpec

__all__ = ["main"]

#: the main job's task and budget: see the README ("Quick start")
MAIN_ENV_ID = "TrMRL-PointGoal-v0"


def _interrupt(signum: int, frame: object) -> None:
    """SIGTERM as Ctrl-C: training stops with its message on how to resume."""
    raise KeyboardInterrupt


def _load_any(path: str, device: str) -> Any:
    """A model zip from outside a run folder: try each algorithm class."""
    from sb3_trmrl.training import ALGOS

    errors = []
    for candidate in ALGOS.values():
        try:
            return candidate.load(path, device=device)
        except Exception as error:  # not this algorithm's zip: try the next one
            errors.append(f"{candidate.__name__}: {error}")
    raise ValueError(f"Could not load {path!r}: " + "; ".join(errors))


def _load_for_evaluation(args: argparse.Namespace) -> tuple[Any, MetaTestSpec]:
    """
    The model of ``args.model`` and the meta-test shared by ``evaluate`` and ``video``: the command's protocol
    flags plus what the run folder says (env kwargs, observation wrapper, VecNormalize stats; ``--vecnormalize``
    wins); a zip outside a run folder gets none of the latter.
    """
    from sb3_trmrl.meta_tests import MetaTestProtocol, MetaTestSpec
    from sb3_trmrl.training import Run

    model_path = Path(args.model)
    if not model_path.exists():
        raise FileNotFoundError(f"No model at {str(model_path)!r}")
    if args.vecnormalize and not Path(args.vecnormalize).exists():
        raise FileNotFoundError(f"No VecNormalize stats at {args.vecnormalize!r}")
    protocol = MetaTestProtocol(args.n_tasks, args.n_episodes, not args.stochastic, getattr(args, "n_exploration_episodes", 0))
    run = Run.of_model(model_path)
    if run is None:
        spec = MetaTestSpec(args.env_id, protocol, args.split, args.seed, normalization=args.vecnormalize)
        model = _load_any(str(model_path), args.device)
    else:
        trained_on, given = run.env_id.rpartition(":")[2], args.env_id.rpartition(":")[2]
        if trained_on != given:
            if args.output is None:  # the default file beside the model holds the trained env's results
                raise ValueError(
                    f"{model_path} was trained on {run.env_id!r}, not {args.env_id!r}: give --output, so that the default"
                    " file beside the model is not replaced by another env's"
                )
            warnings.warn(
                f"{model_path} was trained on {run.env_id!r}; it runs on {args.env_id!r} with that run's env"
                " kwargs and normalisation stats",
                stacklevel=1,
            )
        spec = run.meta_test_spec(
            model_path, args.vecnormalize, args.env_id, protocol=protocol, split=args.split, seed=args.seed
        )
        model = run.load_model(model_path, args.device)
    return model, spec.replace(env_kwargs={**spec.env_kwargs, **key_values(args.env_kwargs)})


def _apply_protocol(args: argparse.Namespace) -> None:
    """
    ``evaluate --protocol``: the preset's values for the protocol flags the command line left out (``--n-tasks``,
    ``--n-episodes``, ``--n-exploration-episodes``, ``--stochastic`` / ``--no-stochastic``).
    """
    from sb3_trmrl.evaluation import META_TEST_PROTOCOLS, MetaTestProtocol

    protocol = META_TEST_PROTOCOLS[args.protocol]
    for name in ("n_tasks", "n_episodes", "n_exploration_episodes"):
        if getattr(args, name) is None:
            setattr(args, name, getattr(protocol, name))
    if args.stochastic is None:
        args.stochastic = not protocol.deterministic
    try:  # the protocol's own checks, before the model is loaded
        MetaTestProtocol(args.n_tasks, args.n_episodes, not args.stochastic, args.n_exploration_episodes)
    except ValueError as error:
        raise ValueError(
            f"evaluate: {error} (--protocol {args.protocol} sets {protocol.n_exploration_episodes} exploration "
            f"episodes of {protocol.n_episodes}; give --n-tasks, --n-episodes, --n-exploration-episodes to change them)"
        ) from error


def _evaluate(args: argparse.Namespace) -> dict[str, Any]:
    from sb3_trmrl.evaluation import evaluate_meta

    _apply_protocol(args)
    model_path = Path(args.model)
    model, spec = _load_for_evaluation(args)
    start = time.perf_counter()
    result = evaluate_meta(model, spec, record_features=args.features)
    print(result.table())
    print(f"({time.perf_counter() - start:.1f} s)")
    default = META_TEST_FILE if args.protocol == "paper" else f"meta_test_{args.protocol}.json"  # plot reads the first
    output = result.save(Path(args.output) if args.output else model_path.parent / default)
    print(f"Wrote {output}")
    return result.to_dict()


def _video(args: argparse.Namespace) -> dict[str, Any]:
    from sb3_trmrl.video import record_trial

    model, spec = _load_for_evaluation(args)
    name = f"trial_{args.split}_task{args.task}of{args.n_tasks}{'_stochastic' if args.stochastic else ''}.mp4"
    output = args.output or str(Path(args.model).parent / name)
    summary = record_trial(model, spec, output, task=args.task, fps=args.fps)
    print(f"Task {summary['task']}: episode returns {summary['episode_returns']}")
    if summary["episode_successes"] is not None:
        print(f"successes {summary['episode_successes']}")
    print(f"Wrote {summary['output']} ({summary['frames']} frames)")
    return summary


def _trial_hyperparams(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """
    ``train --storage S --study-name N --trial-id K`` (or ``--best``): that trial's hyper-parameters over the entry's
    (its ``policy_kwargs`` merged into the entry's), and what ``config.yml`` records of the trial.
    """
    if args.trial_id is None and not args.best:
        if args.storage or args.study_name:
            raise ValueError("--storage and --study-name pick a trial with --trial-id K or --best")
        return {}, None
    if not (args.storage and args.study_name):
        raise ValueError("--trial-id / --best need --storage and --study-name")
    if args.trial_id is not None and args.best:
        raise ValueError("give --trial-id K or --best, not both")
    from sb3_trmrl.studies import load_trial, trial_summary
    from sb3_trmrl.training import CONFIG_DIR, METHODS, evaluate_string, load_hyperparams
    from sb3_trmrl.zoo import convert_trmrl_params

    trial = load_trial(args.storage, args.study_name, args.trial_id)
    if "d_model" not in trial.params:
        raise ValueError(f"Trial {trial.number} of {args.study_name!r} was not sampled by sb3-trmrl optimize's TrMRL sampler")
    sampled = convert_trmrl_params(trial.params)
    entry = load_hyperparams(args.conf_file or CONFIG_DIR / METHODS[args.method][1], args.env_id)
    base_kwargs = evaluate_string(entry.get("policy_kwargs")) or {}
    sampled["policy_kwargs"] = {**base_kwargs, **sampled["policy_kwargs"]}
    record = {"storage": str(args.storage), "study_name": args.study_name, **trial_summary(trial)}
    return sampled, {"trial": record}


def _train(args: argparse.Namespace) -> Path:
    from sb3_trmrl.training import train

    trial_params, extra = _trial_hyperparams(args)
    start = time.perf_counter()
    signal.signal(signal.SIGTERM, _interrupt)  # a batch system's stop: the same message and checkpoint as Ctrl-C
    _, run = train(
        args.env_id,
        method=args.method,
        conf_file=args.conf_file,
        seed=args.seed,
        n_timesteps=args.timesteps,
        log_folder=args.log_folder,
        save_freq=args.save_freq,
        resume=args.resume,
        progress_bar=not args.no_progress,
        device=args.device,
        verbose=args.verbose,
        overrides={**trial_params, **key_values(args.params)},
        meta_eval_freq=args.eval_freq,
        meta_eval_tasks=args.eval_tasks,
        meta_eval_episodes=args.eval_episodes,
        meta_eval_split=args.eval_split,
        max_time_s=args.max_time,
        extra_config=extra,
    )
    print(f"Trained in {time.perf_counter() - start:.0f} s; run folder: {run.folder}")
    return run.folder


def _plot(args: argparse.Namespace) -> None:
    from sb3_trmrl.plots import plot_run

    for path in plot_run(args.run):
        print(f"Wrote {path}")


def _main_job(args: argparse.Namespace) -> None:
    """
    Train TrMRL on the default task, meta-evaluate it on held-out tasks under the paper's protocol, say how it
    compares with the memoryless bound (PointGoal), write the plots.
    """
    from sb3_trmrl.evaluation import META_TEST_PROTOCOLS, evaluate_meta
    from sb3_trmrl.plots import memoryless_bound, plot_run
    from sb3_trmrl.training import train

    protocol = META_TEST_PROTOCOLS["paper"]
    print(
        f"sb3_trmrl main job: train TrMRL on {args.env_id}, meta-evaluate on {protocol.n_tasks} held-out tasks x "
        f"{protocol.n_episodes} episodes, plot."
    )
    start = time.perf_counter()
    model, run = train(
        args.env_id,
        seed=args.seed,
        n_timesteps=args.timesteps,
        log_folder=args.log_folder,
        device=args.device,
        verbose=0,
        meta_eval_freq=args.eval_freq,
    )
    print(f"Trained in {time.perf_counter() - start:.0f} s; run folder: {run.folder}")
    result = evaluate_meta(model, run.meta_test_spec(protocol=protocol), record_features=True)
    print(result.table())
    result.save(RunFolder(run.folder).meta_test_path)
    bound = memoryless_bound(args.env_id, run.eval_env_kwargs())
    if bound is not None:
        returns = np.asarray(result.returns_per_episode)
        verdict = "beaten in every episode" if (returns > bound).all() else "NOT beaten in every episode"
        print(
            f"Memoryless bound: {bound:.2f} per episode (the best any policy that ignores its rewards can expect). "
            f"TrMRL: {returns.min():.2f} to {returns.max():.2f} per episode: {verdict}."
        )
    _print_online_adaptation(result.reward_per_step, protocol.n_episodes, bound)
    for path in plot_run(run.folder):
        print(f"Wrote {path}")


def _print_online_adaptation(reward_per_step: list[float], n_episodes: int, bound: float | None) -> None:
    """
    What adapts when the table's episodes are all alike: the reward per step within episode 1, its first steps (the
    window empty, the task unknown) against its last (the task inferred from the rewards in the window).
    """
    steps = len(reward_per_step) // n_episodes
    quarter = max(1, steps // 4)
    first, last = np.mean(reward_per_step[:quarter]), np.mean(reward_per_step[steps - quarter : steps])
    print(
        f"Adaptation within an episode (mean reward per step over the tasks): steps 1-{quarter}: {first:.2f}, steps "
        f"{steps - quarter + 1}-{steps}: {last:.2f}"
        + (f"; a memoryless policy's bound averages {bound / steps:.2f} per step" if bound is not None else "")
        + ". The window is cleared at every episode, so each episode adapts anew and the table's rows are alike."
    )


def _add_meta_test_arguments(parser: argparse.ArgumentParser, n_episodes: int | None) -> None:
    """
    The model, env and meta-test flags that :func:`_load_for_evaluation` reads (``evaluate`` and ``video``);
    ``n_episodes=None``: the flags default to a ``--protocol`` preset (``evaluate``).
    """
    from sb3_trmrl.evaluation import META_TEST_PROTOCOLS

    parser.add_argument("model", help="a model .zip (its run folder's settings and VecNormalize stats are used)")
    parser.add_argument("env_id")
    if n_episodes is None:
        parser.add_argument(
            "--protocol",
            default="paper",
            choices=sorted(META_TEST_PROTOCOLS),
            help="the defaults of --n-tasks, --n-episodes, --n-exploration-episodes and --stochastic: "
            + "; ".join(f"{name}: {protocol.description}" for name, protocol in sorted(META_TEST_PROTOCOLS.items())),
        )
        parser.add_argument(
            "--n-exploration-episodes",
            type=int,
            default=None,
            help="leading episodes per trial left out of the printed evaluation success (they still run)",
        )
        parser.add_argument(
            "--stochastic",
            action=argparse.BooleanOptionalAction,
            default=None,
            help="sample actions, or --no-stochastic: the mean action (default: --protocol's)",
        )
    n_tasks = None if n_episodes is None else 20
    parser.add_argument("--n-tasks", type=int, default=n_tasks, help="held-out tasks of the meta-test")
    parser.add_argument("--n-episodes", type=int, default=n_episodes)
    parser.add_argument("--split", default="test", choices=SPLITS)
    parser.add_argument("--seed", type=int, default=0)
    if n_episodes is not None:
        parser.add_argument("--stochastic", action="store_true", help="sample actions (default: mean action)")
    parser.add_argument("--env-kwargs", nargs="*", help="key:value, e.g. velocity_range:(3,4) for the OOD test")
    parser.add_argument("--vecnormalize", default=None, help="VecNormalize stats (.pkl)")
    add_device_argument(parser)


def _parser() -> argparse.ArgumentParser:
    from sb3_trmrl import __version__
    from sb3_trmrl.training import METHODS

    parser = OneLineParser(prog="sb3-trmrl", description="TrMRL meta-RL on Stable-Baselines3")
    parser.add_argument("--version", action="version", version=f"sb3-trmrl {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    train = commands.add_parser("train", help="train from a zoo config (checkpoints, TensorBoard, resume)")
    train.add_argument("env_id")
    train.add_argument("--method", default="trmrl", choices=sorted(METHODS), help="picks the algorithm and config file")
    train.add_argument("--conf-file", default=None, help="RL-Zoo yaml file (default: the method's file in zoo_configs/)")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument(
        "--timesteps",
        type=env_steps,
        default=None,
        help="total env steps, e.g. 1e5 (default: the config's n_timesteps; --resume: the run's)",
    )
    train.add_argument("--log-folder", default="logs")
    train.add_argument("--save-freq", type=int, default=50_000, help="checkpoint every N env steps")
    train.add_argument(
        "--resume",
        nargs="?",
        const=True,
        default=False,
        metavar="RUN_FOLDER",
        help="continue from the latest run folder's newest checkpoint, or from RUN_FOLDER's",
    )
    train.add_argument(
        "--max-time",
        type=duration,
        default=None,
        help="stop at the first policy update after this much training (3600, 90m, 2.5h: a batch job's time limit),"
        " with a checkpoint there and without the final model; --resume goes on from it",
    )
    train.add_argument("--eval-freq", type=int, default=0, help="meta-evaluate every N env steps (0: never)")
    train.add_argument("--eval-tasks", type=int, default=5)
    train.add_argument("--eval-episodes", type=int, default=2)
    train.add_argument(
        "--eval-split",
        default="test",
        choices=SPLITS,
        help="train: meta-evaluate (and pick best/) on training-distribution tasks, not the held-out ones",
    )
    train.add_argument("--params", nargs="*", help="override config entries, key:value")
    train.add_argument("--storage", default=None, help="a study's storage (.log journal, postgresql://..., sqlite:///...)")
    train.add_argument("--study-name", default=None, help="the study of --trial-id / --best")
    train.add_argument("--trial-id", type=int, default=None, help="train with this trial's hyper-parameters (its number)")
    train.add_argument("--best", action="store_true", help="train with the study's best trial's hyper-parameters")
    train.add_argument("--no-progress", action="store_true")
    add_device_argument(train)
    train.add_argument("--verbose", type=int, default=1)
    train.set_defaults(handler=_train)

    evaluate = commands.add_parser("evaluate", help="meta-test a model on held-out tasks (table + JSON)")
    _add_meta_test_arguments(evaluate, n_episodes=None)  # --protocol's
    evaluate.add_argument(
        "--output", default=None, help="JSON path (default beside the model: meta_test.json, meta_test_<protocol>.json)"
    )
    evaluate.add_argument("--features", action="store_true", help="also save the working-memory features (for the PCA plot)")
    evaluate.set_defaults(handler=_evaluate)

    plot = commands.add_parser("plot", help="PNG plots of a run folder")
    plot.add_argument("run", help="run folder (logs/<method>/<env_id>_<seed>)")
    plot.set_defaults(handler=_plot)

    video = commands.add_parser("video", help="a video of one trial of evaluate's meta-test (one task, its episodes)")
    _add_meta_test_arguments(video, n_episodes=2)
    video.add_argument("--task", type=int, default=0, help="which of evaluate's --n-tasks tasks (0 .. n_tasks-1)")
    video.add_argument(
        "--output", default=None, help=".mp4 or .gif (default: trial_<split>_task<k>of<n>[_stochastic].mp4 by the model)"
    )
    video.add_argument("--fps", type=int, default=None, help="default: the env's render_fps")
    video.set_defaults(handler=_video)

    # Listed for --help; main() hands their arguments to the zoo's scripts untouched.
    commands.add_parser("record-video", help="rl_zoo3.record_video with the TrMRL ids registered (the zoo's arguments)")
    commands.add_parser(
        "optimize",
        help="rl_zoo3.train -optimize with a TrMRLPolicy sampler (transformer included; the zoo's arguments), on a"
        " fault-tolerant study (--heartbeat-interval SECONDS, default 60)",
    )
    commands.add_parser("ablate", help="the paper's ablation studies (Appendix D) as shared grid studies: ablate --help")

    job = commands.add_parser("main", help="the README's main job: train + meta-evaluate + plot on the default task")
    job.add_argument("--env-id", default=MAIN_ENV_ID)
    job.add_argument("--timesteps", type=env_steps, default=None, help="total env steps, e.g. 2e5")
    job.add_argument("--seed", type=int, default=0)
    job.add_argument("--log-folder", default="logs")
    job.add_argument("--eval-freq", type=int, default=50_000)
    add_device_argument(job)
    job.set_defaults(handler=_main_job)
    return parser


#: the errors that a user's input or a missing extra causes: printed as one line (``SB3_TRMRL_TRACEBACK=1`` shows the
#: traceback)
USER_ERRORS = (ValueError, TypeError, FileNotFoundError, BlockingIOError, KeyError, ImportError)


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``sb3-trmrl`` and ``python -m sb3_trmrl``."""
    import sb3_trmrl  # noqa: F401  (registers the env ids and the policy alias)

    argv = sys.argv[1:] if argv is None else argv
    try:
        if argv[:1] in (["record-video"], ["optimize"]):  # everything after it belongs to the zoo's own parser
            from sb3_trmrl.zoo import optimize, record_video

            (record_video if argv[0] == "record-video" else optimize)(argv[1:])
            return
        if argv[:1] == ["ablate"]:
            from sb3_trmrl.ablations import main as ablate

            ablate(argv[1:])
            return
        args = _parser().parse_args(argv)
        args.handler(args)
    except KeyboardInterrupt:  # training said how to resume
        raise SystemExit(130) from None
    except USER_ERRORS as error:
        if os.environ.get("SB3_TRMRL_TRACEBACK"):
            raise
        message = error.args[0] if isinstance(error, KeyError) and error.args else str(error)
        message = message.split(" was raised from the environment creator for ")[0]  # gymnasium's suffix: noise here
        raise SystemExit(f"sb3-trmrl: error: {message}") from None
