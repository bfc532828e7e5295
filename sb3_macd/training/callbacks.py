"""SB3 callbacks of a training run, one job each; :func:`stage_callbacks` puts them in a ``CallbackList``.

Each works with plain ``model.learn(callback=...)`` too: :class:`ValidationEvaluation` (evaluation on the
validation seeds, best model, stop at a success rate), :class:`PeriodicCheckpoint`, :class:`WallClock` (the run's
productive minutes and their budget), :class:`StopOnRequest` (Ctrl-C / SIGTERM) and :class:`SuccessProgressBar`.
"""

from __future__ import annotations

import json
import pathlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from tqdm.auto import tqdm

from sb3_macd.evaluation import run_episodes
from sb3_macd.runs import RunDir, Segments, atomic_write, save_checkpoint
from sb3_macd.seeds import VALIDATION_SEED
from sb3_macd.signals import StopRequest
from sb3_macd.training.config import TrainConfig

#: what a checkpoint records beside the model (the curriculum stage, the productive minutes)
RunState = Callable[[], dict[str, Any]]


def _no_state() -> dict[str, Any]:
    return {}


class ValidationEvaluation(BaseCallback):
    """Every ``eval_freq`` steps: ``episodes`` episodes on the validation seeds, acting deterministically.

    Each evaluation is a line of ``evaluations.jsonl`` and ``eval/*`` logger keys; the best one so far (team
    size, then success, then fewer steps) is saved as ``best_model.zip`` with ``best_model.json``.
    ``stop_at_success`` ends ``learn()`` at the first evaluation that reaches it (``reached_threshold``) with, if
    ``stop_at_steps`` is given, episodes of at most that many steps on average.

    :param run_dir: the run folder
    :param env: the scenario's name
    :param env_kwargs: its arguments (the current stage's)
    :param team_size: the stage's team size, recorded with each evaluation
    :param on_evaluation: called with each evaluation's summary
    :param minutes: the productive minutes so far (recorded with each evaluation), if known
    """

    def __init__(
        self,
        run_dir: pathlib.Path,
        env: str,
        env_kwargs: dict[str, Any],
        team_size: int,
        eval_freq: int,
        episodes: int,
        stop_at_success: float | None = None,
        run_state: RunState = _no_state,
        minutes: Callable[[], float] | None = None,
        on_evaluation: Callable[[dict[str, Any]], None] | None = None,
        stop_at_steps: float | None = None,
    ) -> None:
        super().__init__()
        self.run_dir = RunDir(run_dir)
        self.env, self.env_kwargs, self.team_size = env, env_kwargs, int(team_size)
        self.eval_freq, self.episodes = int(eval_freq), int(episodes)
        self.stop_at_success, self.stop_at_steps = stop_at_success, stop_at_steps
        self.run_state, self.minutes, self.on_evaluation = run_state, minutes, on_evaluation
        path = self.run_dir.best_record_file
        self.best: dict[str, Any] | None = json.loads(path.read_text()) if path.is_file() else None
        self.last: dict[str, Any] | None = None
        self.reached_threshold = False
        self._next = 0
        self._t0 = time.time()

    def _on_training_start(self) -> None:
        self._next = (self.model.num_timesteps // self.eval_freq + 1) * self.eval_freq

    def _on_step(self) -> bool:
        if self.model.num_timesteps < self._next:
            return True
        self._next += self.eval_freq
        return self.evaluate()

    def evaluate(self) -> bool:
        """Evaluate now; False once ``stop_at_success`` is reached."""
        result = run_episodes(self.model, self.env, self.env_kwargs, self.episodes, seed=VALIDATION_SEED)
        successes = self.model.ep_success_buffer  # SB3's, from the training episodes' info["is_success"]
        summary = {
            "timesteps": int(self.model.num_timesteps),
            # seconds and minutes of wall-clock that produced this model, across curriculum stages and resumed
            # segments (without a clock: this callback's own time)
            "wall_time": round(60 * self.minutes() if self.minutes is not None else time.time() - self._t0, 1),
            "wall_time_min": round(self.minutes(), 2) if self.minutes is not None else None,
            "team_size": self.team_size,
            "success": float(result.success.mean()),
            "steps": float(result.steps.mean()),
            "reward": float(result.reward.mean()),
            "train_success": float(np.mean(successes)) if successes else None,
        }
        self.last = summary
        for key in ("success", "steps", "reward"):
            self.logger.record(f"eval/{key}", summary[key])
        with open(self.run_dir.evaluations_file, "a") as f:
            f.write(json.dumps(summary) + "\n")
        key = (summary["team_size"], summary["success"], -summary["steps"])
        if self.best is None or key >= tuple(self.best["key"]):
            self.best = {"key": list(key), **summary}
            save_checkpoint(self.model, self.run_dir.best_model_file, self.run_state())
            atomic_write(self.run_dir.best_record_file, json.dumps(self.best, indent=1).encode())
        if self.on_evaluation is not None:
            self.on_evaluation(summary)
        if self.reached(summary):
            self.reached_threshold = True
            return False
        return True

    def reached(self, summary: dict[str, Any]) -> bool:
        """Whether ``summary`` meets the stop threshold (success, and steps where one is set)."""
        if self.stop_at_success is None or summary["success"] < self.stop_at_success:
            return False
        return self.stop_at_steps is None or summary["steps"] <= self.stop_at_steps


class PeriodicCheckpoint(BaseCallback):
    """Every ``freq`` steps, ``<folder>/ckpt_<timesteps>.zip``: the model with its reward normaliser and
    ``run_state()``, renamed into place (:func:`sb3_macd.runs.save_checkpoint`); then ``on_save``."""

    def __init__(
        self, folder: pathlib.Path, freq: int, run_state: RunState = _no_state, on_save: Callable[[int], None] | None = None
    ) -> None:
        super().__init__()
        self.folder, self.freq, self.run_state, self.on_save = pathlib.Path(folder), int(freq), run_state, on_save
        self._next = 0

    def _on_training_start(self) -> None:
        self._next = (self.model.num_timesteps // self.freq + 1) * self.freq

    def _on_step(self) -> bool:
        n = self.model.num_timesteps
        if n >= self._next:
            self._next += self.freq
            save_checkpoint(self.model, self.folder / f"ckpt_{n}.zip", self.run_state())
            if self.on_save is not None:
                self.on_save(n)
        return True


class WallClock(BaseCallback):
    """The run's productive minutes (:class:`sb3_macd.runs.Segments`): written to ``training.json`` every
    ``heartbeat`` seconds, so a killed process keeps its time, and ``learn()`` ends at ``max_minutes``
    (``out_of_time``)."""

    def __init__(self, segments: Segments, max_minutes: float | None = None, heartbeat: float = 30.0) -> None:
        super().__init__()
        self.segments, self.max_minutes, self.heartbeat = segments, max_minutes, float(heartbeat)
        self.out_of_time = False
        self._last = time.time()

    def _on_step(self) -> bool:
        if self.max_minutes is not None and self.segments.productive_minutes() >= self.max_minutes:
            self.out_of_time = True
            return False
        if time.time() - self._last > self.heartbeat:
            self._last = time.time()
            self.segments.update(self.model.num_timesteps)
        return True


class StopOnRequest(BaseCallback):
    """Ends ``learn()`` at the next step once ``stop`` (SIGINT / SIGTERM) is set; the caller saves a checkpoint."""

    def __init__(self, stop: StopRequest) -> None:
        super().__init__()
        self.stop = stop

    def _on_step(self) -> bool:
        return not self.stop


class SuccessProgressBar(BaseCallback):
    """A tqdm bar over ``total`` steps with the training episodes' success rate and length (SB3's buffers) and
    the last validation success (``evaluation.last``)."""

    def __init__(self, total: int, evaluation: ValidationEvaluation | None = None) -> None:
        super().__init__()
        self.total, self.evaluation = int(total), evaluation
        self._bar: Any = None

    def _on_training_start(self) -> None:
        n = self.model.num_timesteps
        self._bar = tqdm(total=self.total, initial=n, unit="step", dynamic_ncols=True, mininterval=1.0)

    def _on_step(self) -> bool:
        self._bar.update(self.model.num_timesteps - self._bar.n)
        successes, episodes = self.model.ep_success_buffer, self.model.ep_info_buffer
        postfix = {"succ": f"{np.mean(successes):.2f}" if successes else "-"}
        if episodes:
            postfix["steps"] = f"{np.mean([e['l'] for e in episodes]):.1f}"
        if self.evaluation is not None and self.evaluation.last:
            postfix["eval"] = f"{self.evaluation.last['success']:.2f}"
        self._bar.set_postfix(postfix, refresh=False)
        return True

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.close()


class UntilStopped(CallbackList):
    """SB3's ``CallbackList``, except that the first callback to end training ends the step too: after a stop
    request or the time budget, nothing evaluates or checkpoints again (``CallbackList`` calls them all)."""

    def _on_step(self) -> bool:
        return all(callback.on_step() for callback in self.callbacks)


@dataclass
class StageCallbacks:
    """The callbacks of one curriculum stage, and what ended it."""

    evaluation: ValidationEvaluation
    clock: WallClock
    checkpoint: PeriodicCheckpoint
    stop: StopOnRequest
    progress: SuccessProgressBar | None = None

    def as_list(self) -> UntilStopped:
        # The stop request and the clock come first: a stopped run neither evaluates nor checkpoints again.
        callbacks = [self.stop, self.clock, *([self.progress] if self.progress is not None else []), self.checkpoint]
        return UntilStopped([*callbacks, self.evaluation])


def stage_callbacks(
    run_dir: pathlib.Path,
    config: TrainConfig,
    env_kwargs: dict[str, Any],
    team_size: int,
    stage: int,
    segments: Segments,
    stop: StopRequest,
    stop_at_success: float | None,
    progress: bool,
    stop_at_steps: float | None = None,
    on_evaluation: Callable[[dict[str, Any]], None] | None = None,
) -> StageCallbacks:
    """A stage's callbacks from the run's config (``eval_freq``, ``eval_episodes``, ``checkpoint_freq``,
    ``max_minutes``, ``total_timesteps``)."""

    def run_state() -> dict[str, Any]:
        return {"stage": stage, "wall_time_min": round(segments.productive_minutes(), 2)}

    evaluation = ValidationEvaluation(
        run_dir, config.env, env_kwargs, team_size, config.eval_freq, config.eval_episodes,
        stop_at_success=stop_at_success, run_state=run_state, minutes=segments.productive_minutes,
        on_evaluation=on_evaluation, stop_at_steps=stop_at_steps,
    )  # fmt: skip
    return StageCallbacks(
        evaluation=evaluation,
        clock=WallClock(segments, config.max_minutes),
        checkpoint=PeriodicCheckpoint(RunDir(run_dir).checkpoints_dir, config.checkpoint_freq, run_state, segments.update),
        stop=StopOnRequest(stop),
        progress=SuccessProgressBar(config.total_timesteps, evaluation) if progress else None,
    )
