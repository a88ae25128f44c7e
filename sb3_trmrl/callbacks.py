"""Training callbacks of sb3_trmrl runs, as SB3's ``common/callbacks.py``: checkpoints after each policy update, the
periodic meta-evaluation and progress lines for logs."""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
from stable_baselines3.common.utils import safe_mean
from stable_baselines3.common.vec_env import unwrap_vec_normalize

from sb3_trmrl.checkpoints import save_model_atomically, save_normalization_atomically
from sb3_trmrl.evaluation import MetaEvalResult, evaluate_meta, meta_eval_rank, read_meta_eval_log
from sb3_trmrl.meta_tests import EVALUATION_OWNED_KEYS, MetaTestProtocol, MetaTestSpec
from sb3_trmrl.utils import check_positive_int

__all__ = ["CALLBACK_PROTOCOL", "CheckpointAfterUpdateCallback", "MetaEvalCallback", "ProgressLineCallback", "check_max_time"]

#: what :class:`MetaEvalCallback` runs on an env id during training: few tasks and episodes, so that it stays cheap
CALLBACK_PROTOCOL = MetaTestProtocol(
    n_tasks=5, n_episodes=2, deterministic=True, description="the meta-eval callback's: 5 tasks x 2 episodes"
)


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


class ProgressLineCallback(BaseCallback):
    """
    One line of progress at the first policy update at or past every ``every`` env steps, and at the end of training:
    a progress display for logs (a batch job's, ``nohup``'s) where a progress bar is unreadable::

        ablate layers TrMRL-HalfCheetahVel-v0: 8, seed 1: 152000 of 1000000 env steps (15 %), 459 steps/s,
        rollout/ep_rew_mean -675.4

    (one line). Each line counts the steps the policy was updated on: a rollout that an early stop cut (a time limit,
    :class:`CheckpointAfterUpdateCallback`) is not counted, as a resume does not count it. The speed is this
    ``learn`` call's; ``rollout/ep_rew_mean`` is SB3's mean training-episode return (a trial's, for a ``TrMRL-*``
    id), left out before the first episode ends.

    :param every: env steps between lines (counted from the model's step 0, so a resumed run keeps its schedule)
    :param total: the run's budget in env steps, for the percentage
    :param prefix: the start of each line (e.g. the run's name and ``": "``)
    """

    def __init__(self, every: int, total: int, prefix: str = "") -> None:
        super().__init__(verbose=0)
        self.every, self.total = check_positive_int("every", every), check_positive_int("total", total)
        self.prefix = prefix
        self._start, self._start_steps, self._printed, self._collected = 0.0, 0, 0, 0

    def _on_training_start(self) -> None:
        self._start = time.monotonic()
        self._start_steps = self._printed = self._collected = self.model.num_timesteps

    def speed(self, steps: int) -> float | None:
        """
        :param steps: the env steps done
        :return: this ``learn`` call's env steps per second up to them, now (None at its start)
        """
        seconds = time.monotonic() - self._start
        return (steps - self._start_steps) / seconds if seconds > 0 else None

    def line(self, steps: int) -> str:
        """
        :param steps: the env steps done
        :return: the progress line for them, now
        """
        speed = self.speed(steps)
        rate = "" if speed is None else f", {speed:.0f} steps/s"
        returns = [info["r"] for info in self.model.ep_info_buffer or []]
        score = f", rollout/ep_rew_mean {safe_mean(returns):.1f}" if returns else ""
        return f"{self.prefix}{steps} of {self.total} env steps ({100 * steps / self.total:.0f} %){rate}{score}"

    def _print(self, steps: int) -> None:
        print(self.line(steps), flush=True)
        self._printed = steps

    def _on_rollout_start(self) -> None:  # after an update (or before the first rollout, at the steps printed)
        if self.model.num_timesteps // self.every > self._printed // self.every:
            self._print(self.model.num_timesteps)

    def _on_rollout_end(self) -> None:  # a complete rollout: the policy is updated on it next
        self._collected = self.model.num_timesteps

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        if self._collected > self._printed:
            self._print(self._collected)


class MetaEvalCallback(BaseCallback):
    """
    Run :func:`evaluate_meta` every ``eval_freq`` calls during ``learn`` and log ``meta_test/return_ep{k}``
    (and ``meta_test/success_ep{k}``; ``meta_train/...`` with ``split="train"``, so that a validation curve is
    never read as a held-out one) to SB3's logger; keep the best model (the first with the highest
    :func:`meta_eval_rank`: mean success, else mean return, over the trial's episodes, ties broken by the mean
    return) and append every result to ``log_path`` (JSON lines).

    :param env_id: the ``TrMRL-*`` id to evaluate on, or the whole meta-test (:class:`~sb3_trmrl.meta_tests.MetaTestSpec`;
        its normalisation is replaced by the training env's own at each evaluation)
    :param eval_freq: evaluate every ``eval_freq`` calls (each call is one step of every training env, as in
        SB3's ``EvalCallback``), counted from step 0 of the model, not of this ``learn`` call: a run resumed from a
        checkpoint keeps its schedule (SB3's ``EvalCallback`` restarts it)
    :param n_tasks: tasks of ``split`` per evaluation (small keeps it cheap; for an id, 5)
    :param n_episodes: sequential episodes per task (for an id, 2)
    :param split: task split (for an id, ``"test"``)
    :param env_kwargs: the training env kwargs (its trial settings ``split``, ``task_index`` and
        ``episodes_per_trial`` are replaced by the evaluation's; None, or only those: the spec's)
    :param wrapper_class: the training observation wrapper (baselines), or None
    :param best_model_save_path: folder for ``best_model.zip`` (and ``best_model_vecnormalize.pkl``), or None
    :param log_path: JSON-lines file of all results, or None
    :param deterministic: use the mean action (for an id, True)
    :param seed: evaluation seed (for an id, 0)
    :param verbose: 1 prints each result
    """

    def __init__(
        self,
        env_id: str | MetaTestSpec,
        eval_freq: int = 10_000,
        n_tasks: int | None = None,
        n_episodes: int | None = None,
        split: str | None = None,
        env_kwargs: dict[str, Any] | None = None,
        wrapper_class: Callable[[gym.Env], gym.Env] | None = None,
        best_model_save_path: str | None = None,
        log_path: str | None = None,
        deterministic: bool | None = None,
        seed: int | None = None,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        if env_kwargs is not None and not isinstance(env_kwargs, dict):
            raise TypeError(f"env_kwargs must be a dict, got {env_kwargs!r}")
        self.spec = MetaTestSpec.of(
            env_id,
            default_protocol=CALLBACK_PROTOCOL,
            n_tasks=n_tasks,
            n_episodes=n_episodes,
            deterministic=deterministic,
            split=split,
            seed=seed,
            env_kwargs={key: value for key, value in (env_kwargs or {}).items() if key not in EVALUATION_OWNED_KEYS} or None,
            wrapper_class=wrapper_class,
        )
        self.spec = dataclasses.replace(self.spec, normalization=None)  # each evaluation's is the training env's own
        self.eval_freq = check_positive_int("eval_freq", eval_freq)
        self.best_model_save_path, self.log_path = best_model_save_path, log_path
        self.best_rank = (-np.inf, -np.inf)
        self.last_result: MetaEvalResult | None = None
        if log_path is not None:  # resuming: keep the best rank seen so far
            self.best_rank = max(map(meta_eval_rank, read_meta_eval_log(log_path)), default=self.best_rank)

    @property
    def best_score(self) -> float:
        """The best model's score so far (mean success, else mean return; ``-inf`` before any evaluation)."""
        return self.best_rank[0]

    def _on_step(self) -> bool:
        # the model's step count in calls: ``n_calls`` on a fresh run, the same schedule on a resumed one
        if (self.num_timesteps // self.training_env.num_envs) % self.eval_freq == 0:
            self.evaluate()
        return True

    def evaluate(self) -> MetaEvalResult:
        """Evaluate now, log, and save the model if it is the best so far."""
        result = evaluate_meta(self.model, self.spec, normalization=unwrap_vec_normalize(self.training_env))
        self.last_result = result
        prefix = "meta_test" if self.spec.split == "test" else "meta_train"
        for k, value in enumerate(result.returns_per_episode):
            self.logger.record(f"{prefix}/return_ep{k + 1}", value)
        if result.success_per_episode is not None:
            for k, value in enumerate(result.success_per_episode):
                self.logger.record(f"{prefix}/success_ep{k + 1}", value)
        score = result.score()
        if self.verbose:
            returns = np.round(result.returns_per_episode, 2).tolist()
            print(f"Meta-eval at {self.num_timesteps} steps: returns per episode {returns}")
        record = {"timesteps": self.num_timesteps, "score": score, **result.to_dict()}
        if self.log_path is not None:
            os.makedirs(os.path.dirname(self.log_path) or ".", exist_ok=True)
            with open(self.log_path, "a") as file:
                file.write(json.dumps(record) + "\n")
        rank = meta_eval_rank(record)
        if rank > self.best_rank:
            self.best_rank = rank
            if self.best_model_save_path is not None:  # crash-safe as the checkpoints: the stats first, then the zip
                normalization = unwrap_vec_normalize(self.training_env)
                if normalization is not None:
                    path = os.path.join(self.best_model_save_path, "best_model_vecnormalize.pkl")
                    save_normalization_atomically(normalization, path)
                save_model_atomically(self.model, os.path.join(self.best_model_save_path, "best_model.zip"))
        return result
