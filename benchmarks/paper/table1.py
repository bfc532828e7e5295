"""Paper Table I on our cooperative navigation: N = 6, 15, 20, 29, MACD-RL against TRANSFER.

    python benchmarks/paper/table1.py [--episodes 100] [--no-write] [--wip runs/sweeps/table1_shipped]

Per N and method the model is ``models/navigation_n<N>_<method>.zip`` when it is shipped; otherwise, with
``--wip DIR`` (a Table I sweep folder, ``studies/sweeps/table1_shipped.yaml``), the newest checkpoint of that
cell's run, marked "in training" with its steps; otherwise the row says no model is trained. Beside it, the
shipped N=6 models run zero-shot at each N. Each model runs ``--episodes`` episodes on the evaluation seeds
(1,000,000 + k), acting deterministically, as ``evaluate.py`` does; Welch's t-test (5%) against TRANSFER, the
paper's rows, the full-information controller of ``benchmarks/paper/oracle.py`` and the wall-clock that trained each
model (all stages of its chain). Chains whose models were replaced are kept in ``benchmarks/paper/table1/<chain>/`` as
their stored per-episode results. Writes the "Table I" section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import functools
import json
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))  # results_md
from oracle import PAPER  # noqa: E402
from oracle import run as oracle_run  # noqa: E402
from results_md import benchmark_parser, machine, publish  # noqa: E402

from sb3_macd.evaluation import EVAL_SEED  # noqa: E402
from sb3_macd.runs import RunDir  # noqa: E402
from sb3_macd.serialization import model_design  # noqa: E402
from sb3_macd.sweeps import newest_run_state, paper_tables  # noqa: E402
from sb3_macd.training import VALIDATION_SEED, evaluate_saved_model  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
TEAMS = (6, 15, 20, 29)
METHODS = ("macd", "transfer")
PAPER_MACD, PAPER_TRANSFER = "paper MACD-RL success % / steps", "paper TRANSFER success % / steps"
FULL_INFORMATION = "full information success % / steps"


@functools.cache
def evaluate(path: pathlib.Path, n: int, episodes: int, name: str = "model"):
    """``path`` at team size ``n`` on the evaluation seeds (cached: N=6 is a trained and a zero-shot row)."""
    return evaluate_saved_model(path, episodes, EVAL_SEED, name=name, n_agents=n)[0]


def model_for(n: int, method: str, wip: pathlib.Path | None) -> tuple[pathlib.Path | None, str, float | None]:
    """The model of a Table I cell, what it is, and the wall-clock minutes that trained it (all stages)."""
    shipped = ROOT / "models" / f"navigation_n{n}_{method}.zip"
    if shipped.is_file():
        record = shipped.with_suffix(".train.json")
        minutes = json.loads(record.read_text())["wall_time_min"] if record.is_file() else None
        return shipped, f"shipped, {model_design(shipped)} design", minutes
    run = wip / f"nav{n}_{method}_s0" if wip else None
    if run is not None and (newest := newest_run_state(run)) is not None:
        path, state = newest
        minutes = _chain_minutes(run) + float(state["wall_time_min"])
        return path, f"in training: {state['timesteps'] / 1e6:.2f}M steps", minutes
    return None, "not trained", None


def _chain_minutes(run: pathlib.Path) -> float:
    """Minutes of the stages before ``run``: the shipped N=6 model's and any earlier cell's of the chain."""
    config = json.loads((run.parent / "cells.json").read_text())
    cell = next(c for c in config if pathlib.Path(c["run_dir"]).name == run.name)
    parent = cell.get("depends_on")
    if parent:
        parent_run = run.parent / parent
        record = RunDir(parent_run).sweep_cell()
        return _chain_minutes(parent_run) + float(record["result"]["wall_time_min"])
    init = cell.get("init_file")
    record = (ROOT / init).with_suffix(".train.json") if init else None
    return float(json.loads(record.read_text())["wall_time_min"]) if record and record.is_file() else 0.0


def chain_start(episodes: int) -> tuple[list[dict], dict[int, str]]:
    """The N=6 models the Table I chain starts from (``models/wip/n6_r2``), on the evaluation seeds."""
    entries, minutes = [], []
    for method in METHODS:
        path = ROOT / "models" / "wip" / "n6_r2" / f"navigation_n6_{method}.zip"
        if not path.is_file():
            return [], {}
        result = evaluate(path, 6, episodes, method)
        entries.append({"env": "navigation", "team": "6", "method": method, "seed": 0, "result": result})
        minutes.append(f"{json.loads(path.with_suffix('.train.json').read_text())['wall_time_min']:.0f}")
    return entries, {6: " / ".join(minutes)}


#: earlier chains whose models were replaced in models/, one folder each: README.md (what the chain was) and its
#: models' ``<name>.eval.json`` (per-episode results on the evaluation seeds) and ``<name>.train.json``
ARCHIVED = ROOT / "benchmarks" / "paper" / "table1"


def archived_chains() -> list[str]:
    """Each earlier chain's table, from its stored per-episode results (``benchmarks/paper/table1/<chain>/``)."""
    from sb3_macd.evaluation import EpisodeResults

    sections = []
    for folder in sorted(p for p in ARCHIVED.glob("*") if (p / "README.md").is_file()):
        entries, minutes = [], {}
        for n in TEAMS:
            records = [folder / f"navigation_n{n}_{m}" for m in METHODS]
            if not all(r.with_suffix(".eval.json").is_file() for r in records):
                continue
            for method, record in zip(METHODS, records):
                result = EpisodeResults.from_json(json.loads(record.with_suffix(".eval.json").read_text())[0], method)
                entries.append({"env": "navigation", "team": str(n), "method": method, "seed": 0, "result": result})
            train = [json.loads(r.with_suffix(".train.json").read_text())["wall_time_min"] for r in records]
            minutes[n] = " / ".join(f"{m:.0f}" for m in train)
        if entries:
            about = (folder / "README.md").read_text().strip()
            sections += [about, table(entries, {MINUTES: minutes})]
    return sections


def other_sizes(episodes: int) -> str:
    """Every shipped N >= 15 pair run at the other team sizes: does the filter still filter, and at what cost?"""
    from sb3_macd.evaluation import HIGHER_IS_BETTER, METRICS, welch_mark

    lines = [
        "| trained at N | run at N | MACD-RL success % | MACD-RL steps | MACD-RL kept | TRANSFER success % "
        "| TRANSFER steps | MACD-RL vs TRANSFER |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for trained in TEAMS[1:]:
        paths = [ROOT / "models" / f"navigation_n{trained}_{m}.zip" for m in METHODS]
        if not all(p.is_file() for p in paths):
            continue
        for n in (m for m in TEAMS if m != trained):
            macd, transfer = (evaluate(p, n, episodes) for p in paths)
            marks = " ".join(welch_mark(getattr(macd, k), getattr(transfer, k), HIGHER_IS_BETTER[k]) for k in METRICS)
            a, b = macd.summary(), transfer.summary()
            lines.append(
                f"| {trained} | {n} | {a['success_mean']:.1f} | {a['steps_mean']:.2f} | {a['kept_fraction']:.2f} "
                f"| {b['success_mean']:.1f} | {b['steps_mean']:.2f} | {marks} |"
            )
    return "\n".join(lines) if len(lines) > 2 else ""


MINUTES = "minutes MACD-RL / TRANSFER"


def table(entries: list[dict], columns: dict[str, dict[int, str]]) -> str:
    """The paper's layout of ``entries``, with more columns: header -> {N: text}."""
    by_team = {header: {str(n): text for n, text in values.items()} for header, values in columns.items()}
    return paper_tables(entries, "markdown", titles=False, columns=by_team)[1]


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--wip", type=pathlib.Path, help="a table1 sweep folder: its newest checkpoints stand in")
    args = parser.parse_args()

    trained, zero_shot = [], []
    paper_columns: dict[str, dict[int, str]] = {PAPER_MACD: {}, PAPER_TRANSFER: {}, FULL_INFORMATION: {}}
    model_columns: dict[str, dict[int, str]] = {"model MACD-RL / TRANSFER": {}, MINUTES: {}}
    for n in TEAMS:
        horizon = min(range(1, 6), key=lambda h: (-(r := oracle_run(n, 300, VALIDATION_SEED, h))["success"], r["steps"]))
        oracle = oracle_run(n, args.episodes, EVAL_SEED, horizon)
        (pm, ps), (tm, ts) = PAPER[n]
        what, minutes = [], []
        for method in METHODS:
            path, status, mins = model_for(n, method, args.wip)
            what.append(status)
            minutes.append(f"{mins:.0f}" if mins is not None else "-")
            if path is not None:
                result = evaluate(path, n, args.episodes, method)
                trained.append({"env": "navigation", "team": str(n), "method": method, "seed": 0, "result": result})
            n6 = ROOT / "models" / f"navigation_n6_{method}.zip"
            result = evaluate(n6, n, args.episodes, method)
            zero_shot.append({"env": "navigation", "team": str(n), "method": method, "seed": 0, "result": result})
        silent = ROOT / "models" / f"navigation_n{n}_none.zip"  # no communication, where it is shipped (N=6, 15)
        if silent.is_file():
            result = evaluate(silent, n, args.episodes, "none")
            trained.append({"env": "navigation", "team": str(n), "method": "none", "seed": 0, "result": result})
        paper_columns[PAPER_MACD][n], paper_columns[PAPER_TRANSFER][n] = f"{pm} / {ps}", f"{tm} / {ts}"
        paper_columns[FULL_INFORMATION][n] = f"{oracle['success']:.0f} / {oracle['steps']:.2f}"
        model_columns["model MACD-RL / TRANSFER"][n], model_columns[MINUTES][n] = " / ".join(what), " / ".join(minutes)
        print(f"N={n}: {what}")
    start, extra_start = chain_start(args.episodes)
    others = other_sizes(args.episodes)
    how = (
        f"{args.episodes} episodes per model on the evaluation seeds {EVAL_SEED:,} + k, acting deterministically; "
        "Welch's t-test (5%) against TRANSFER, order success/steps/reward (`+` better, `=` no significant "
        "difference, `-` worse). Messages: kept neighbours per agent per step (TRANSFER keeps every agent in "
        "range). Full information: `benchmarks/paper/oracle.py` (Hungarian assignment, then straight to the landmark). "
        f"Minutes: the wall-clock that trained the model, all stages of its chain ({machine()}, 1 torch thread per "
        "run, two runs side by side). The paper's rows are on its environment, not ours."
    )
    body = "\n\n".join(
        [
            "## Table I: cooperative navigation (`benchmarks/paper/table1.py`)",
            how,
            "**Trained at each N**, the shipped models; the model column names each one's design. First design "
            "(4 slots per kind, one team value): `studies/sweeps/table1_shipped.yaml`, a chain N=6 -> 15 -> 20 -> 29 "
            "from the first design's N=6 models (three stages, `models/README.md`) with "
            "`navigation_<method>_finetune.yaml`, 3M, 1.5M and 1M steps at N = 15, 20 and 29. Current design (every "
            "entity in range, a value and a ratio per agent): `studies/sweeps/table1_current.yaml`, from "
            "`models/wip/current_n6` with the same fine-tune config, 1M steps at N=6 and 4M at N=15. The same config, "
            "budget and "
            "rule for both methods in each; each cell's model chosen by the checkpoint rule on 300 validation "
            "episodes; minutes include every earlier stage of the chain. No communication (`none`: the same "
            "network, self-loops only, the same config, budget and rule) where it is shipped, marked against "
            "TRANSFER and marking the others against it; its model and minutes are not in the last two columns.",
            table(trained, {**paper_columns, **model_columns}) if trained else "(no model yet)",
            "**The shipped N=6 models zero-shot at each N** (the first design's: `studies/team_size_transfer.py`).",
            table(zero_shot, paper_columns),
            *archived_chains(),
            "**That chain's N=6 start** (`models/wip/n6_r2/`: the recipe study's recipe, stage 1 at most 30 "
            "minutes, stage 2 3.5M steps; not shipped: worse than the first design's N=6 models on validation).",
            table(start, {MINUTES: extra_start}) if start else "(not trained)",
        ]
        + (
            [
                "**The shipped N >= 15 models at the other team sizes** (kept: messages over in-range candidates, "
                "the filter's kept fraction; TRANSFER keeps 1.00).",
                others,
            ]
            if others
            else []
        )
    )
    publish("table1", [body], write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
