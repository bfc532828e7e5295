"""One trial of a sweep: train a cell (resuming if it was cut), then choose its model by the checkpoint rule."""

from __future__ import annotations

import functools
import inspect
import json
import pathlib
import shutil
import time
import warnings
from typing import Any

import torch as th

from sb3_macd.runs import RunDir, atomic_write, read_run_state
from sb3_macd.sweeps.spec import Cell
from sb3_macd.training import DEFAULTS, TrainConfig, choose_model, train


def newest_run_state(run_dir: pathlib.Path) -> tuple[pathlib.Path, dict[str, Any]] | None:
    """The checkpoint (or final model) with the most timesteps, to continue from, and its run state
    (``timesteps``, ``wall_time_min``, ...). A file that cannot be read (a kill or a full disk during its write)
    is passed over with a warning: the resume falls back to the checkpoint before it."""

    found = []
    run = RunDir(run_dir)
    for path in [*run.checkpoints_dir.glob("*.zip"), run.model_file]:
        try:
            state = read_run_state(path) if path.is_file() else None
        except ValueError as error:
            warnings.warn(f"passing over a damaged checkpoint: {error}", stacklevel=2)
            continue
        if state is not None:
            found.append((int(state["timesteps"]), path == run.model_file, path, state))
    if not found:
        return None
    *_, path, state = max(found, key=lambda entry: entry[:2])
    return path, state


def newest_checkpoint(run_dir: pathlib.Path) -> pathlib.Path | None:
    """The checkpoint (or final model) with the most timesteps, to continue from."""
    newest = newest_run_state(run_dir)
    return newest[0] if newest else None


def comparable(config: TrainConfig) -> dict[str, Any]:
    """The config as a finished cell is compared with its spec: the thread count is the machine's, not the recipe's."""
    return {k: v for k, v in config.to_dict().items() if k != "torch_threads"}


@functools.cache
def algo_defaults() -> dict[str, Any]:
    """The keyword defaults of ``MACDPPO`` (and of SB3's ``PPO`` beneath it): what an algo setting is when a config
    does not name it."""
    from stable_baselines3 import PPO

    from sb3_macd.ppo import MACDPPO

    out = {}
    for cls in (PPO, MACDPPO):  # MACDPPO's own defaults last
        for name, parameter in inspect.signature(cls.__init__).parameters.items():
            if parameter.default is not inspect.Parameter.empty:
                out[name] = parameter.default
    return out


def _without_defaults(settings: dict[str, Any], other: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    """``settings`` less the entries ``other`` does not name that are at their default."""
    return {k: v for k, v in settings.items() if k in other or k not in defaults or v != defaults[k]}


def config_changes(cell: Cell, record: dict[str, Any]) -> list[str]:
    """The settings in which a finished cell's ``record`` differs from the config the cell has now
    (``"algo_kwargs"``, ...). Settings the record does not name count as unchanged at their default (they were
    added to the package since: ``training.DEFAULTS``, and MACDPPO's keyword defaults inside ``algo_kwargs``)."""
    if not isinstance(record.get("config"), dict):
        return ["config"]
    recorded, now = record["config"], json.loads(json.dumps(comparable(cell.config)))
    now = _without_defaults(now, recorded, DEFAULTS)
    if isinstance(recorded.get("algo_kwargs"), dict) and isinstance(now.get("algo_kwargs"), dict):
        old, new = recorded["algo_kwargs"], now["algo_kwargs"]
        now["algo_kwargs"] = _without_defaults(new, old, algo_defaults())
        recorded = {**recorded, "algo_kwargs": _without_defaults(old, new, algo_defaults())}
    return sorted(k for k in set(recorded) | set(now) if recorded.get(k) != now.get(k))


def finished_record(cell: Cell) -> dict[str, Any] | None:
    """The cell's result when it finished with the config it has now (else None: it must (re)train)."""
    record = RunDir(cell.run_dir).sweep_cell()
    return record if record is not None and not config_changes(cell, record) else None


def cell_status(cell: Cell, done: frozenset[str] | set[str] = frozenset()) -> dict[str, Any]:
    """Where a cell stands, from its run folder alone (``train.py --sweep SPEC --status``; nothing starts).

    ``state`` is ``"done"`` (finished with the config it has now), ``"changed"`` (finished with another config:
    the sweep would train it again, from its newest checkpoint), ``"failed"``, ``"in progress"`` (a checkpoint
    to continue from), ``"waiting"`` (for the cell it starts from, not in ``done``: the ids of the cells found
    done) or ``"not started"``; ``timesteps`` is how far it got, ``detail`` the chosen model's scores, the
    changed settings, the error or the last evaluation.
    """
    run = RunDir(cell.run_dir)
    newest = newest_run_state(cell.run_dir)
    timesteps = int(newest[1]["timesteps"]) if newest else 0
    last = (run.evaluations() or [None])[-1]
    record = run.sweep_cell()
    changes = config_changes(cell, record) if record is not None else []
    if record is not None and not changes:
        chosen = record.get("chosen", {})
        state = "done"
        detail = (
            f"chosen {chosen.get('file')}: {chosen.get('success', 0):.1%} / {chosen.get('steps', 0):.2f} "
            f"on {record.get('pick_episodes')} validation episodes"
        )
    elif record is not None:
        state = "changed"
        detail = f"finished with other settings ({', '.join(changes)}): the sweep trains it again"
    elif run.sweep_failed_file.is_file():
        state = "failed"
        detail = json.loads(run.sweep_failed_file.read_text()).get("error", "")
    elif newest is not None or run.is_run():
        state = "in progress"
        detail = "no checkpoint yet: a resume starts it over"
        if last is not None:
            detail = f"last validation {last['success']:.0%} / {last['steps']:.1f} at {last['timesteps']:,}"
    elif cell.depends_on is not None and cell.depends_on not in done:
        state, detail = "waiting", f"for {cell.depends_on}"
    else:
        state, detail = "not started", ""
    return {"cell": cell.id, "state": state, "timesteps": timesteps, "detail": detail}


def sweep_status(cells: list[Cell]) -> list[dict[str, Any]]:
    """:func:`cell_status` of every cell, in the spec's dependency order."""
    rows, done = [], set()
    for cell in cells:
        rows.append(cell_status(cell, done))
        if rows[-1]["state"] == "done":
            done.add(cell.id)
    return rows


def wait_for(dependency: pathlib.Path, poll: float = 2.0) -> pathlib.Path:
    while True:
        run = RunDir(dependency)
        if run.sweep_cell_file.is_file():
            return run.chosen_model_file
        if run.sweep_failed_file.is_file():
            reason = json.loads(run.sweep_failed_file.read_text()).get("error", "")
            raise RuntimeError(f"the cell it starts from, {dependency.name}, failed: {reason}")
        time.sleep(poll)


def run_cell(
    cell: Cell, pick_episodes: int, report: Any = None, progress: bool = False, **train_options: Any
) -> dict[str, Any]:
    """Train one cell into its run folder (or continue it), choose its model, write ``sweep_cell.json``.

    :param report: called with a metrics dict at every evaluation and at the end (Tune's ``report``)
    :param train_options: ``device``, ``verbose``, ``trusted``: passed to :func:`sb3_macd.training.train`
    """
    report = report or (lambda metrics: None)
    done = finished_record(cell)
    if done is not None:
        report({**done["result"], "done": True})
        return done
    RunDir(cell.run_dir).sweep_failed_file.unlink(missing_ok=True)
    try:
        done = _train_and_choose(cell, pick_episodes, report, progress, train_options)
    except Exception as error:  # not BaseException: Tune ends a trial's thread with SystemExit
        cell.run_dir.mkdir(parents=True, exist_ok=True)
        failed = json.dumps({"error": f"{type(error).__name__}: {error}"}).encode()
        atomic_write(RunDir(cell.run_dir).sweep_failed_file, failed)
        raise
    report({**done["result"], "done": True})
    return done


def _train_and_choose(
    cell: Cell, pick_episodes: int, report: Any, progress: bool, train_options: dict[str, Any]
) -> dict[str, Any]:

    init = wait_for(cell.run_dir.parent / cell.depends_on) if cell.depends_on else cell.init_file
    resume = newest_checkpoint(cell.run_dir) if RunDir(cell.run_dir).run_file.is_file() else None
    on_eval = lambda e: report({k: e[k] for k in ("timesteps", "success", "steps", "reward", "team_size")})  # noqa: E731
    train(
        cell.config,
        cell.run_dir,
        resume=resume,
        init_from=None if resume else init,
        progress=progress,
        overwrite=resume is None,  # killed before its first checkpoint: nothing to keep
        on_evaluation=on_eval,
        **train_options,
    )
    chosen, scores = choose_model(cell.run_dir, pick_episodes)
    run = RunDir(cell.run_dir)
    shutil.copy(run.path / chosen["file"], run.chosen_model_file)
    record = run.training()
    result = {
        "timesteps": int(record["timesteps"]),
        "success": chosen["success"],
        "steps": chosen["steps"],
        "team_size": int(record["team_size"]),
        "wall_time_min": record["wall_time_min"],
    }
    done = {"cell": cell.to_json(), "config": comparable(cell.config), "chosen": chosen, "candidates": scores,
            "pick_episodes": pick_episodes, "init_from": str(init) if init else None, "result": result}  # fmt: skip
    atomic_write(run.sweep_cell_file, json.dumps(done, indent=1).encode())
    return done


def sweep_trainable(params: dict[str, Any]) -> None:
    """The Ray Tune trainable: one cell (Tune passes the cell's JSON form)."""
    from ray import tune

    fields = params["cell"]
    cell = Cell(**{**fields, "config": TrainConfig.from_dict(fields["config"]), "run_dir": pathlib.Path(fields["run_dir"])})
    th.set_num_threads(cell.config.torch_threads)
    run_cell(cell, params["pick_episodes"], report=tune.report, **params.get("train_options", {}))
