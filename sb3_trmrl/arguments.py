"""The command-line argument types and the parser class that ``sb3-trmrl`` and ``sb3-trmrl ablate`` share."""

from __future__ import annotations

import argparse
import ast
from typing import Any, NoReturn

from sb3_trmrl.utils import check_device

__all__ = ["OneLineParser", "add_device_argument", "duration", "env_steps", "key_values", "torch_device"]


def key_values(pairs: list[str] | None, strings: bool = True) -> dict[str, Any]:
    """
    ``key:value`` command-line pairs; values are Python literals (``split:'test'``, ``velocity_range:(3,4)``).

    :param pairs: the pairs
    :param strings: keep a value that is not a literal as a string (as the zoo's ``-params`` does:
        ``policy_kwargs:dict(preset='cpu')``); without it such a value is an error
    :raises ValueError: on a pair without ``:``, or a value that is not a literal when ``strings`` is off
    """
    result: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, value = pair.partition(":")
        if not sep:
            raise ValueError(f"Expected key:value, got {pair!r}")
        try:
            result[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            if not strings:
                raise ValueError(f"{pair!r}: {value!r} is not a Python literal") from None
            result[key] = value
    return result


def torch_device(text: str) -> str:
    """
    A command-line torch device (``auto``, ``cpu``, ``cuda``, ``cuda:1``, ...).

    :param text: the argument
    :return: the device as given
    :raises argparse.ArgumentTypeError: naming the bad value and the allowed ones
    """
    try:
        check_device(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    import torch as th

    if text.startswith("cuda") and not th.cuda.is_available():  # SB3 would train on the CPU and say nothing
        raise argparse.ArgumentTypeError(
            f"{text!r}: CUDA is not available on this machine (torch {th.__version__}); use --device cpu or auto"
        )
    return text


def env_steps(text: str) -> int:
    """
    A command-line number of env steps: a whole number, written as the yaml files do (``10000``, ``1e4``, ``2e6``).

    :param text: the argument
    :raises argparse.ArgumentTypeError: naming the bad value
    """
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (1 <= value < float("inf") and value == int(value)):
        raise argparse.ArgumentTypeError(f"not a whole number of env steps >= 1: {text!r} (10000, 1e4, 2e6)")
    return int(value)


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line naming the command's ``--help``, not its usage block."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def add_device_argument(parser: argparse.ArgumentParser) -> None:
    """
    ``--device`` (a :func:`torch_device`, default ``auto``), as every command that builds or loads a model takes it.

    :param parser: the command's parser
    """
    parser.add_argument("--device", default="auto", type=torch_device, help="torch device (default auto: CUDA when available)")


def duration(text: str) -> float:
    """
    A command-line duration in seconds: a number of seconds, or one with the unit ``s``, ``m`` or ``h``
    (``3600``, ``90m``, ``2.5h``).

    :param text: the argument
    :return: seconds
    :raises argparse.ArgumentTypeError: naming the bad value
    """
    units = {"s": 1.0, "m": 60.0, "h": 3600.0}
    number, scale = (text[:-1], units[text[-1]]) if text[-1:] in units else (text, 1.0)
    try:
        seconds = float(number) * scale
    except ValueError:
        seconds = float("nan")
    if not seconds >= 0 or seconds == float("inf"):
        raise argparse.ArgumentTypeError(f"not a duration: {text!r} (seconds, or a number with s, m or h: 90m, 2.5h)")
    return seconds
