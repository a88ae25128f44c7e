"""Validators of user input and the split names, as SB3's ``common/utils.py``: nothing else belongs here."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch as th

__all__ = ["SPLITS", "check_choice", "check_device", "check_env_steps", "check_positive_int", "check_seed"]

#: the task splits: training distribution and fixed held-out tasks
SPLITS = ("train", "test")


def check_choice(name: str, value: Any, allowed: Sequence[Any]) -> None:
    """
    Raise a ``ValueError`` naming ``value`` and the allowed ones when ``value`` is not in ``allowed``.

    :param name: argument name, for the message
    :param value: the value given
    :param allowed: the allowed values
    """
    if value not in allowed:
        raise ValueError(f"Unknown {name} {value!r}; expected one of {list(allowed)!r}")


def check_positive_int(name: str, value: Any) -> int:
    """
    Return ``value`` as an int, or raise a ``ValueError`` naming it when it is not an int >= 1.

    :param name: argument name, for the message
    :param value: the value given
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    return int(value)


def check_env_steps(name: str, value: Any) -> None:
    """
    Raise a ``ValueError`` naming ``value`` when it is not a positive int number of env steps.

    :param name: argument name, for the message
    :param value: the value given
    """
    if not (isinstance(value, int) and value > 0):
        raise ValueError(f"{name} must be a positive number of env steps, got {value!r}")


def check_seed(name: str, value: Any) -> int:
    """
    Return ``value`` as an int, or raise a ``ValueError`` naming it when it is not an int in [0, 2**32) (numpy's
    and gymnasium's seeding refuse the others, deep inside the first env's reset or SB3's ``set_random_seed``).

    :param name: argument name, for the message
    :param value: the value given
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not 0 <= value < 2**32:
        raise ValueError(f"{name} must be an int >= 0 (and < 2**32), got {value!r}")
    return int(value)


def check_device(device: Any) -> str | th.device:
    """
    Return ``device``, or raise a ``ValueError`` naming it when torch does not know it (``"auto"`` is SB3's: CUDA
    when available).

    :param device: ``"auto"``, ``"cpu"``, ``"cuda"``, ``"cuda:1"``, a ``torch.device``, ...
    """
    if isinstance(device, th.device) or device == "auto":
        return device
    try:
        th.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(
            f"Unknown device {device!r}; expected 'auto', 'cpu', 'cuda', 'cuda:N' or another torch device"
        ) from None
    return device
