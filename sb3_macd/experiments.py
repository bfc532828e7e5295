"""Grids of runs and hyperparameter search as Ray Tune trials (``train.py --sweep`` / ``--tune``).

A **sweep spec** (YAML, see ``sb3_macd/sweeps/paper.yaml``) lists cells; every cell is trained once per method
and seed, as one Ray Tune trial writing an ordinary run folder ``<sweep dir>/<cell>_<method>_s<seed>/``::

    name: smoke                 # the sweep folder: runs/sweeps/<name>
    methods: [macd, transfer]   # every cell, unless it says otherwise
    seeds: [0, 1]
    pick_episodes: 300          # validation episodes that choose a cell's model (the checkpoint rule)
    defaults: {timesteps: 4000} # settings every cell starts from
    cells:
      - name: nav{team}         # {team} is required when team is a list: one cell per team size
        env: navigation
        team: [3, 4]            # navigation: N; predator-prey: "PvQ"
        config: navigation_{method}.yaml    # beside the spec, else sb3_macd/configs/
        timesteps: 4000
      - name: nav6
        team: 6
        init_from: nav4         # another cell (same method and seed): waits for it, starts from its chosen model

A cell also takes the config settings of ``train.py`` (``curriculum``, ``n_envs``, ``eval_freq``, ...; mappings
``env_kwargs`` / ``policy_kwargs`` / ``algo_kwargs`` are merged into the config's), ``methods`` / ``seeds`` of
its own, and ``table: false`` to keep it out of ``evaluate.py --sweep`` (by default a cell is left out when
another cell of the same team size warm-starts from it: a stage of a chain).

Resuming is the same command: a finished cell (``sweep_cell.json`` with the same resolved config) reports its
result and returns; an unfinished one continues from its newest checkpoint. Trials start in dependency order and
a waiting trial holds its slot, so a dependency is always running or done before its dependants run.
"""

from __future__ import annotations

import copy
import json
import os
import pathlib
import shutil
import time
from dataclasses import dataclass
from typing import Any

import yaml

from sb3_macd.extras import require
from sb3_macd.runs import RunDir
from sb3_macd.training import CONFIG_DIR, DEFAULTS, METHODS, TEAM_SIZE_KEY, load_config, validate_config

SPEC_KEYS = {"name", "description", "methods", "seeds", "pick_episodes", "defaults", "cells"}
#: config settings a cell may set besides its own keys (seed comes from the seeds axis)
CELL_SETTINGS = set(DEFAULTS) - {"env", "method", "seed", "total_timesteps"}
CELL_KEYS = {"name", "env", "team", "config", "timesteps", "init_from", "table", "methods", "seeds"} | CELL_SETTINGS
MERGED = ("env_kwargs", "policy_kwargs", "algo_kwargs")
DONE_FILE = "sweep_cell.json"
FAILED_FILE = "sweep_failed.json"
CHOSEN = "chosen_model.zip"


class SpecError(ValueError):
    """A sweep or search spec that cannot run; the message says what is wrong and where."""


@dataclass
class Cell:
    """One trial: a cell of the spec for one method and one seed."""

    id: str
    name: str
    method: str
    seed: int
    config: dict[str, Any]
    run_dir: pathlib.Path
    team: str
    depends_on: str | None = None  # the id of the cell this one warm-starts from
    init_file: str | None = None  # or a model file it warm-starts from
    table: bool = True

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "name": self.name, "method": self.method, "seed": self.seed, "team": self.team,
                "env": self.config["env"], "run_dir": str(self.run_dir), "depends_on": self.depends_on,
                "init_file": self.init_file, "table": self.table}  # fmt: skip


# -- specs ------------------------------------------------------------------------------------------


def read_yaml(path: str | os.PathLike, what: str) -> dict[str, Any]:
    path = pathlib.Path(path)
    if not path.is_file():
        raise SpecError(f"{what} {path} not found")
    try:
        spec = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise SpecError(f"{path}: not valid YAML: {getattr(error, 'problem', error)}") from None
    if not isinstance(spec, dict):
        raise SpecError(f"{path}: expected a mapping with {sorted(SPEC_KEYS)}")
    return spec


def team_label(env: str, team: Any, where: str) -> tuple[str, dict[str, int]]:
    """``6`` -> ("6", {"n_agents": 6}); ``"5v2"`` -> ("5v2", {"n_predators": 5, "n_preys": 2})."""
    try:
        if env == "navigation":
            if isinstance(team, bool) or int(team) != team or int(team) < 1:
                raise ValueError
            return str(int(team)), {"n_agents": int(team)}
        predators, preys = (int(x) for x in str(team).lower().split("v"))
        if predators < 1 or preys < 1:
            raise ValueError
        return f"{predators}v{preys}", {"n_predators": predators, "n_preys": preys}
    except (TypeError, ValueError):
        expected = "a team size N >= 1" if env == "navigation" else "predators v preys, such as 5v2"
        raise SpecError(f"{where}: team {team!r} is not {expected}") from None


def _config_path(pattern: str, method: str, spec_dir: pathlib.Path) -> pathlib.Path:
    name = pattern.format(method=method)
    for folder in (spec_dir, CONFIG_DIR):
        if (folder / name).is_file():
            return folder / name
    return pathlib.Path(name)


def _check_keys(given: dict[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(given) - allowed)
    if unknown:
        raise SpecError(f"{where}: unknown key {unknown[0]!r}; expected one of {sorted(allowed)}")


def _methods_and_seeds(source: dict[str, Any], where: str, methods: list[str], seeds: list[int]) -> tuple[list, list]:
    methods = list(source.get("methods", methods))
    seeds = list(source.get("seeds", seeds))
    for method in methods:
        if method not in METHODS:
            raise SpecError(f"{where}: unknown method {method!r}; expected one of {sorted(METHODS)}")
    if not methods or not seeds or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise SpecError(f"{where}: methods and seeds must be non-empty lists (seeds of whole numbers)")
    return methods, seeds


def resolve_cell_config(cell: dict[str, Any], method: str, seed: int, spec_dir: pathlib.Path, where: str) -> dict:
    """The train.py config of one cell for one method and seed (validated; team sizes as train.py's flags)."""
    env = cell.get("env", "navigation")
    if env not in TEAM_SIZE_KEY:
        raise SpecError(f"{where}: unknown scenario {env!r}; expected one of {sorted(TEAM_SIZE_KEY)}")
    pattern = cell.get("config", f"{env}_{{method}}.yaml")
    try:
        config = load_config(_config_path(pattern, method, spec_dir))
    except (ValueError, FileNotFoundError) as error:
        raise SpecError(f"{where}: {error}") from None
    if config["env"] != env:
        raise SpecError(f"{where}: config {pattern} is for {config['env']}, not {env}")
    config["method"], config["seed"] = method, int(seed)
    for key in CELL_SETTINGS & set(cell):
        if key in MERGED:
            if not isinstance(cell[key], dict):
                raise SpecError(f"{where}: {key} must be a mapping, got {cell[key]!r}")
            config[key] = {**config[key], **cell[key]}
        else:
            config[key] = copy.deepcopy(cell[key])
    if "team" in cell:
        config["env_kwargs"].update(team_label(env, cell["team"], where)[1])
        if "curriculum" not in cell:
            config["curriculum"] = None  # an explicit team size wins over the config's curriculum, as in train.py
    if "timesteps" in cell:
        config["total_timesteps"] = cell["timesteps"]
    try:
        config["total_timesteps"] = int(config["total_timesteps"])
        return validate_config(config)
    except (ValueError, TypeError) as error:
        raise SpecError(f"{where}: {error}") from None


def load_sweep(path: str | os.PathLike, root: str | os.PathLike | None = None) -> tuple[dict, list[Cell]]:
    """Read and check a sweep spec; return it and its cells in dependency order. Raises :class:`SpecError`."""
    from sb3_macd.envs import make_scenario

    path = pathlib.Path(path)
    spec = read_yaml(path, "sweep spec")
    _check_keys(spec, SPEC_KEYS, str(path))
    name = spec.get("name", path.stem)
    if not isinstance(name, str) or not name or "/" in name:
        raise SpecError(f"{path}: name must be a folder name, got {name!r}")
    root = pathlib.Path(root) if root is not None else pathlib.Path("runs") / "sweeps" / name
    methods, seeds = _methods_and_seeds(spec, str(path), ["macd", "transfer"], [0])
    defaults = spec.get("defaults") or {}
    if not isinstance(defaults, dict):
        raise SpecError(f"{path}: defaults must be a mapping of cell settings")
    _check_keys(defaults, CELL_KEYS - {"name"}, f"{path}: defaults")
    if not isinstance(spec.get("cells"), list) or not spec["cells"]:
        raise SpecError(f"{path}: cells must be a non-empty list")

    expanded: list[dict[str, Any]] = []  # one entry per cell and team size
    for index, raw in enumerate(spec["cells"]):
        where = f"{path}: cells[{index}]"
        if not isinstance(raw, dict) or "name" not in raw:
            raise SpecError(f"{where}: a cell is a mapping with at least a name")
        _check_keys(raw, CELL_KEYS, where)
        cell = {**copy.deepcopy(defaults), **raw}
        teams = cell["team"] if isinstance(cell.get("team"), list) else [cell.get("team")]
        if len(teams) > 1 and "{team}" not in cell["name"]:
            raise SpecError(f"{where}: a cell with several team sizes needs {{team}} in its name, got {cell['name']!r}")
        for team in teams:
            one = dict(cell)
            if team is None:
                one.pop("team", None)
                label = ""
            else:
                one["team"] = team
                label = team_label(one.get("env", "navigation"), team, where)[0]
            one["name"] = str(cell["name"]).format(team=label)
            if isinstance(one.get("init_from"), str):
                one["init_from"] = one["init_from"].format(team=label, method="{method}")
            one["_where"] = f"{where} ({one['name']})"
            expanded.append(one)
    names = [c["name"] for c in expanded]
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise SpecError(f"{path}: cell name {duplicated[0]!r} is used twice")
    by_name = {c["name"]: c for c in expanded}

    # dependencies: a cell name, else a model file
    for c in expanded:
        source = c.get("init_from")
        if source is None:
            continue
        if not isinstance(source, str):
            raise SpecError(f"{c['_where']}: init_from must name a cell or a model file, got {source!r}")
        if source in by_name:
            continue
        if source.endswith(".zip"):
            for method in c.get("methods", methods):
                if not pathlib.Path(source.format(method=method)).is_file():
                    raise SpecError(f"{c['_where']}: init_from file {source.format(method=method)} not found")
            continue
        raise SpecError(f"{c['_where']}: init_from {source!r} names no cell; cells: {sorted(by_name)}")
    order = _dependency_order(by_name, path)

    cells: list[Cell] = []
    for cell_name in order:
        c = by_name[cell_name]
        cell_methods, cell_seeds = _methods_and_seeds(c, c["_where"], methods, seeds)
        for method in cell_methods:
            for seed in cell_seeds:
                config = resolve_cell_config(c, method, seed, path.parent, c["_where"])
                try:
                    make_scenario(config["env"], n_envs=1, **config["env_kwargs"])
                except (TypeError, ValueError) as error:
                    raise SpecError(f"{c['_where']}: {error}") from None
                cell_id = f"{cell_name}_{method}_s{seed}"
                source = c.get("init_from")
                depends = f"{source}_{method}_s{seed}" if source in by_name else None
                if depends is not None and depends not in {x.id for x in cells}:
                    raise SpecError(f"{c['_where']}: init_from {source} has no run for method {method}, seed {seed}")
                label = team_label(config["env"], c["team"], c["_where"])[0] if "team" in c else _config_team(config)
                cells.append(
                    Cell(
                        cell_id,
                        cell_name,
                        method,
                        int(seed),
                        config,
                        root / cell_id,
                        label,
                        depends,
                        source.format(method=method) if source and depends is None else None,
                    )  # fmt: skip
                )
    # a cell is a stage of a chain (not a table row) when a cell of the same team size warm-starts from it
    for cell in cells:
        explicit = by_name[cell.name].get("table")
        stage = any(o.depends_on == cell.id and o.team == cell.team for o in cells)
        cell.table = bool(explicit) if explicit is not None else not stage
    spec = {**spec, "name": name, "methods": methods, "seeds": seeds}
    spec.setdefault("pick_episodes", 300)
    if not isinstance(spec["pick_episodes"], int) or spec["pick_episodes"] < 1:
        raise SpecError(f"{path}: pick_episodes must be a whole number >= 1")
    return spec, cells


def _config_team(config: dict[str, Any]) -> str:
    kw = config["env_kwargs"]
    if config["env"] == "navigation":
        sizes = config["curriculum"]
        return str(sizes[-1] if sizes else kw.get("n_agents", 6))
    return f"{kw.get('n_predators', 3)}v{kw.get('n_preys', 1)}"


def _dependency_order(by_name: dict[str, dict], path: pathlib.Path) -> list[str]:
    """Cells ordered by their depth in the warm-start chains (so every cell comes after the one it starts from);
    a cycle is an error."""
    order: list[str] = []
    state: dict[str, str] = {}

    def visit(name: str, trail: list[str]) -> None:
        if state.get(name) == "done":
            return
        if state.get(name) == "visiting":
            cycle = trail[trail.index(name) :] + [name]
            raise SpecError(f"{path}: init_from forms a cycle: {' -> '.join(cycle)}")
        state[name] = "visiting"
        source = by_name[name].get("init_from")
        if source in by_name:
            visit(source, trail + [name])
        state[name] = "done"
        order.append(name)

    for name in by_name:
        visit(name, [])

    def depth(name: str) -> int:
        source = by_name[name].get("init_from")
        return 1 + depth(source) if source in by_name else 0

    # breadth first: independent chains advance side by side, and a cell comes after the one it starts from
    return sorted(order, key=lambda name: (depth(name), order.index(name)))


# -- one trial --------------------------------------------------------------------------------------


def newest_checkpoint(run_dir: pathlib.Path) -> pathlib.Path | None:
    """The checkpoint (or final model) with the most timesteps, to continue from."""
    from sb3_macd.runs import read_run_state

    found = []
    for path in [*run_dir.glob("checkpoints/*.zip"), run_dir / "model.zip"]:
        state = read_run_state(path) if path.is_file() else None
        if state is not None:
            found.append((int(state["timesteps"]), path.name == "model.zip", path))
    return max(found)[2] if found else None


def _comparable(config: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in config.items() if k != "torch_threads"}


def finished_record(cell: Cell) -> dict[str, Any] | None:
    """The cell's result when it finished with the config it has now (else None: it must (re)train)."""
    path = cell.run_dir / DONE_FILE
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    if record.get("config") != json.loads(json.dumps(_comparable(cell.config))):
        return None
    return record


def _wait_for(dependency: pathlib.Path, poll: float = 2.0) -> pathlib.Path:
    while True:
        if (dependency / DONE_FILE).is_file():
            return dependency / CHOSEN
        if (dependency / FAILED_FILE).is_file():
            reason = json.loads((dependency / FAILED_FILE).read_text()).get("error", "")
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
    (cell.run_dir / FAILED_FILE).unlink(missing_ok=True)
    try:
        done = _train_and_choose(cell, pick_episodes, report, progress, train_options)
    except Exception as error:  # not BaseException: Tune ends a trial's thread with SystemExit
        cell.run_dir.mkdir(parents=True, exist_ok=True)
        (cell.run_dir / FAILED_FILE).write_text(json.dumps({"error": f"{type(error).__name__}: {error}"}))
        raise
    report({**done["result"], "done": True})
    return done


def _train_and_choose(
    cell: Cell, pick_episodes: int, report: Any, progress: bool, train_options: dict[str, Any]
) -> dict[str, Any]:
    from sb3_macd.runs import atomic_write
    from sb3_macd.training import choose_model, train

    init = _wait_for(cell.run_dir.parent / cell.depends_on) if cell.depends_on else cell.init_file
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
    shutil.copy(cell.run_dir / chosen["file"], cell.run_dir / CHOSEN)
    record = RunDir(cell.run_dir).training()
    result = {
        "timesteps": int(record["timesteps"]),
        "success": chosen["success"],
        "steps": chosen["steps"],
        "team_size": int(record["team_size"]),
        "wall_time_min": record["wall_time_min"],
    }
    done = {"cell": cell.to_json(), "config": _comparable(cell.config), "chosen": chosen, "candidates": scores,
            "pick_episodes": pick_episodes, "init_from": str(init) if init else None, "result": result}  # fmt: skip
    atomic_write(cell.run_dir / DONE_FILE, json.dumps(done, indent=1).encode())
    return done


def _sweep_trainable(params: dict[str, Any]) -> None:
    """The Ray Tune trainable: one cell (Tune passes the cell's JSON form)."""
    import torch as th
    from ray import tune

    cell = Cell(**{**params["cell"], "run_dir": pathlib.Path(params["cell"]["run_dir"])})
    th.set_num_threads(int(cell.config["torch_threads"]))
    run_cell(cell, params["pick_episodes"], report=tune.report, **params.get("train_options", {}))


# -- the driver -------------------------------------------------------------------------------------


def _start_ray(address: str | None, workers: int, threads: int | None) -> tuple[int, float]:
    """Embedded local Ray with the machine's cores (or join ``address``). Returns each trial's torch threads
    (``threads``, else the cores split between the workers; 1 on a cluster) and the Ray CPUs it asks for (a
    local run splits the cores so that ``workers`` trials fit; a cluster trial asks for its threads)."""
    import ray

    os.environ.setdefault("RAY_CHDIR_TO_TRIAL_DIR", "0")  # trials keep the driver's working directory
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")  # the classic progress table with our columns
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    os.environ.setdefault("RAY_worker_niceness", "0")  # trials are the work: not Ray's default nice 15
    if address:
        ray.init(address=address, log_to_driver=False, configure_logging=False)
        return threads or 1, float(threads or 1)
    cores = os.cpu_count() or 1
    # "local": a new embedded instance, even when `ray start` left a cluster address behind on this machine
    ray.init(address="local", num_cpus=cores, include_dashboard=False, log_to_driver=False, configure_logging=False)
    return threads or max(1, cores // workers), cores / workers


def _tune_run_config(name: str, root: pathlib.Path, metric_columns: list[str], parameter_columns: Any):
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
            cell_json = {**cell.__dict__, "run_dir": str(cell.run_dir.resolve())}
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
    from sb3_macd.runs import atomic_write

    atomic_write(root / "sweep.yaml", yaml.safe_dump(spec, sort_keys=False).encode())
    atomic_write(root / "cells.json", json.dumps([c.to_json() for c in cells], indent=1).encode())

    from ray import tune

    threads, cpus = _start_ray(address, workers, threads)
    for cell in cells:
        cell.config["torch_threads"] = threads
    tuner = tune.Tuner(
        tune.with_resources(_sweep_trainable, {"cpu": cpus}),
        tune_config=tune.TuneConfig(
            search_alg=ready_cells(cells, spec["pick_episodes"], train_options or {}),
            num_samples=len(cells),
            max_concurrent_trials=workers,
            trial_name_creator=lambda trial: trial.config["cell"]["id"],
            trial_dirname_creator=lambda trial: trial.config["cell"]["id"],
        ),
        run_config=_tune_run_config(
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


# -- hyperparameter search --------------------------------------------------------------------------

SEARCH_KEYS = {"name", "description", "cell", "space", "metric", "asha", "seed"}
DISTRIBUTIONS = {"uniform", "loguniform", "randint", "choice"}


def load_search(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """A search spec of one method: the spec, the base config and Tune's search space (see :func:`load_searches`)."""
    spec, searches = load_searches(path)
    return spec, *next(iter(searches.values()))


def load_searches(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, tuple[dict[str, Any], dict[str, Any]]]]:
    """A search spec: ``cell`` (as in a sweep, with ``method: macd`` or ``methods: [macd, transfer]``), ``space``
    (dotted config keys -> distributions), ``asha`` (grace_period, reduction_factor). Returns the spec and, per
    method, its base config and Tune's search space. Every method searches the same space, less the settings only
    another method reads (MACD-RL's filter: :mod:`sb3_macd.fairness`), with the same trials and budget."""
    from ray import tune

    from sb3_macd.fairness import METHOD_ALGO_SETTINGS, METHOD_POLICY_SETTINGS

    path = pathlib.Path(path)
    spec = read_yaml(path, "search spec")
    _check_keys(spec, SEARCH_KEYS, str(path))
    cell = spec.get("cell")
    if not isinstance(cell, dict):
        raise SpecError(f"{path}: cell must be a mapping of cell settings (env, team, config, timesteps, ...)")
    _check_keys(cell, (CELL_KEYS - {"init_from", "table", "seeds", "name"}) | {"method"}, f"{path}: cell")
    if "method" in cell and "methods" in cell:
        raise SpecError(f"{path}: cell: give method or methods, not both")
    methods = list(cell.get("methods", [cell.get("method", "macd")]))
    for method in methods:
        if method not in METHODS:
            raise SpecError(f"{path}: cell: unknown method {method!r}; expected one of {sorted(METHODS)}")
    settings = {k: v for k, v in cell.items() if k not in ("method", "methods")}
    seed = int(spec.get("seed", 0))
    bases = {m: resolve_cell_config(settings, m, seed, path.parent, f"{path}: cell") for m in methods}
    space: dict[str, Any] = {}
    if not isinstance(spec.get("space"), dict) or not spec["space"]:
        raise SpecError(f"{path}: space must map config keys such as algo_kwargs.learning_rate to distributions")
    for key, dist in spec["space"].items():
        head = key.split(".")[0]
        if head not in DEFAULTS or (head in MERGED) != ("." in key):
            raise SpecError(f"{path}: space key {key!r} is not a config setting (or algo_kwargs.<name> and the like)")
        if not (isinstance(dist, dict) and len(dist) == 1 and next(iter(dist)) in DISTRIBUTIONS):
            raise SpecError(f"{path}: space {key}: expected one of {sorted(DISTRIBUTIONS)}, e.g. {{loguniform: [1e-4, 1e-3]}}")
        kind, args = next(iter(dist.items()))
        if kind == "choice":
            space[key] = tune.choice(list(args))
        else:
            low, high = (float(a) for a in args)
            space[key] = tune.randint(int(low), int(high)) if kind == "randint" else getattr(tune, kind)(low, high)
    asha = spec.get("asha") or {}
    _check_keys(asha, {"grace_period", "reduction_factor"}, f"{path}: asha")
    own = {f"algo_kwargs.{k}" for k in METHOD_ALGO_SETTINGS} | {f"policy_kwargs.{k}" for k in METHOD_POLICY_SETTINGS}
    searches = {}
    for method in methods:
        method_space = space if method == "macd" else {k: v for k, v in space.items() if k not in own}
        if not method_space:
            raise SpecError(f"{path}: space holds only MACD-RL's own settings: nothing to search for {method}")
        searches[method] = (bases[method], method_space)
    return spec, searches


def apply_params(base: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
    """``{"algo_kwargs.learning_rate": 3e-4}`` applied to a copy of ``base`` (validated)."""
    config = copy.deepcopy(base)
    for key, value in params.items():
        head, _, tail = key.partition(".")
        value = value.item() if hasattr(value, "item") else value  # numpy scalars from the searcher
        if tail:
            config[head][tail] = value
        else:
            config[head] = value
    return validate_config(config)


def _search_trainable(params: dict[str, Any]) -> None:
    import torch as th
    from ray import tune

    from sb3_macd.training import train

    context = tune.get_context()
    run_dir = pathlib.Path(params["root"]) / context.get_trial_id()
    config = apply_params(params["base"], params["params"])
    th.set_num_threads(int(config["torch_threads"]))
    on_eval = lambda e: tune.report({k: e[k] for k in ("timesteps", "success", "steps", "reward")})  # noqa: E731
    train(config, run_dir, progress=False, overwrite=True, on_evaluation=on_eval)


def run_search(
    spec_path: str | os.PathLike,
    trials: int,
    root: str | os.PathLike | None = None,
    workers: int = 1,
    address: str | None = None,
    threads: int | None = None,
) -> list[pathlib.Path]:
    """Optuna's TPE over ``space`` with ASHA early stopping on evaluation success (validation seeds), ``trials``
    trials for each method of the spec; write each method's best resolved config (``<root>/best_config.yaml``
    for one method, ``best_config_<method>.yaml`` for several; ``train.py --config`` reads it) and its trials
    (``trials.json`` / ``trials_<method>.json``), and return the configs' paths."""
    if trials < 1 or workers < 1:
        raise SpecError(f"--trials and --workers must be >= 1, got {trials} and {workers}")
    require("ray.tune", "sweep")
    require("optuna", "sweep")
    spec, searches = load_searches(spec_path)
    name = spec.get("name", pathlib.Path(spec_path).stem)
    root = pathlib.Path(root) if root is not None else pathlib.Path("runs") / "tune" / name
    root.mkdir(parents=True, exist_ok=True)
    torch_threads, cpus = _start_ray(address, workers, threads)
    suffix = (lambda m: "") if len(searches) == 1 else (lambda m: f"_{m}")
    return [
        _search_one(spec, spec_path, base, space, trials, root, suffix(method), workers, torch_threads, cpus)
        for method, (base, space) in searches.items()
    ]


def _search_one(
    spec: dict[str, Any],
    spec_path: str | os.PathLike,
    base: dict[str, Any],
    space: dict[str, Any],
    trials: int,
    root: pathlib.Path,
    suffix: str,
    workers: int,
    torch_threads: int,
    cpus: float,
) -> pathlib.Path:
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler
    from ray.tune.search.optuna import OptunaSearch

    base = {**base, "torch_threads": torch_threads}
    asha = spec.get("asha") or {}
    scheduler = ASHAScheduler(
        time_attr="timesteps",
        max_t=int(base["total_timesteps"]),
        grace_period=int(asha.get("grace_period", max(1, base["total_timesteps"] // 4))),
        reduction_factor=float(asha.get("reduction_factor", 3)),
    )
    searcher = OptunaSearch(seed=int(spec.get("seed", 0)))
    tuner = tune.Tuner(
        tune.with_resources(_search_trainable, {"cpu": cpus}),
        param_space={"root": str(root.resolve()), "base": base, "params": space},
        tune_config=tune.TuneConfig(
            metric="success",
            mode="max",
            search_alg=searcher,
            scheduler=scheduler,
            num_samples=trials,
            max_concurrent_trials=workers,
        ),
        run_config=_tune_run_config(
            f"search{suffix}_{time.strftime('%Y%m%d_%H%M%S')}",
            root,
            ["timesteps", "success", "steps"],
            {f"params/{k}": k for k in space},
        ),
    )
    results = tuner.fit()
    finished = [r for r in results if r.metrics and "success" in r.metrics]
    if not finished:
        errors = [str(r.error).strip().splitlines()[-1] for r in results if r.error is not None]
        raise RuntimeError(f"no trial reported an evaluation{': ' + errors[0] if errors else ''}")
    # the best final evaluation (ASHA-stopped trials end on their last one); ties: fewer steps
    best = max(finished, key=lambda r: (r.metrics["success"], -r.metrics["steps"], r.metrics["timesteps"]))
    config = apply_params(base, {k: best.config["params"][k] for k in space})
    out = root / f"best_config{suffix}.yaml"
    header = (
        f"# Best of {len(results)} trials of {spec_path} for {base['method']} (Optuna TPE + ASHA on evaluation "
        f"success, validation seeds):\n# success {best.metrics['success']:.2f}, steps {best.metrics['steps']:.1f} at "
        f"{best.metrics['timesteps']:,} timesteps; run folder {root / best.metrics['trial_id']}\n"
    )
    out.write_text(header + yaml.safe_dump(config, sort_keys=False))
    summary = [{"trial": r.metrics.get("trial_id"), **{k: r.config["params"][k] for k in space},
                **{k: r.metrics.get(k) for k in ("timesteps", "success", "steps")}} for r in results]  # fmt: skip
    (root / f"trials{suffix}.json").write_text(json.dumps(summary, indent=1, default=float))
    return out


# -- the sweep's tables (evaluate.py --sweep) -------------------------------------------------------

TABLES = {"navigation": "Table I: cooperative navigation", "predator_prey": "Table II: predator-prey"}
BASELINE = "transfer"


def read_cells(root: str | os.PathLike) -> list[dict[str, Any]]:
    root = pathlib.Path(root)
    if not (root / "cells.json").is_file():
        raise ValueError(f"{root} is not a sweep folder (no cells.json): pass the folder train.py --sweep wrote")
    return json.loads((root / "cells.json").read_text())


def evaluate_cell(cell: dict[str, Any], episodes: int, seed: int) -> Any | None:
    """The chosen model of a finished cell on the evaluation seeds (cached in the run folder); None if unfinished."""
    from sb3_macd.evaluation import EpisodeResults
    from sb3_macd.training import evaluate_saved_model

    run_dir = pathlib.Path(cell["run_dir"])
    model_path = run_dir / CHOSEN
    if not (run_dir / DONE_FILE).is_file() or not model_path.is_file():
        return None
    key = {"episodes": episodes, "seed": seed, "model_mtime": model_path.stat().st_mtime_ns}
    cache = run_dir / "sweep_eval.json"
    if cache.is_file():
        stored = json.loads(cache.read_text())
        if stored.get("key") == key:
            return EpisodeResults.from_json(stored, name=cell["id"])
    result, _ = evaluate_saved_model(model_path, episodes, seed, name=cell["id"])
    cache.write_text(json.dumps({"key": key, "episodes": result.to_json()["episodes"]}))
    return result


def _team_order(team: str) -> tuple[int, ...]:
    return tuple(int(x) for x in team.split("v"))


def sweep_tables(root: str | os.PathLike, episodes: int = 100, seed: int | None = None, fmt: str = "markdown") -> str:
    """Table I (navigation) and Table II (predator-prey) of a sweep's finished cells (see :func:`paper_tables`),
    with a footer saying how they were measured and which cells are not finished."""
    from sb3_macd.evaluation import EVAL_SEED

    seed = EVAL_SEED if seed is None else seed
    entries, missing = [], []
    for cell in (c for c in read_cells(root) if c["table"]):
        result = evaluate_cell(cell, episodes, seed)
        if result is None:
            missing.append(cell["id"])
        else:
            entries.append({**cell, "result": result})
    seeds = {}
    for e in entries:
        seeds.setdefault((e["env"], e["team"], e["method"]), set()).add(e["seed"])
    several = max((len(v) for v in seeds.values()), default=0) > 1
    how = (
        f"{episodes} episodes per model on the evaluation seeds {seed} + k, acting deterministically; each cell's "
        "model chosen by the checkpoint rule (sweep_cell.json). "
        + (
            "Several seeds: mean +- std over seeds of the per-seed means; Welch's t-test (5%) over the pooled episodes."
            if several
            else "One seed: means over episodes; Welch's t-test (5%) over episodes."
        )
        + " Marks: success/steps/reward against TRANSFER; + better, = no significant difference, - worse."
    )
    payload, text = paper_tables(entries, fmt)
    if fmt == "json":
        return json.dumps({"how": how, "unfinished": missing, **payload}, indent=1)
    if fmt == "csv":
        return text + f"# {how}\n" + (f"# unfinished: {' '.join(missing)}\n" if missing else "")
    return text + f"\n\n{how}" + (f"\nNot finished (left out): {', '.join(missing)}." if missing else "")


def paper_tables(entries: list[dict[str, Any]], fmt: str = "markdown", titles: bool = True) -> tuple[dict, str]:
    """The paper's layout from evaluated models: one table per scenario, one row per team size; per method the
    success (%), steps, reward and messages per agent per step, and Welch marks of each method against TRANSFER.

    :param entries: dicts with ``env``, ``team``, ``method``, ``seed`` and ``result`` (an ``EpisodeResults``).
        Several seeds of a cell give the mean +- std over seeds of the per-seed means, and the t-test runs over
        the pooled episodes of all seeds.
    :return: the rows per scenario (JSON-ready) and the tables as text (markdown or CSV)
    """
    import numpy as np

    from sb3_macd.evaluation import HIGHER_IS_BETTER, METRICS, welch_mark

    groups: dict[tuple[str, str, str], list] = {}
    for e in entries:
        groups.setdefault((e["env"], e["team"], e["method"]), []).append(e["result"])
    methods = list(dict.fromkeys(e["method"] for e in entries))
    columns = ("success", "steps", "reward", "messages")
    payload: dict[str, list[dict[str, Any]]] = {}
    for env in TABLES:
        rows = []
        for team in sorted({e["team"] for e in entries if e["env"] == env}, key=_team_order):
            row: dict[str, Any] = {"team": team}
            pooled = {}
            for method in methods:
                runs = groups.get((env, team, method), [])
                row[f"{method} seeds"] = len(runs)
                for metric in columns:
                    per_seed = [float(getattr(r, metric).mean()) * (100 if metric == "success" else 1) for r in runs]
                    row[f"{method} {metric}"] = float(np.mean(per_seed)) if per_seed else None
                    row[f"{method} {metric} std"] = float(np.std(per_seed)) if len(per_seed) > 1 else None
                if runs:
                    pooled[method] = {m: np.concatenate([getattr(r, m) for r in runs]) for m in METRICS}
            for method in methods:
                if method != BASELINE and method in pooled and BASELINE in pooled:
                    row[f"{method} vs {BASELINE}"] = " ".join(
                        welch_mark(pooled[method][m], pooled[BASELINE][m], HIGHER_IS_BETTER[m]) for m in METRICS
                    )
            rows.append(row)
        if rows:
            payload[env] = rows
    out = []
    for env, rows in payload.items():
        header = list(dict.fromkeys(k for row in rows for k in row))
        if fmt == "csv":
            import csv
            import io

            buffer = io.StringIO()
            buffer.write(f"# {TABLES[env]}\n")
            writer = csv.DictWriter(buffer, fieldnames=header)
            writer.writeheader()
            writer.writerows(rows)
            out.append(buffer.getvalue())
            continue
        shown = ["N" if env == "navigation" else "predators v preys"]
        for method in methods:
            label = {"macd": "MACD-RL", "transfer": "TRANSFER"}.get(method, method)
            shown += [f"{label} success %", f"{label} steps", f"{label} reward", f"{label} messages"]
        marks = [k for k in header if k.endswith(f"vs {BASELINE}")]
        shown += [k.replace("macd", "MACD-RL").replace(BASELINE, "TRANSFER") for k in marks]
        lines = [f"**{TABLES[env]}**", ""] if titles else []
        lines += ["| " + " | ".join(shown) + " |", "|" + "---|" * len(shown)]
        for row in rows:
            cells_out = [row["team"]]
            for method in methods:
                for metric in columns:
                    value, std = row[f"{method} {metric}"], row[f"{method} {metric} std"]
                    digits = {"success": 1, "reward": 3}.get(metric, 2)
                    text = "-" if value is None else f"{value:.{digits}f}"
                    cells_out.append(text + (f" ± {std:.{digits}f}" if std is not None else ""))
            cells_out += [row.get(k, "") for k in marks]
            lines.append("| " + " | ".join(cells_out) + " |")
        out.append("\n".join(lines))
    return payload, ("" if fmt == "csv" else "\n\n").join(out)


def sweep_curves_plot(root: str | os.PathLike, path: str | os.PathLike) -> None:
    """Evaluation success (top) and episode steps (bottom) against timesteps, one column per scenario: one line
    per cell and method (mean over seeds), seeds shaded (min to max)."""
    matplotlib = require("matplotlib", "viz")

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from sb3_macd.visualize import FIGURE_SUFFIXES, check_output

    path = check_output(path, FIGURE_SUFFIXES, "--plot")
    cells = read_cells(root)
    envs = [env for env in TABLES if any(c["env"] == env for c in cells)]
    fig, axes = plt.subplots(2, len(envs), figsize=(max(8, 6.5 * len(envs)), 7.5), squeeze=False, sharex="col")
    for column, env in enumerate(envs):
        lines: dict[tuple[str, str], list[dict[str, np.ndarray]]] = {}
        for cell in (c for c in cells if c["env"] == env):
            rows = RunDir(cell["run_dir"]).evaluations()
            if rows:
                curve = {k: np.array([r[k] for r in rows], dtype=float) for k in ("timesteps", "success", "steps")}
                curve["success"] *= 100
                lines.setdefault((cell["name"], cell["method"]), []).append(curve)
        for row, (metric, label) in enumerate((("success", "evaluation success (%)"), ("steps", "evaluation steps"))):
            ax = axes[row, column]
            for (name, method), curves in lines.items():
                grid = np.unique(np.concatenate([c["timesteps"] for c in curves]))
                values = np.stack([np.interp(grid, c["timesteps"], c[metric], right=np.nan) for c in curves])
                seeds = f"{len(curves)} seed{'s' if len(curves) > 1 else ''}"
                (line,) = ax.plot(grid, np.nanmean(values, axis=0), marker=".", label=f"{name} {method} ({seeds})")
                if len(curves) > 1:
                    low, high = np.nanmin(values, axis=0), np.nanmax(values, axis=0)
                    ax.fill_between(grid, low, high, color=line.get_color(), alpha=0.2)
            ax.set_ylabel(f"{label}, validation seeds")
            ax.grid(alpha=0.3)
            if metric == "success":
                ax.set_title(TABLES[env])
                ax.set_ylim(-2, 102)
                ax.legend(fontsize=7)
            else:
                ax.set_xlabel("timesteps")
    fig.suptitle(f"sweep {pathlib.Path(root).name}: evaluation during training (mean over seeds; band: min to max)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
