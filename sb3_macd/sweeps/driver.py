"""The sweep driver: Ray Tune runs the cells as trials, in dependency order (``train.py --sweep``)."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import pathlib
import shutil
import tempfile
import time
from collections.abc import Iterator
from typing import Any

import yaml

from sb3_macd.extras import require
from sb3_macd.runs import atomic_write, lock_run_dir
from sb3_macd.sweeps.spec import Cell, SpecError, load_sweep
from sb3_macd.sweeps.trial import finished_record, sweep_trainable


def start_ray(address: str | None, workers: int, threads: int | None, root: pathlib.Path | None = None) -> tuple[int, float]:
    """Embedded local Ray with the machine's cores (or join ``address``). Returns each trial's torch threads
    (``threads``, else the cores split between the workers; 1 on a cluster) and the Ray CPUs it asks for (a
    local run splits the cores so that ``workers`` trials fit; a cluster trial asks for its threads)."""
    import ray

    os.environ.setdefault("RAY_CHDIR_TO_TRIAL_DIR", "0")  # trials keep the driver's working directory
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")  # the classic progress table with our columns
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    os.environ.setdefault("RAY_worker_niceness", "0")  # trials are the work: not Ray's default nice 15
    if address:
        try:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
        except Exception as error:  # Ray raises ConnectionError, RuntimeError, ... (an auth token missing, no head)
            lines = str(error).strip().splitlines() or [type(error).__name__]
            raise SpecError(f"cannot join the Ray cluster at {address}: {lines[-1]}") from None
        return threads or 1, float(threads or 1)
    cores = os.cpu_count() or 1
    # "local": a new embedded instance, even when `ray start` left a cluster address behind on this machine
    ray.init(address="local", num_cpus=cores, include_dashboard=False, log_to_driver=False, configure_logging=False,
             _temp_dir=str(ray_temp_dir(root)) if root is not None else None)  # fmt: skip
    return threads or max(1, cores // workers), cores / workers


def ray_temp_dir(root: pathlib.Path) -> pathlib.Path:
    """Where a local sweep's Ray keeps its session files: one folder per sweep folder, under the system's temp
    folder (Ray's socket paths must stay under 107 characters, which a folder inside a deep sweep folder would
    pass), removed when the sweep ends."""
    key = hashlib.sha1(str(pathlib.Path(root).resolve()).encode()).hexdigest()[:10]
    return pathlib.Path(tempfile.gettempdir()) / f"sb3_macd_ray_{key}"


@contextlib.contextmanager
def ray_session(root: pathlib.Path, address: str | None, workers: int, threads: int | None) -> Iterator[tuple[int, float]]:
    """:func:`start_ray` for the block; then Ray stops and a local sweep's session files are removed."""
    import ray

    try:
        yield start_ray(address, workers, threads, root)
    finally:
        ray.shutdown()
        if not address:
            shutil.rmtree(ray_temp_dir(root), ignore_errors=True)


def tune_run_config(name: str, root: pathlib.Path, metric_columns: list[str], parameter_columns: Any):
    from ray import tune

    reporter = tune.CLIReporter(
        metric_columns=metric_columns, parameter_columns=parameter_columns, max_report_frequency=30, sort_by_metric=False
    )
    return tune.RunConfig(
        name=name,
        storage_path=str((root / "_tune").resolve()),
        progress_reporter=reporter,
        failure_config=tune.FailureConfig(max_failures=0),
        verbose=1,
    )


def ready_cells(cells: list[Cell], pick_episodes: int, train_options: dict[str, Any] | None = None) -> Any:
    """Tune's source of a sweep's trials (a ``Searcher``): each cell once, in the spec's order, and only once the
    cell it warm-starts from has finished (or failed, so that it fails with the reason): a cell waiting for its
    start never holds a worker that a cell ready to train could use."""
    from ray.tune.search import Searcher

    class ReadyCells(Searcher):
        def __init__(self, cells: list[Cell], pick_episodes: int) -> None:
            super().__init__()
            self.pending, self.pick_episodes = list(cells), pick_episodes
            self.train_options = train_options or {}
            self.by_id = {c.id: c for c in cells}
            self.running: dict[str, str] = {}  # trial id -> cell id
            self.failed: set[str] = set()

        def _ready(self, cell: Cell) -> bool:
            start = self.by_id.get(cell.depends_on)  # None: it starts from a file or from scratch
            return start is None or start.id in self.failed or finished_record(start) is not None

        def suggest(self, trial_id: str) -> dict[str, Any] | str | None:
            cell = next((c for c in self.pending if self._ready(c)), None)
            if cell is None:  # nothing ready: wait while a running trial may unblock a cell, else stop
                return None if self.pending and self.running else Searcher.FINISHED
            self.pending.remove(cell)
            self.running[trial_id] = cell.id
            cell_json = {**cell.__dict__, "config": cell.config.to_dict(), "run_dir": str(cell.run_dir.resolve())}
            return {"cell": cell_json, "pick_episodes": self.pick_episodes, "train_options": self.train_options}

        def on_trial_complete(self, trial_id: str, result: dict | None = None, error: bool = False) -> None:
            cell_id = self.running.pop(trial_id, None)
            if error and cell_id is not None:
                self.failed.add(cell_id)

    return ReadyCells(cells, pick_episodes)


def run_sweep(
    spec_path: str | os.PathLike,
    root: str | os.PathLike | None = None,
    workers: int = 1,
    address: str | None = None,
    threads: int | None = None,
    train_options: dict[str, Any] | None = None,
) -> dict[str, str]:
    """Run (or resume) every cell of a sweep as Ray Tune trials; return ``{cell id: "done" | "not finished" | error}``.

    :param train_options: ``device``, ``verbose``, ``trusted`` for every cell's training (:func:`run_cell`)
    """
    require("ray.tune", "sweep")
    spec, cells = load_sweep(spec_path, root)
    root = cells[0].run_dir.parent
    if workers < 1:
        raise SpecError(f"--workers must be >= 1, got {workers}")
    root.mkdir(parents=True, exist_ok=True)
    lock = lock_run_dir(root)  # a second driver on this sweep folder is refused here, before it writes anything
    try:
        return _drive(spec, cells, root, workers, address, threads, train_options)
    finally:
        lock.close()


def _drive(
    spec: dict[str, Any],
    cells: list[Cell],
    root: pathlib.Path,
    workers: int,
    address: str | None,
    threads: int | None,
    train_options: dict[str, Any] | None,
) -> dict[str, str]:
    atomic_write(root / "sweep.yaml", yaml.safe_dump(spec, sort_keys=False).encode())
    atomic_write(root / "cells.json", json.dumps([c.to_json() for c in cells], indent=1).encode())

    with ray_session(root, address, workers, threads) as (threads, cpus):
        return _fit(spec, cells, root, workers, threads, cpus, train_options)


def _fit(
    spec: dict[str, Any],
    cells: list[Cell],
    root: pathlib.Path,
    workers: int,
    threads: int,
    cpus: float,
    train_options: dict[str, Any] | None,
) -> dict[str, str]:
    from ray import tune

    for cell in cells:
        cell.config = cell.config.override({"torch_threads": threads})
    tuner = tune.Tuner(
        tune.with_resources(sweep_trainable, {"cpu": cpus}),
        tune_config=tune.TuneConfig(
            search_alg=ready_cells(cells, spec["pick_episodes"], train_options or {}),
            num_samples=len(cells),
            max_concurrent_trials=workers,
            trial_name_creator=lambda trial: trial.config["cell"]["id"],
            trial_dirname_creator=lambda trial: trial.config["cell"]["id"],
        ),
        run_config=tune_run_config(
            f"sweep_{time.strftime('%Y%m%d_%H%M%S')}",
            root,
            ["timesteps", "success", "steps"],
            {"cell/config/env": "scenario", "cell/team": "team", "cell/method": "method", "cell/seed": "seed"},
        ),
    )
    results = tuner.fit()
    errors = {r.config["cell"]["id"]: str(r.error).strip().splitlines()[-1] for r in results if r.error is not None}
    # the run folders say what is finished (an interrupted trial ends without an error, but is not done)
    return {cell.id: "done" if finished_record(cell) is not None else errors.get(cell.id, "not finished") for cell in cells}
