"""HalfCheetahVel, HalfCheetahDir and AntDir on gymnasium's MuJoCo v5 envs (reward recomputed from ``info``).

Definitions follow the official TrMRL code (``src/garage/envs/mujoco/half_cheetah_vel_env.py``,
``half_cheetah_dir_env.py``, ``ant_dir.py``): cheetah goal velocity ~ U[0, 3],
reward -|v - v*| - 0.05‖a‖²; cheetah direction ±1, reward d·v - 0.05‖a‖²; Ant forward/backward (or the
paper code's ±1-radian angles), reward d·v - 0.5‖a‖² - 5e-4·contact + 1 (survive); 200-step inner episodes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import EzPickle

try:
    from gymnasium.envs.mujoco.ant_v5 import AntEnv
    from gymnasium.envs.mujoco.half_cheetah_v5 import HalfCheetahEnv
except ImportError as error:  # pragma: no cover - depends on the installed extras
    raise ImportError("The TrMRL MuJoCo envs need MuJoCo: pip install 'sb3_trmrl[mujoco]' (mujoco==3.3.0)") from error

from sb3_trmrl.tasks import ContinuousTaskSampler, DiscreteTaskSampler
from sb3_trmrl.utils import check_choice

__all__ = [
    "ANT_DIRECTION_MODES",
    "AntDirEnv",
    "HalfCheetahDirEnv",
    "HalfCheetahVelEnv",
]

ANT_DIRECTION_MODES = ("forward_backward", "angle")


class HalfCheetahVelEnv(HalfCheetahEnv):
    """
    HalfCheetah-v5 running at a hidden goal velocity v* (ctrl cost 0.05): reward -|v_x - v*| - 0.05‖a‖².

    :param velocity_range: train distribution of v* (the paper: (0, 3); its OOD test: (3, 4))
    :param n_test_tasks: number of held-out goal velocities, evenly spread over ``velocity_range``
    :param kwargs: passed to ``HalfCheetahEnv`` (e.g. ``render_mode``)
    """

    def __init__(self, velocity_range: tuple[float, float] = (0.0, 3.0), n_test_tasks: int = 20, **kwargs: Any) -> None:
        if not isinstance(velocity_range, tuple | list) or len(velocity_range) != 2:
            raise ValueError(f"velocity_range must be (low, high), got {velocity_range!r}")
        self.task_sampler = ContinuousTaskSampler("goal_velocity", velocity_range[0], velocity_range[1], n_test_tasks)
        kwargs.setdefault("ctrl_cost_weight", 0.05)
        super().__init__(**kwargs)
        EzPickle.__init__(self, velocity_range, n_test_tasks, **kwargs)  # pickle / deepcopy: this class's arguments
        self._goal_velocity = float(np.mean(velocity_range))

    def set_task(self, task: float) -> None:
        """:param task: goal velocity v*"""
        self._goal_velocity = float(task)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:  # type: ignore[override]
        obs, _, terminated, truncated, info = super().step(action)
        reward = -abs(info["x_velocity"] - self._goal_velocity) + info["reward_ctrl"]
        return obs, float(reward), terminated, truncated, info


class HalfCheetahDirEnv(HalfCheetahEnv):
    """
    HalfCheetah-v5 running in a hidden direction d ∈ {-1, +1} (ctrl cost 0.05): reward d·v_x - 0.05‖a‖².

    :param kwargs: passed to ``HalfCheetahEnv``
    """

    def __init__(self, **kwargs: Any) -> None:
        self.task_sampler = DiscreteTaskSampler("direction", (-1.0, 1.0))
        kwargs.setdefault("ctrl_cost_weight", 0.05)
        super().__init__(**kwargs)
        EzPickle.__init__(self, **kwargs)  # pickle / deepcopy: this class's arguments, not HalfCheetahEnv's
        self._direction = 1.0

    def set_task(self, task: float) -> None:
        """:param task: direction ±1"""
        self._direction = float(task)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:  # type: ignore[override]
        obs, _, terminated, truncated, info = super().step(action)
        reward = self._direction * info["x_velocity"] + info["reward_ctrl"]
        return obs, float(reward), terminated, truncated, info


class AntDirEnv(AntEnv):
    """
    Ant-v5 (27-dim obs, ctrl 0.5, contact 5e-4, survive 1) walking in a hidden direction d ∈ {-1, +1}.

    ``direction_mode="forward_backward"`` (default, ProMP/PEARL): reward d·v_x + ctrl + contact + survive.
    ``direction_mode="angle"`` (the TrMRL/VariBAD code's quirk): d is an angle in radians, the target
    direction is (cos d, sin d), i.e. ±57° from +x, and the forward term is v_xy·(cos d, sin d).
    A fall (torso z outside [0.2, 1]) terminates the inner episode.

    :param direction_mode: ``"forward_backward"`` or ``"angle"``
    :param kwargs: passed to ``AntEnv``
    """

    def __init__(self, direction_mode: str = "forward_backward", **kwargs: Any) -> None:
        check_choice("direction_mode", direction_mode, ANT_DIRECTION_MODES)
        self.direction_mode = direction_mode
        self.task_sampler = DiscreteTaskSampler("direction", (-1.0, 1.0))
        kwargs.setdefault("include_cfrc_ext_in_observation", False)
        super().__init__(**kwargs)
        EzPickle.__init__(self, direction_mode, **kwargs)  # pickle / deepcopy: this class's arguments
        self._target = np.array([1.0, 0.0])

    def set_task(self, task: float) -> None:
        """:param task: direction ±1 (or angle ±1 rad with ``direction_mode="angle"``)"""
        if self.direction_mode == "angle":
            self._target = np.array([np.cos(task), np.sin(task)])
        else:
            self._target = np.array([float(task), 0.0])

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:  # type: ignore[override]
        obs, _, terminated, truncated, info = super().step(action)
        forward = self._target[0] * info["x_velocity"] + self._target[1] * info["y_velocity"]
        reward = forward + info["reward_ctrl"] + info["reward_contact"] + info["reward_survive"]
        return obs, float(reward), terminated, truncated, info
