"""The paper's Tables I and II from a sweep's chosen models (``evaluate.py --sweep``), and its learning curves."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import pathlib
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from sb3_macd.envs import SCENARIOS, scenario_class
from sb3_macd.evaluation import EVAL_SEED, HIGHER_IS_BETTER, METRICS, EpisodeResults, welch_mark
from sb3_macd.extras import require
from sb3_macd.methods import REGISTRY
from sb3_macd.methods import label as method_label
from sb3_macd.runs import RunDir, atomic_write
from sb3_macd.training import evaluate_saved_model
from sb3_macd.visualize import FIGURE_SUFFIXES, check_output

#: the paper's tables, one per scenario, in its order
TABLES = {name: cls.table_title for name, cls in SCENARIOS.items()}
BASELINE = "transfer"


def read_cells(root: str | os.PathLike) -> list[dict[str, Any]]:
    root = pathlib.Path(root)
    if not (root / "cells.json").is_file():
        raise ValueError(f"{root} is not a sweep folder (no cells.json): pass the folder train.py --sweep wrote")
    return json.loads((root / "cells.json").read_text())


def evaluate_cell(cell: dict[str, Any], episodes: int, seed: int) -> Any | None:
    """The chosen model of a finished cell on the evaluation seeds (cached in the run folder, ``sweep_eval.json``,
    keyed by the episodes, the seed and the model file's content, so a copied run folder keeps its cache); None if
    unfinished."""

    run = RunDir(cell["run_dir"])
    model_path = run.chosen_model_file
    if not run.sweep_cell_file.is_file() or not model_path.is_file():
        return None
    key = {"episodes": episodes, "seed": seed, "model_sha256": hashlib.sha256(model_path.read_bytes()).hexdigest()}
    stored = cached_evaluation(run.path)
    if stored is not None and stored["key"] == key:
        return EpisodeResults.from_json(stored, name=cell["id"])
    result, _ = evaluate_saved_model(model_path, episodes, seed, name=cell["id"])
    atomic_write(run.sweep_eval_file, json.dumps({"key": key, "episodes": result.to_json()["episodes"]}).encode())
    return result


def cached_evaluation(run_dir: str | os.PathLike) -> dict[str, Any] | None:
    """A run folder's ``sweep_eval.json`` (``key``: episodes, seed, model hash; ``episodes``: per-episode results),
    or None when it has none."""
    path = RunDir(run_dir).sweep_eval_file
    return json.loads(path.read_text()) if path.is_file() else None


def sweep_tables(root: str | os.PathLike, episodes: int = 100, seed: int | None = None, fmt: str = "markdown") -> str:
    """Table I (navigation) and Table II (predator-prey) of a sweep's finished cells (see :func:`paper_tables`),
    with a footer saying how they were measured and which cells are not finished."""

    seed = EVAL_SEED if seed is None else seed
    entries, missing = [], []
    for cell in (c for c in read_cells(root) if c["table"]):
        result = evaluate_cell(cell, episodes, seed)
        if result is None:
            missing.append(cell["id"])
        else:
            entries.append({**cell, "result": result})
    how = how_measured(entries, episodes, seed)
    payload, text = paper_tables(entries, fmt)
    if fmt == "json":
        return json.dumps({"how": how, "unfinished": missing, **payload}, indent=1)
    if fmt == "csv":
        return text + f"# {how}\n" + (f"# unfinished: {' '.join(missing)}\n" if missing else "")
    return text + f"\n\n{how}" + (f"\nNot finished (left out): {', '.join(missing)}." if missing else "")


def recorded_entries(
    folders: Iterable[str | os.PathLike], methods: list[str], seeds: list[int]
) -> tuple[list[dict[str, Any]], tuple[int, int] | None]:
    """The evaluation-seed episodes stored in ended cells' folders (``sweep_cell.json`` and the ``sweep_eval.json``
    of :func:`evaluate_cell`) as :func:`paper_tables` entries, for the teams whose cells have all ended for every
    one of ``methods`` and ``seeds`` (a team with a cell missing is left out, so no row mixes seeds), sorted by
    ``methods``' order (each with its ``folder`` and the evaluated model's ``model_sha256``); and the (episodes, seed)
    they were measured on.

    :raises ValueError: when the cells were evaluated on different episodes or seeds
    """
    expected = {(method, seed) for method in methods for seed in seeds}
    teams: dict[tuple[str, str], dict] = {}
    for folder in folders:
        record, stored = RunDir(folder).sweep_cell(), cached_evaluation(folder)
        if record is not None and stored is not None:
            cell = record["cell"]
            result = EpisodeResults.from_json(stored, name=cell["id"])
            measured = (stored["key"]["episodes"], stored["key"]["seed"])
            entry = {**cell, "result": result, "on": measured, "folder": pathlib.Path(folder),
                     "model_sha256": stored["key"]["model_sha256"]}  # fmt: skip
            teams.setdefault((cell["env"], cell["team"]), {})[(cell["method"], cell["seed"])] = entry
    entries = [e for cells in teams.values() if set(cells) == expected for e in cells.values()]
    entries.sort(key=lambda e: (methods.index(e["method"]), e["seed"]))
    measured_on = {e.pop("on") for e in entries}
    if len(measured_on) > 1:
        raise ValueError(f"the cells were evaluated on different episodes or seeds: {sorted(measured_on)}")
    return entries, (measured_on.pop() if measured_on else None)


def how_measured(entries: list[dict[str, Any]], episodes: int, seed: int) -> str:
    """How the tables of ``entries`` (see :func:`paper_tables`) were measured, in one paragraph."""
    seeds: dict[tuple[str, str, str], set] = {}
    for e in entries:
        seeds.setdefault((e["env"], e["team"], e["method"]), set()).add(e["seed"])
    several = max((len(v) for v in seeds.values()), default=0) > 1
    return (
        f"{episodes} episodes per model on the evaluation seeds {seed} + k, acting deterministically; each cell's "
        "model chosen by the checkpoint rule (sweep_cell.json). "
        + (
            "Several seeds: mean +- std over seeds of the per-seed means; Welch's t-test (5%) over the pooled episodes."
            if several
            else "One seed: means over episodes; Welch's t-test (5%) over episodes."
        )
        + " Marks: success/steps/reward against TRANSFER, and against no communication where it ran; + better,"
        " = no significant difference, - worse."
    )


def paper_tables(
    entries: list[dict[str, Any]],
    fmt: str = "markdown",
    titles: bool = True,
    columns: Mapping[str, Mapping[str, str]] | None = None,
) -> tuple[dict, str]:
    """The paper's layout from evaluated models: one table per scenario, one row per team size; per method the
    success (%), steps, reward and messages per agent per step, and Welch marks of each method against TRANSFER
    (and of each communicating method against ``none``, no communication, when it ran).

    :param entries: dicts with ``env``, ``team``, ``method``, ``seed`` and ``result`` (an ``EpisodeResults``).
        Several seeds of a cell give the mean +- std over seeds of the per-seed means, and the t-test runs over
        the pooled episodes of all seeds.
    :param columns: more columns after the marks, in order: header -> {team: text} (``-`` for a team not given),
        e.g. the paper's numbers beside each row
    :return: the rows per scenario (JSON-ready) and the tables as text (markdown or CSV)
    """

    columns = columns or {}
    groups: dict[tuple[str, str, str], list] = {}
    for e in entries:
        groups.setdefault((e["env"], e["team"], e["method"]), []).append(e["result"])
    methods = list(dict.fromkeys(e["method"] for e in entries))
    payload: dict[str, list[dict[str, Any]]] = {}
    for env in TABLES:
        teams = sorted({e["team"] for e in entries if e["env"] == env}, key=scenario_class(env).team_order)
        if teams:
            rows = [_table_row(team, {m: groups.get((env, team, m), []) for m in methods}) for team in teams]
            payload[env] = [{**row, **{h: by_team.get(row["team"], "-") for h, by_team in columns.items()}} for row in rows]
    if fmt == "csv":
        return payload, "".join(_csv_table(env, rows) for env, rows in payload.items())
    return payload, "\n\n".join(_markdown_table(env, rows, methods, titles, list(columns)) for env, rows in payload.items())


COLUMNS = ("success", "steps", "reward", "messages")
#: the ablation every communicating method is also marked against, when a sweep ran it
NO_COMMUNICATION = "none"
#: the methods as the tables name them
LABELS = {name: method.label for name, method in REGISTRY.items()}  # as registered when the module loaded


def _table_row(team: str, runs_of: dict[str, list]) -> dict[str, Any]:
    """One team's row: per method the mean (and std over seeds) of each column, and the marks against TRANSFER and none."""
    row: dict[str, Any] = {"team": team}
    pooled = {}
    for method, runs in runs_of.items():
        row[f"{method} seeds"] = len(runs)
        for metric in COLUMNS:
            per_seed = [float(getattr(r, metric).mean()) * (100 if metric == "success" else 1) for r in runs]
            row[f"{method} {metric}"] = float(np.mean(per_seed)) if per_seed else None
            row[f"{method} {metric} std"] = float(np.std(per_seed)) if len(per_seed) > 1 else None
        if runs:
            pooled[method] = {m: np.concatenate([getattr(r, m) for r in runs]) for m in METRICS}
    for base in (BASELINE, NO_COMMUNICATION):  # against TRANSFER; and, when it ran, against no communication
        for method in runs_of:
            if method != base and method in pooled and base in pooled:
                row[f"{method} vs {base}"] = " ".join(
                    welch_mark(pooled[method][m], pooled[base][m], HIGHER_IS_BETTER[m]) for m in METRICS
                )
    return row


def _csv_table(env: str, rows: list[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    buffer.write(f"# {TABLES[env]}\n")
    writer = csv.DictWriter(buffer, fieldnames=list(dict.fromkeys(k for row in rows for k in row)))
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def _markdown_table(env: str, rows: list[dict[str, Any]], methods: list[str], titles: bool, extra: list[str]) -> str:
    header = list(dict.fromkeys(k for row in rows for k in row))
    shown = ["N" if env == "navigation" else "predators v preys"]
    for method in methods:
        label = method_label(method)
        shown += [f"{label} success %", f"{label} steps", f"{label} reward", f"{label} messages"]
    marks = [k for k in header if k.endswith((f" vs {BASELINE}", f" vs {NO_COMMUNICATION}"))]
    shown += [" vs ".join(method_label(name) for name in k.split(" vs ")) for k in marks] + extra
    lines = [f"**{TABLES[env]}**", ""] if titles else []
    lines += ["| " + " | ".join(shown) + " |", "|" + "---|" * len(shown)]
    for row in rows:
        cells_out = [row["team"]]
        for method in methods:
            for metric in COLUMNS:
                value, std = row[f"{method} {metric}"], row[f"{method} {metric} std"]
                digits = {"success": 1, "reward": 3}.get(metric, 2)
                text = "-" if value is None else f"{value:.{digits}f}"
                cells_out.append(text + (f" ± {std:.{digits}f}" if std is not None else ""))
        cells_out += [row.get(k, "") for k in marks] + [row[k] for k in extra]
        lines.append("| " + " | ".join(cells_out) + " |")
    return "\n".join(lines)


def sweep_curves_plot(root: str | os.PathLike, path: str | os.PathLike) -> None:
    """Evaluation success (top) and episode steps (bottom) against timesteps, one column per scenario: one line
    per cell and method (mean over seeds), seeds shaded (min to max)."""
    matplotlib = require("matplotlib", "viz")

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
