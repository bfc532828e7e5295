"""Run folders: one run per folder, checkpoints written as one archive, resume, logs, signals, a memory guard.

What a run folder guarantees:

- it belongs to one run: ``run.json`` names it; training into a folder that holds another run is refused
  (``--overwrite`` empties it first), and nothing is written before the inputs are validated;
- every checkpoint is one zip, renamed into place: the SB3 model plus ``sb3_macd/normalizer.json`` (the reward
  normaliser) and ``sb3_macd/run_state.json`` (timesteps, curriculum stage, wall-clock so far), so a kill at any
  moment leaves either the previous checkpoint or the new one, whole;
- a resume continues in the checkpoint's own folder, truncates ``evaluations.jsonl`` to the checkpoint's
  timesteps (no line twice), and ``training.json`` lists every segment's time, the killed ones included;
- SIGINT, SIGTERM, SIGHUP and a broken stdout or stderr pipe (:mod:`sb3_macd.signals`) stop at the next step and save a
  checkpoint; further signals while saving are ignored; the resume command goes to stderr and to ``run.log``.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import pathlib
import platform
import shutil
import time
import uuid
from typing import TYPE_CHECKING, Any

import torch as th

if TYPE_CHECKING:
    from sb3_macd.training.config import TrainConfig
from sb3_macd.serialization import (
    add_extras,
    normalizer_from_state,
    normalizer_path,
    normalizer_state,
    read_extra,
    read_normalizer,
)

RUN_FILE = "run.json"
TRAINING_FILE = "training.json"
RUN_LOG = "run.log"
EVALUATIONS_FILE = "evaluations.jsonl"
CONFIG_FILE = "config.yaml"
MODEL_FILE = "model.zip"
BEST_MODEL_FILE = "best_model.zip"
BEST_RECORD_FILE = "best_model.json"
CHECKPOINTS = "checkpoints"
#: a sweep cell's files: its result (with the chosen model), or the error that ended it
SWEEP_CELL_FILE = "sweep_cell.json"
SWEEP_FAILED_FILE = "sweep_failed.json"
CHOSEN_MODEL_FILE = "chosen_model.zip"
#: a finished cell's chosen model on the evaluation seeds (evaluate.py --sweep): its per-episode results
SWEEP_EVAL_FILE = "sweep_eval.json"
NORMALIZER = "sb3_macd/normalizer.json"
RUN_STATE = "sb3_macd/run_state.json"
#: what makes a folder a run's (anything else in it is left alone)
RUN_CONTENT = (RUN_FILE, CONFIG_FILE, MODEL_FILE, BEST_MODEL_FILE, BEST_RECORD_FILE, CHECKPOINTS, EVALUATIONS_FILE,
               TRAINING_FILE, RUN_LOG, "tb", "README.md")  # fmt: skip


@dataclasses.dataclass(frozen=True)
class RunDir:
    """A run folder (``train.py --out``): the names of its files and their readers, in one place.

    ``run.json`` (what started it), ``config.yaml`` (the resolved config), ``training.json`` (timesteps, team size,
    wall-clock segments, final evaluation), ``evaluations.jsonl`` (one line per evaluation during training),
    ``checkpoints/``, ``model.zip``, ``best_model.zip`` with ``best_model.json``, ``tb/``, ``README.md`` (the
    model card); in a sweep, ``sweep_cell.json`` (the cell's result) and ``chosen_model.zip``, or ``sweep_failed.json``.
    """

    path: pathlib.Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", pathlib.Path(self.path))

    @property
    def run_file(self) -> pathlib.Path:
        return self.path / RUN_FILE

    @property
    def config_file(self) -> pathlib.Path:
        return self.path / CONFIG_FILE

    @property
    def training_file(self) -> pathlib.Path:
        return self.path / TRAINING_FILE

    @property
    def evaluations_file(self) -> pathlib.Path:
        return self.path / EVALUATIONS_FILE

    @property
    def model_file(self) -> pathlib.Path:
        return self.path / MODEL_FILE

    @property
    def best_model_file(self) -> pathlib.Path:
        return self.path / BEST_MODEL_FILE

    @property
    def best_record_file(self) -> pathlib.Path:
        return self.path / BEST_RECORD_FILE

    @property
    def checkpoints_dir(self) -> pathlib.Path:
        return self.path / CHECKPOINTS

    @property
    def sweep_cell_file(self) -> pathlib.Path:
        return self.path / SWEEP_CELL_FILE

    @property
    def sweep_failed_file(self) -> pathlib.Path:
        return self.path / SWEEP_FAILED_FILE

    @property
    def chosen_model_file(self) -> pathlib.Path:
        return self.path / CHOSEN_MODEL_FILE

    @property
    def sweep_eval_file(self) -> pathlib.Path:
        return self.path / SWEEP_EVAL_FILE

    def checkpoints(self) -> list[pathlib.Path]:
        """The periodic checkpoints ``ckpt_<timesteps>.zip``, oldest first."""
        return sorted(self.checkpoints_dir.glob("ckpt_*.zip"), key=lambda p: int(p.stem.split("_")[-1]))

    def sweep_cell(self) -> dict[str, Any] | None:
        """``sweep_cell.json`` (a finished sweep cell's result), or None."""
        return json.loads(self.sweep_cell_file.read_text()) if self.sweep_cell_file.is_file() else None

    def is_run(self) -> bool:
        """True for a folder that train.py made (its run.json or config.yaml is there)."""
        return self.run_file.is_file() or self.config_file.is_file()

    def training(self) -> dict[str, Any]:
        """``training.json`` as a dict (FileNotFoundError when the run has none yet)."""
        return json.loads(self.training_file.read_text())

    def evaluations(self) -> list[dict[str, Any]]:
        """The evaluations during training, oldest first ([] before the first)."""
        return read_jsonl(self.evaluations_file)


def atomic_write(path: pathlib.Path, payload: bytes) -> None:
    """``path`` is the old file or the complete new one, never half written (write, fsync, rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(payload)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def save_checkpoint(model: Any, path: pathlib.Path, run_state: dict[str, Any]) -> pathlib.Path:
    """The model, its reward normaliser and ``run_state`` as one zip, renamed into place."""
    buffer = io.BytesIO()
    model.save(buffer)
    extras = {RUN_STATE: {**run_state, "timesteps": int(model.num_timesteps)}}
    normalizer = model.get_vec_normalize_env()
    if normalizer is not None:
        extras[NORMALIZER] = normalizer_state(normalizer)
    atomic_write(path, add_extras(buffer.getvalue(), extras))
    return path


def read_run_state(path: str | os.PathLike) -> dict[str, Any] | None:
    return read_extra(path, RUN_STATE)


def read_checkpoint_normalizer(path: str | os.PathLike) -> Any | None:
    """The reward normaliser saved with a model: inside the zip, else a ``<model>.normalizer.json`` beside it."""

    state = read_extra(path, NORMALIZER)
    if state is not None:
        return normalizer_from_state(state, f"{path}:{NORMALIZER}")
    if normalizer_path(path).is_file():
        return read_normalizer(normalizer_path(path))
    return None


def checkpoint_run_dir(checkpoint: str | os.PathLike) -> pathlib.Path:
    """The run folder a checkpoint belongs to: ``<run>/checkpoints/x.zip`` -> ``<run>``; ``<run>/model.zip`` -> ``<run>``."""
    path = pathlib.Path(checkpoint).resolve()
    return path.parent.parent if path.parent.name == "checkpoints" else path.parent


def holds_a_run(run_dir: pathlib.Path) -> bool:
    return run_dir.is_dir() and any((run_dir / name).exists() for name in RUN_CONTENT)


def check_run_dir(run_dir: pathlib.Path, resume: str | os.PathLike | None, overwrite: bool) -> None:
    """Refuse to mix two runs in one folder (before anything is written)."""
    if resume is not None and checkpoint_run_dir(resume) == run_dir.resolve():
        return  # continuing this folder's own run
    if holds_a_run(run_dir) and not overwrite:
        raise ValueError(
            f"{run_dir} already holds a run: resume it with --resume {run_dir}/checkpoints/<ckpt>.zip, "
            "choose another --out, or pass --overwrite to replace it"
        )


def lock_run_dir(run_dir: pathlib.Path) -> Any:
    """Hold ``run_dir/.lock`` (an exclusive ``flock``, released when the process ends, even by kill -9); a second
    process training into the same folder gets a ``ValueError`` instead of mixing its files with this one's."""
    import fcntl

    run_dir.mkdir(parents=True, exist_ok=True)
    handle = open(run_dir / ".lock", "a")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        raise ValueError(f"another process is training in {run_dir}: wait for it, or stop it first") from None
    return handle


def claim_run_dir(run_dir: pathlib.Path, resume: str | os.PathLike | None, overwrite: bool) -> dict[str, Any]:
    """Make ``run_dir`` this run's: empty it when overwriting, clean stale temporary files, write ``run.json``."""

    continuing = resume is not None and checkpoint_run_dir(resume) == run_dir.resolve()
    if overwrite and not continuing and run_dir.is_dir():
        for name in RUN_CONTENT:
            target = run_dir / name
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()
    run_dir.mkdir(parents=True, exist_ok=True)
    for stale in run_dir.rglob("*.tmp"):  # left by a kill during a write: never a complete file
        stale.unlink()
    marker = run_dir / RUN_FILE
    if marker.is_file():
        record = json.loads(marker.read_text())
    else:
        record = {"run_id": uuid.uuid4().hex, "created": time.strftime("%Y-%m-%dT%H:%M:%S")}
        if resume is not None:
            record["resumed_from"] = str(pathlib.Path(resume).resolve())
        atomic_write(marker, json.dumps(record, indent=1).encode())
    return record


def read_jsonl(path: str | pathlib.Path) -> list[dict[str, Any]]:
    """The records of a JSON-lines file such as ``evaluations.jsonl`` ([] if there is none yet). A last line that
    is not JSON and lacks its newline is an append a kill cut short: it is left out (a bad line elsewhere is an
    error)."""
    path = pathlib.Path(path)
    if not path.is_file():
        return []
    text = path.read_text()
    lines = [line for line in text.splitlines() if line.strip()]
    records = [json.loads(line) for line in lines[:-1]]
    if lines:
        try:
            records.append(json.loads(lines[-1]))
        except json.JSONDecodeError:
            if text.endswith("\n"):
                raise
    return records


def truncate_evaluations(run_dir: pathlib.Path, timesteps: int) -> None:
    """Drop the evaluation lines written after the checkpoint a resume starts from (they will be redone)."""
    path = RunDir(run_dir).evaluations_file
    if not path.is_file():
        return
    kept = [json.dumps(r) for r in read_jsonl(path) if r["timesteps"] <= timesteps]
    atomic_write(path, ("\n".join(kept) + "\n" if kept else "").encode())


class Segments:
    """``training.json``'s account of time: one entry per process that trained this run, updated as it goes."""

    def __init__(self, run_dir: pathlib.Path, start_timesteps: int, base_minutes: float) -> None:
        self.path = RunDir(run_dir).training_file
        self.record = json.loads(self.path.read_text()) if self.path.is_file() else {}
        self.record.setdefault("segments", [])
        self.segment = {"started": time.strftime("%Y-%m-%dT%H:%M:%S"), "from_timesteps": int(start_timesteps),
                        "to_timesteps": int(start_timesteps), "minutes": 0.0}  # fmt: skip
        self.record["segments"].append(self.segment)
        self.base_minutes = float(base_minutes)  # time that produced the starting checkpoint
        self.t0 = time.time()
        self.update(start_timesteps)  # on disk at once: a process killed before its first checkpoint still counts

    @property
    def minutes(self) -> float:
        return (time.time() - self.t0) / 60.0

    def productive_minutes(self) -> float:
        """Wall-clock that produced the current model: up to the starting checkpoint, plus this segment."""
        return self.base_minutes + self.minutes

    def update(self, timesteps: int, **extra: Any) -> None:
        self.segment["to_timesteps"] = int(timesteps)
        self.segment["minutes"] = round(self.minutes, 2)
        self.record.update(
            timesteps=int(timesteps),
            wall_time_min=round(self.productive_minutes(), 2),
            total_wall_time_min=round(sum(s["minutes"] for s in self.record["segments"]), 2),
            machine=f"{platform.machine()}, {os.cpu_count()} cores, {th.get_num_threads()} torch threads",
            **extra,
        )
        atomic_write(self.path, json.dumps(self.record, indent=1).encode())


def log_event(run_dir: pathlib.Path, line: str) -> None:
    """Append a timestamped line to the run's ``run.log`` (interruptions and how to resume them)."""
    with open(pathlib.Path(run_dir) / RUN_LOG, "a") as f:
        f.write(f"{time.strftime('%Y-%m-%dT%H:%M:%S')} {line}\n")


def memory_estimate(config: TrainConfig, obs_dim: int) -> dict[str, float]:
    """Bytes of the rollout buffer and of one update minibatch's activations (forward and backward), roughly.

    The buffer holds ``n_steps x n_envs`` joint observations (``N x D`` features and the ``N x N`` comm matrix,
    float32) and MACDPPO flattens a copy of it per update. A minibatch keeps, per team, attention tensors of
    ``N x N x heads`` for every hop and the CDN's ``N x N`` pairwise terms (about 12 such tensors each, with
    their gradients), and ``N x hidden`` features for about 30 layers.
    """
    algo, policy = config.algo_kwargs, config.policy_kwargs
    try:
        n = config.team_size
        n_steps, batch = int(algo.get("n_steps", 2048)), int(algo.get("batch_size", 64))
        heads, hops, hidden = int(policy.get("n_heads", 4)), int(policy.get("n_hops", 2)), int(policy.get("hidden_dim", 64))
    except (TypeError, ValueError):  # malformed values: building the model reports them by name
        return {"buffer": 0.0, "minibatch": 0.0, "total": 0.0}
    per_team = n * obs_dim + n * n + 4 * n + 8
    buffer = 4.0 * n_steps * config.n_envs * per_team * 2
    minibatch = 4.0 * batch * (12 * n * n * (heads * hops + 4) + 30 * n * hidden) * 2
    return {"buffer": buffer, "minibatch": minibatch, "total": buffer + minibatch}


def available_memory() -> float | None:
    """MemAvailable from /proc/meminfo, in bytes (None where it cannot be read)."""
    try:
        for line in pathlib.Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return float(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def check_memory(config: TrainConfig, obs_dim: int, fraction: float = 0.8) -> None:
    """Refuse, with the estimate and how to lower it, a run whose buffers would not fit in memory."""
    estimate = memory_estimate(config, obs_dim)
    free = available_memory()
    if free is not None and estimate["total"] > fraction * free:
        raise ValueError(
            f"this run needs about {estimate['total'] / 2**30:.1f} GiB (rollout buffer {estimate['buffer'] / 2**30:.1f}, "
            f"update minibatch {estimate['minibatch'] / 2**30:.1f}) but {free / 2**30:.1f} GiB is available: lower "
            "the team size, n_envs, algo_kwargs.n_steps or algo_kwargs.batch_size"
        )
