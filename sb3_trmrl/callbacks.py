"""Training callbacks of sb3_trmrl runs, as SB3's ``common/callbacks.py``: checkpoints after each policy update."""

from __future__ import annotations

import os
import time

from stable_baselines3.common.callbacks import CheckpointCallback

from sb3_trmrl.checkpoints import save_model_atomically, save_normalization_atomically

__all__ = ["CheckpointAfterUpdateCallback", "check_max_time"]


def check_max_time(max_time_s: float) -> float:
    """
    :param max_time_s: a training time limit in seconds
    :return: it, as a float
    :raises ValueError: when it is negative or NaN
    """
    if not max_time_s >= 0:  # also refuses NaN
        raise ValueError(f"max_time_s must be >= 0 seconds, got {max_time_s!r}")
    return float(max_time_s)


class CheckpointAfterUpdateCallback(CheckpointCallback):
    """
    SB3's ``CheckpointCallback`` (the same files and names: ``{name_prefix}_{steps}_steps.zip``,
    ``{name_prefix}_vecnormalize_{steps}_steps.pkl``), saving right after a policy update instead of within a
    rollout, and crash-safe: each file appears only once complete, the stats before the zip
    (:mod:`sb3_trmrl.checkpoints`), so a kill at any moment leaves no half-written checkpoint.

    An on-policy algorithm counts a rollout's steps in ``num_timesteps`` as it collects them and updates the policy
    on them at the rollout's end, so a checkpoint saved within a rollout (SB3's, even at its last step) holds
    steps the policy was never updated on, and a resume from it skips them: up to ``n_steps × n_envs``, one update
    per resume. This one saves at the first update at or past every ``save_freq`` calls (counted from the model's
    step 0, so a resumed run keeps its schedule) and at the end of training (if it trained since the last save).

    With ``max_time_s`` it also stops ``learn`` at the first update past that many seconds of training (a batch job's
    time limit), with a checkpoint there: a resume from it loses nothing but its envs' unfinished trials (a resume
    starts new ones). It can overrun the limit by one rollout and update (with any evaluation in them), and the time
    before ``learn`` starts (building the envs, loading a checkpoint) is not counted: leave a job a margin.

    :param save_freq: checkpoint every ``save_freq`` calls (each call is one step of every env)
    :param save_path: the checkpoint folder
    :param max_time_s: seconds of training after which to stop (0: after the first update; None: no limit)
    :param name_prefix: the checkpoint files' prefix
    :param save_vecnormalize: also save the VecNormalize stats, if the model's env has them
    :param verbose: 2 prints each checkpoint's path
    """

    def __init__(
        self,
        save_freq: int,
        save_path: str | os.PathLike,
        max_time_s: float | None = None,
        name_prefix: str = "rl_model",
        save_vecnormalize: bool = True,
        verbose: int = 0,
    ) -> None:
        if save_freq < 1:
            raise ValueError(f"save_freq must be >= 1 call, got {save_freq!r}")
        super().__init__(save_freq, str(save_path), name_prefix, save_vecnormalize=save_vecnormalize, verbose=verbose)
        self.max_time_s = None if max_time_s is None else check_max_time(max_time_s)
        #: the step count of the checkpoint the time limit stopped training at (None: not stopped)
        self.stopped_at: int | None = None
        self._start, self._saved_steps, self._first_rollout = 0.0, 0, True

    def _period(self, steps: int) -> int:
        """How many ``save_freq`` periods of calls ``steps`` env steps complete."""
        return steps // self.training_env.num_envs // self.save_freq

    def _save(self) -> None:
        self.num_timesteps = self.model.num_timesteps  # the names' step count: the model's, now
        path = self._checkpoint_path(extension="zip")
        normalization = self.model.get_vec_normalize_env()
        if self.save_vecnormalize and normalization is not None:  # first: the zip's appearance commits the checkpoint
            save_normalization_atomically(normalization, self._checkpoint_path("vecnormalize_", extension="pkl"))
        save_model_atomically(self.model, path)
        if self.verbose >= 2:
            print(f"Saving model checkpoint to {path}")
        self._saved_steps = self.num_timesteps

    def _on_training_start(self) -> None:
        self._start, self._saved_steps, self._first_rollout = time.monotonic(), self.model.num_timesteps, True
        self.stopped_at = None

    def _on_rollout_start(self) -> None:
        if self._first_rollout:  # before the first rollout of this learn call: no update yet
            self._first_rollout = False
            return
        time_up = self.max_time_s is not None and time.monotonic() - self._start >= self.max_time_s
        if time_up or self._period(self.model.num_timesteps) > self._period(self._saved_steps):
            self._save()
        if time_up:
            self.stopped_at = self.model.num_timesteps

    def _on_step(self) -> bool:
        return self.stopped_at is None

    def _on_training_end(self) -> None:
        # training ran to its budget: its last update has just been made (a stopped run saved its checkpoint); saved
        # off the schedule too, so that a resume to a larger budget goes on from here, not from the last multiple
        if self.stopped_at is None and self.model.num_timesteps > self._saved_steps:
            self._save()
