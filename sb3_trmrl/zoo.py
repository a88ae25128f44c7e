"""What the RL Zoo lacks for sb3_trmrl: launchers for its scripts that have no ``--gym-packages`` flag."""

from __future__ import annotations

import runpy
import sys

__all__ = ["record_video"]


def record_video(argv: list[str]) -> None:
    """
    Run ``rl_zoo3.record_video`` with the ``TrMRL-*`` ids registered (it has no ``--gym-packages`` flag).

    ``sb3-trmrl record-video --algo ppo --env TrMRL-PointGoal-v0 -f logs -n 200`` takes the zoo's own
    arguments. MuJoCo rendering needs a working ``MUJOCO_GL`` backend (e.g. ``egl``).

    :param argv: the arguments of ``rl_zoo3.record_video``
    """
    import sb3_trmrl  # noqa: F401  (registers the env ids before the zoo looks them up)

    saved = sys.argv
    sys.argv = ["rl_zoo3.record_video", *argv]
    try:
        runpy.run_module("rl_zoo3.record_video", run_name="__main__")
    finally:
        sys.argv = saved
