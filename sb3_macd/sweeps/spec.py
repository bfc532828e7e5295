"""Sweep specs: YAML -> the cells of a grid, one per cell, method and seed, with resolved configs."""

from __future__ import annotations

import copy
import os
import pathlib
from dataclasses import dataclass
from typing import Any

import yaml

from sb3_macd.envs import make_scenario, scenario_class
from sb3_macd.runs import CHOSEN_MODEL_FILE, SWEEP_CELL_FILE, SWEEP_FAILED_FILE
from sb3_macd.training import CONFIG_DIR, METHODS, SETTINGS, TEAM_SIZE_KEY, TrainConfig, load_config

SPEC_KEYS = {"name", "description", "methods", "seeds", "pick_episodes", "defaults", "cells"}
#: config settings a cell may set besides its own keys (seed comes from the seeds axis)
CELL_SETTINGS = set(SETTINGS) - {"env", "method", "seed", "total_timesteps"}
CELL_KEYS = {"name", "env", "team", "config", "timesteps", "init_from", "table", "methods", "seeds"} | CELL_SETTINGS
#: a finished cell's result, the error that ended a cell, and its chosen model (the run folder's, :class:`RunDir`)
DONE_FILE, FAILED_FILE, CHOSEN = SWEEP_CELL_FILE, SWEEP_FAILED_FILE, CHOSEN_MODEL_FILE


class SpecError(ValueError):
    """A sweep or search spec that cannot run; the message says what is wrong and where."""


@dataclass
class Cell:
    """One trial: a cell of the spec for one method and one seed."""

    id: str
    name: str
    method: str
    seed: int
    config: TrainConfig
    run_dir: pathlib.Path
    team: str
    depends_on: str | None = None  # the id of the cell this one warm-starts from
    init_file: str | None = None  # or a model file it warm-starts from
    table: bool = True

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "name": self.name, "method": self.method, "seed": self.seed, "team": self.team,
                "env": self.config.env, "run_dir": str(self.run_dir), "depends_on": self.depends_on,
                "init_file": self.init_file, "table": self.table}  # fmt: skip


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
    """``6`` -> ("6", {"n_agents": 6}); ``"5v2"`` -> ("5v2", {"n_predators": 5, "n_preys": 2}) (the scenario's
    ``parse_team`` and ``team_label``)."""
    scenario = scenario_class(env)
    try:
        kwargs = scenario.parse_team(team)
    except ValueError as error:
        raise SpecError(f"{where}: {error}") from None
    return scenario.team_label(kwargs), kwargs


def _config_path(pattern: str, method: str, spec_dir: pathlib.Path) -> pathlib.Path:
    name = pattern.format(method=method)
    for folder in (spec_dir, CONFIG_DIR):
        if (folder / name).is_file():
            return folder / name
    return pathlib.Path(name)


def check_keys(given: dict[str, Any], allowed: set[str], where: str) -> None:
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


def resolve_cell_config(cell: dict[str, Any], method: str, seed: int, spec_dir: pathlib.Path, where: str) -> TrainConfig:
    """The train.py config of one cell for one method and seed (validated; team sizes as train.py's flags)."""
    env = cell.get("env", "navigation")
    if env not in TEAM_SIZE_KEY:
        raise SpecError(f"{where}: unknown scenario {env!r}; expected one of {sorted(TEAM_SIZE_KEY)}")
    pattern = cell.get("config", f"{env}_{{method}}.yaml")
    try:
        config = load_config(_config_path(pattern, method, spec_dir))
    except (ValueError, FileNotFoundError) as error:
        raise SpecError(f"{where}: {error}") from None
    if config.env != env:
        raise SpecError(f"{where}: config {pattern} is for {config.env}, not {env}")
    settings = {key: cell[key] for key in CELL_SETTINGS & set(cell)}
    settings.update(method=method, seed=int(seed))
    if "timesteps" in cell:
        settings["total_timesteps"] = cell["timesteps"]
    team = team_label(env, cell["team"], where)[1] if "team" in cell else None
    try:
        return config.override(settings, team=team)
    except (ValueError, TypeError) as error:
        raise SpecError(f"{where}: {error}") from None


def load_sweep(path: str | os.PathLike, root: str | os.PathLike | None = None) -> tuple[dict, list[Cell]]:
    """Read and check a sweep spec; return it and its cells in dependency order. Raises :class:`SpecError`."""
    path = pathlib.Path(path)
    spec = read_yaml(path, "sweep spec")
    check_keys(spec, SPEC_KEYS, str(path))
    name = spec.get("name", path.stem)
    if not isinstance(name, str) or not name or "/" in name:
        raise SpecError(f"{path}: name must be a folder name, got {name!r}")
    root = pathlib.Path(root) if root is not None else pathlib.Path("runs") / "sweeps" / name
    methods, seeds = _methods_and_seeds(spec, str(path), ["macd", "transfer"], [0])
    by_name = _expand_cells(spec, path)
    _check_sources(by_name, methods)
    cells = [
        cell
        for cell_name in _dependency_order(by_name, path)
        for cell in _trials(by_name, cell_name, methods, seeds, path, root)
    ]
    # a cell is a stage of a chain (not a table row) when a cell of the same team size warm-starts from it
    ids = set()
    for cell in cells:
        if cell.depends_on is not None and cell.depends_on not in ids:
            source = by_name[cell.name]["init_from"]
            where = by_name[cell.name]["_where"]
            raise SpecError(f"{where}: init_from {source} has no run for method {cell.method}, seed {cell.seed}")
        ids.add(cell.id)
    for cell in cells:
        explicit = by_name[cell.name].get("table")
        stage = any(o.depends_on == cell.id and o.team == cell.team for o in cells)
        cell.table = bool(explicit) if explicit is not None else not stage
    spec = {**spec, "name": name, "methods": methods, "seeds": seeds}
    spec.setdefault("pick_episodes", 300)
    if not isinstance(spec["pick_episodes"], int) or spec["pick_episodes"] < 1:
        raise SpecError(f"{path}: pick_episodes must be a whole number >= 1")
    return spec, cells


def _expand_cells(spec: dict[str, Any], path: pathlib.Path) -> dict[str, dict[str, Any]]:
    """The spec's cells over its defaults, one per cell and team size, by name (``_where`` says where each is)."""
    defaults = spec.get("defaults") or {}
    if not isinstance(defaults, dict):
        raise SpecError(f"{path}: defaults must be a mapping of cell settings")
    check_keys(defaults, CELL_KEYS - {"name"}, f"{path}: defaults")
    if not isinstance(spec.get("cells"), list) or not spec["cells"]:
        raise SpecError(f"{path}: cells must be a non-empty list")
    expanded: list[dict[str, Any]] = []
    for index, raw in enumerate(spec["cells"]):
        where = f"{path}: cells[{index}]"
        if not isinstance(raw, dict) or "name" not in raw:
            raise SpecError(f"{where}: a cell is a mapping with at least a name")
        check_keys(raw, CELL_KEYS, where)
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
    return {c["name"]: c for c in expanded}


def _check_sources(by_name: dict[str, dict[str, Any]], methods: list[str]) -> None:
    """Every ``init_from`` names a cell of the spec or a model file that exists (for each method)."""
    for c in by_name.values():
        source = c.get("init_from")
        if source is None or source in by_name:
            continue
        if not isinstance(source, str):
            raise SpecError(f"{c['_where']}: init_from must name a cell or a model file, got {source!r}")
        if not source.endswith(".zip"):
            raise SpecError(f"{c['_where']}: init_from {source!r} names no cell; cells: {sorted(by_name)}")
        for method in c.get("methods", methods):
            if not pathlib.Path(source.format(method=method)).is_file():
                raise SpecError(f"{c['_where']}: init_from file {source.format(method=method)} not found")


def _trials(
    by_name: dict[str, dict[str, Any]],
    cell_name: str,
    methods: list[str],
    seeds: list[int],
    path: pathlib.Path,
    root: pathlib.Path,
) -> list[Cell]:
    """The trials of one cell: one per method and seed, with resolved and checked configs, seed by seed (every
    method's seed 0 first), so that a sweep cut short has given every method as many of the cell's trials."""
    c = by_name[cell_name]
    cell_methods, cell_seeds = _methods_and_seeds(c, c["_where"], methods, seeds)
    source = c.get("init_from")
    trials = []
    for seed in cell_seeds:
        for method in cell_methods:
            config = resolve_cell_config(c, method, seed, path.parent, c["_where"])
            try:
                make_scenario(config.env, n_envs=1, **config.env_kwargs)
            except (TypeError, ValueError) as error:
                raise SpecError(f"{c['_where']}: {error}") from None
            cell_id = f"{cell_name}_{method}_s{seed}"
            depends = f"{source}_{method}_s{seed}" if source in by_name else None
            label = team_label(config.env, c["team"], c["_where"])[0] if "team" in c else config.team_label
            init_file = source.format(method=method) if source and depends is None else None
            trials.append(Cell(cell_id, cell_name, method, int(seed), config, root / cell_id, label, depends, init_file))
    return trials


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
