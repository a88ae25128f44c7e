"""The TrMRL working-memory observation layout, defined once and imported everywhere else.

A window observation is ``{"transitions": (N, D), "mask": (N,)}``; each row of ``transitions`` is a token
``[s_t, a_{t-1}, r_{t-1}, done_{t-1}]``, the oldest valid token first, the current one last, zero
right-padding after it, and ``mask`` is 1 on the valid rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

__all__ = ["MASK_KEY", "TRANSITIONS_KEY", "TransitionLayout", "check_window_space", "current_token"]

TRANSITIONS_KEY = "transitions"
MASK_KEY = "mask"


@dataclass(frozen=True)
class TransitionLayout:
    """
    Offsets of one token ``[s_t, a_{t-1}, r_{t-1}, done_{t-1}]`` (the RL² pairing of the paper's code).

    >>> layout = TransitionLayout(obs_dim=17, action_dim=6)
    >>> layout.token_dim, layout.action, layout.reward, layout.done
    (25, slice(17, 23, None), 23, 24)
    >>> layout.observation_space(5)[TRANSITIONS_KEY].shape
    (5, 25)

    :param obs_dim: size of the inner env's (flat) observation ``s_t``
    :param action_dim: size of the (flat) action ``a_{t-1}``
    """

    obs_dim: int
    action_dim: int

    def __post_init__(self) -> None:
        if self.obs_dim < 1 or self.action_dim < 1:
            raise ValueError(f"obs_dim and action_dim must be >= 1, got {self.obs_dim!r} and {self.action_dim!r}")

    @property
    def token_dim(self) -> int:
        """Length D of one token."""
        return self.obs_dim + self.action_dim + 2

    @property
    def state(self) -> slice:
        """Slice of ``s_t`` inside a token."""
        return slice(0, self.obs_dim)

    @property
    def action(self) -> slice:
        """Slice of the previous action ``a_{t-1}`` inside a token."""
        return slice(self.obs_dim, self.obs_dim + self.action_dim)

    @property
    def reward(self) -> int:
        """Index of the previous (raw) reward ``r_{t-1}``."""
        return self.obs_dim + self.action_dim

    @property
    def done(self) -> int:
        """Index of the previous done flag ``done_{t-1}``."""
        return self.obs_dim + self.action_dim + 1

    def write_token(self, out: np.ndarray, obs: np.ndarray, action: np.ndarray | None, reward: float, done: float) -> None:
        """
        Write one token into the row ``out`` (shape ``(D,)``) in place.

        :param out: destination row
        :param obs: current state ``s_t``
        :param action: previous action, ``None`` for a zero action (first token of an episode)
        :param reward: previous reward
        :param done: previous done flag (0 or 1)
        """
        out[self.state] = np.ravel(obs)
        if action is None:
            out[self.action] = 0.0
        else:
            out[self.action] = np.ravel(action)
        out[self.reward] = reward
        out[self.done] = done

    def observation_space(self, n_transitions: int) -> spaces.Dict:
        """
        The float32 Dict space of a window of ``n_transitions`` tokens.

        :param n_transitions: window length N
        :return: ``Dict(transitions=Box(N, D), mask=Box(0, 1, (N,)))``
        """
        return spaces.Dict(
            {
                TRANSITIONS_KEY: spaces.Box(-np.inf, np.inf, shape=(n_transitions, self.token_dim), dtype=np.float32),
                MASK_KEY: spaces.Box(0.0, 1.0, shape=(n_transitions,), dtype=np.float32),
            }
        )


_HOW_TO_GET_IT = (
    "Use a registered env id such as 'TrMRL-HalfCheetahVel-v0' (after `import sb3_trmrl`) or wrap your env with "
    "sb3_trmrl.wrappers.TransitionWindowWrapper."
)


def check_window_space(observation_space: Any) -> tuple[int, int]:
    """
    Check that ``observation_space`` is an sb3_trmrl window space and return its ``(N, D)``.

    :param observation_space: the space to check
    :return: ``(n_transitions, token_dim)``
    :raises TypeError: when it is not ``Dict(transitions=Box(N, D), mask=Box(N,))``
    """
    if not isinstance(observation_space, spaces.Dict) or set(observation_space.spaces) != {TRANSITIONS_KEY, MASK_KEY}:
        raise TypeError(
            f"TrMRL expects a Dict observation space with keys {TRANSITIONS_KEY!r} (N, D) and {MASK_KEY!r} (N,), "
            f"got {observation_space!r}. {_HOW_TO_GET_IT}"
        )
    transitions, mask = observation_space[TRANSITIONS_KEY], observation_space[MASK_KEY]
    if not isinstance(transitions, spaces.Box) or len(transitions.shape) != 2:
        raise TypeError(f"{TRANSITIONS_KEY!r} must be a Box of shape (N, D), got {transitions!r}. {_HOW_TO_GET_IT}")
    if not isinstance(mask, spaces.Box) or mask.shape != transitions.shape[:1]:
        raise TypeError(
            f"{MASK_KEY!r} must be a Box of shape ({transitions.shape[0]},) matching {TRANSITIONS_KEY!r}, got {mask!r}. "
            f"{_HOW_TO_GET_IT}"
        )
    n_transitions, token_dim = transitions.shape
    return int(n_transitions), int(token_dim)


def current_token(window: dict[str, np.ndarray]) -> np.ndarray:
    """
    The current (last valid) token of one window observation, a view of shape ``(D,)``.

    :param window: ``{"transitions": (N, D), "mask": (N,)}``
    """
    return window[TRANSITIONS_KEY][int(window[MASK_KEY].sum()) - 1]
