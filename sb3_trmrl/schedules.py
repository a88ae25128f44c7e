"""The paper's learning-rate schedule and the value function's own learning rate, for stock SB3 PPO.

The official code decays the learning rate geometrically from ``lr`` to ``factor · lr`` over iterations E₀…E₁, then
keeps it constant (its ``LRDecayOptimizerWrapper``, Melo 2022, Appendix B); :class:`GeometricDecaySchedule` is that
schedule as SB3 takes one, a function of the remaining progress. SB3 sets one learning rate on every parameter group
at each update; :func:`lr_scaled` makes an optimiser class that multiplies each group's rate by its ``lr_scale``, so
the value function can learn at its own rate (the paper's two optimisers, as far as one loss allows).
"""

from __future__ import annotations

import math
from typing import Any

import torch as th

__all__ = ["GeometricDecaySchedule", "lr_scaled"]


class GeometricDecaySchedule:
    """
    ``initial`` until iteration ``start``, then × ``factor^(1/(end-start))`` per iteration until ``end``, then
    ``initial · factor``; iterations are PPO updates, ``iterations`` of them in the run.

    >>> schedule = GeometricDecaySchedule(3e-5, 0.1, start=100, end=750, iterations=2500)  # HalfCheetahVel's
    >>> [f"{schedule(1 - k / 2500):.2e}" for k in (0, 100, 425, 750, 2499)]
    ['3.00e-05', '3.00e-05', '9.49e-06', '3.00e-06', '3.00e-06']

    :param initial: the learning rate before the decay
    :param factor: the final learning rate over the initial one (0 < factor)
    :param start: the first iteration of the decay (E₀)
    :param end: its last iteration (E₁ > E₀)
    :param iterations: the run's number of PPO updates (budget / (n_steps × n_envs))
    """

    def __init__(self, initial: float, factor: float, start: int, end: int, iterations: int) -> None:
        if not (initial > 0 and factor > 0 and 0 <= start < end and iterations > 0):
            raise ValueError(
                f"GeometricDecaySchedule needs initial > 0, factor > 0, 0 <= start < end, iterations > 0; got "
                f"initial={initial!r}, factor={factor!r}, start={start!r}, end={end!r}, iterations={iterations!r}"
            )
        self.initial, self.factor, self.start, self.end, self.iterations = initial, factor, start, end, iterations

    def __call__(self, progress_remaining: float) -> float:
        iteration = math.floor((1.0 - progress_remaining) * self.iterations + 1e-9)
        fraction = min(max((iteration - self.start) / (self.end - self.start), 0.0), 1.0)
        return self.initial * self.factor**fraction

    def __repr__(self) -> str:
        return f"GeometricDecaySchedule({self.initial!r}, {self.factor!r}, {self.start!r}, {self.end!r}, {self.iterations!r})"

    @classmethod
    def from_string(cls, text: str) -> GeometricDecaySchedule:
        """
        The yaml form ``decay_<lr>_<factor>_<start>_<end>_<iterations>`` (``decay_3e-5_0.1_100_750_2500``).

        :raises ValueError: naming the text and the form
        """
        parts = text.split("_")
        try:
            if parts[0] != "decay" or len(parts) != 6:
                raise ValueError
            return cls(float(parts[1]), float(parts[2]), int(parts[3]), int(parts[4]), int(parts[5]))
        except ValueError as error:
            raise ValueError(
                f"Unknown schedule {text!r}; the paper's decay is 'decay_<lr>_<factor>_<start>_<end>_<iterations>',"
                " e.g. 'decay_3e-5_0.1_100_750_2500'"
            ) from error


def lr_scaled(optimizer_class: type[th.optim.Optimizer]) -> type[th.optim.Optimizer]:
    """
    ``optimizer_class`` whose steps use each parameter group's ``lr × lr_scale`` (default scale 1), whatever
    learning rate SB3 last set on the groups.

    :param optimizer_class: a torch optimiser class (AdamW, Adam, ...)
    :return: its subclass
    """
    if getattr(optimizer_class, "_lr_scaled", False):
        return optimizer_class

    def step(self: Any, closure: Any = None) -> Any:
        rates = [group["lr"] for group in self.param_groups]
        for group in self.param_groups:
            group["lr"] = group["lr"] * group.get("lr_scale", 1.0)
        try:
            return optimizer_class.step(self, closure)
        finally:
            for group, rate in zip(self.param_groups, rates, strict=True):
                group["lr"] = rate

    return type(f"LRScaled{optimizer_class.__name__}", (optimizer_class,), {"step": step, "_lr_scaled": True})
