"""Paper Table II on our predator-prey: the current design's three-seed table, then the first design's models.

    python benchmarks/paper/table2.py [--episodes 100] [--records-only] [--no-write | --check]
    python benchmarks/paper/table2.py --collect runs/sweeps/prey_evade      # first copy a prey_evade sweep's models

Section "table2", from stored records only: the current design's cells (``studies/sweeps/table2_current.yaml``:
every method and training seed, each cell's model chosen by the checkpoint rule on validation episodes), kept in
``benchmarks/paper/table2/current/<cell>/`` by ``tools/keep_wip.py --records-only`` once its chains ended. Each cell's
episodes on the evaluation seeds are its ``sweep_eval.json`` (``evaluate.py --sweep``), keyed by the model's sha256;
the table is the mean +- std over seeds and Welch's test over the pooled episodes, beside the paper's steps, the
chains' minutes and whether ``models/predator_prey_<team>_<method>.zip`` is seed 0's chosen model. ``--check`` with
``--records-only`` regenerates it in CI.

Section "table2_first_design" (skipped with ``--records-only``), evaluated: the first design's models (4 slots,
one team value; ``models/`` until the current design's replaced them, then ``benchmarks/paper/table2/first_design/``,
``tools/pick.py --archive``), trained against ``prey_policy="flee"`` (the default), ``--episodes`` episodes each on
the evaluation seeds, acting deterministically, on that prey and zero-shot against the evading prey; and
``benchmarks/paper/prey/predator_prey_<team>_evade_<method>.zip``, the same models fine-tuned against
``prey_policy="evade"`` by ``studies/sweeps/prey_evade.yaml``. Per team, success, steps (until every prey is captured,
or the 100-step limit), reward and messages per agent per step for MACD-RL and TRANSFER, Welch marks against
TRANSFER, the paper's steps, and the wall-clock that trained each model. ``--collect DIR`` first copies the chosen
models of a finished ``prey_evade`` sweep into benchmarks/paper/prey/ (with their config, ``sweep_cell.json`` as
``.best.json`` and a ``.train.json`` that adds the shipped model's time).
"""

from __future__ import annotations

import hashlib
import json
import pathlib
import shutil
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))  # results_md
from results_md import benchmark_parser, machine, publish  # noqa: E402

from sb3_macd.evaluation import EVAL_SEED  # noqa: E402
from sb3_macd.runs import RunDir  # noqa: E402
from sb3_macd.sweeps import how_measured, paper_tables, read_yaml, recorded_entries  # noqa: E402
from sb3_macd.sweeps.tables import LABELS  # noqa: E402
from sb3_macd.training import evaluate_saved_model  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
TEAMS = ("3v1", "5v2", "7v2", "7v4")
#: paper Table II, steps to capture every prey (MACD-RL, TRANSFER)
PAPER_STEPS = {"3v1": (20.2, 22.17), "5v2": (31.12, 34.25), "7v2": (35.26, 40.13), "7v4": (40.11, 48.05)}
PAPER_COLUMNS = {
    "paper MACD-RL steps": {team: str(steps[0]) for team, steps in PAPER_STEPS.items()},
    "paper TRANSFER steps": {team: str(steps[1]) for team, steps in PAPER_STEPS.items()},
}
SPEC = ROOT / "studies" / "sweeps" / "table2_current.yaml"
#: the current design's cells' records (tools/keep_wip.py --records-only), one folder per cell, method and seed
RECORDS = ROOT / "benchmarks" / "paper" / "table2" / "current"
#: the first design's models once the current design's replaced them in models/ (tools/pick.py --archive)
FIRST_DESIGN = ROOT / "benchmarks" / "paper" / "table2" / "first_design"
STEPS_AND_REWARD = (
    "Steps: until every prey is captured (the episode ends), or the 100-step limit. Reward: the predators' "
    "mean per-agent reward per step (10 per predator touching a prey at its capture, minus 0.1 x the "
    "distance to the nearest remaining prey each step), averaged over the episode: not the paper's scale. "
    "Messages: kept neighbours per agent per step."
)


def shipped_model(team: str, method: str) -> pathlib.Path:
    return ROOT / "models" / f"predator_prey_{team}_{method}.zip"


def first_design_model(team: str, method: str) -> pathlib.Path:
    """The first design's model of a team and method: archived once the current design's replaced it."""
    archived = FIRST_DESIGN / shipped_model(team, method).name
    return archived if archived.is_file() else shipped_model(team, method)


def chain_minutes(folder: pathlib.Path) -> float:
    """A cell's wall-clock minutes and those of the cells its chain started from (``depends_on``, beside it)."""
    record = RunDir(folder).sweep_cell()
    parent = record["cell"].get("depends_on")
    return float(record["result"]["wall_time_min"]) + (chain_minutes(folder.parent / parent) if parent else 0.0)


def is_shipped(entry: dict) -> bool:
    """Whether ``models/`` ships this cell's chosen model: the same file the evaluation-seed episodes were of."""
    path = shipped_model(entry["team"], entry["method"])
    return path.is_file() and hashlib.sha256(path.read_bytes()).hexdigest() == entry["model_sha256"]


def current_lines(records: pathlib.Path, spec_path: pathlib.Path) -> list[str]:
    """The current design's table from its cells' stored records: every team that ended for every method and seed."""
    spec = read_yaml(spec_path, "sweep spec")
    methods, seeds = spec["methods"], spec["seeds"]
    entries, measured = recorded_entries(sorted(p for p in records.glob("*") if p.is_dir()), methods, seeds)
    if not entries:
        return [
            f"No team has ended for every method and seed yet: the chains wait in `models/wip/{spec['name']}/` "
            f'(RESULTS "{spec["name"]}").'
        ]
    minutes, shipped = {}, {}
    for team in {e["team"] for e in entries}:
        cells = [e for e in entries if e["team"] == team]
        per_method = [np.mean([chain_minutes(e["folder"]) for e in cells if e["method"] == m]) for m in methods]
        minutes[team] = " / ".join(f"{m:.0f}" for m in per_method)
        shipped[team] = "yes" if all(is_shipped(e) for e in cells if e["seed"] == seeds[0]) else "no"
    columns = {
        **PAPER_COLUMNS,
        f"minutes {' / '.join(LABELS.get(m, m) for m in methods)} (chain, mean over seeds)": minutes,
        f"shipped: seed {seeds[0]}'s models": shipped,
    }
    _, text = paper_tables(entries, "markdown", titles=False, columns=columns)
    episodes, seed = measured
    shown = records.relative_to(ROOT) if records.is_relative_to(ROOT) else records
    return [
        how_measured(entries, episodes, seed)
        + f" The episodes are each cell's `sweep_eval.json` in `{shown}/<cell>/`, kept with its "
        f"records (`tools/keep_wip.py --records-only`). Minutes: the wall-clock of a cell and of the earlier teams of "
        f"its chain ({machine()}, 1 torch thread per run, two runs side by side).",
        text,
    ]


def evaluate(path: pathlib.Path, episodes: int, prey: str | None = None):
    overrides = {"prey_policy": prey} if prey else {}
    return evaluate_saved_model(path, episodes, EVAL_SEED, name=path.stem, **overrides)[0]


def minutes(path: pathlib.Path) -> str:
    record = path.with_suffix(".train.json")
    return f"{json.loads(record.read_text())['wall_time_min']:.0f}" if record.is_file() else "-"


def table(files: dict[tuple[str, str], pathlib.Path], episodes: int, prey: str | None = None) -> str:
    entries = []
    for (team, method), path in files.items():
        if path.is_file():
            entries.append({"env": "predator_prey", "team": team, "method": method, "seed": 0,
                            "result": evaluate(path, episodes, prey)})  # fmt: skip
    times = {t: " / ".join(minutes(files[(t, m)]) for m in ("macd", "transfer")) for t in TEAMS}
    return paper_tables(entries, "markdown", titles=False, columns={**PAPER_COLUMNS, "minutes MACD-RL / TRANSFER": times})[1]


def collect(sweep: pathlib.Path) -> None:
    """Copy the evade sweep's chosen models (and their records) to benchmarks/paper/prey/."""
    out = ROOT / "benchmarks" / "paper" / "prey"
    out.mkdir(exist_ok=True)
    for cell in json.loads((sweep / "cells.json").read_text()):
        run = RunDir(cell["run_dir"])
        done = run.sweep_cell()
        name = out / f"predator_prey_{cell['team']}_evade_{cell['method']}"
        shutil.copy(run.chosen_model_file, name.with_suffix(".zip"))
        shutil.copy(run.config_file, name.with_suffix(".yaml"))
        name.with_suffix(".best.json").write_text(json.dumps(done, indent=1))
        source = pathlib.Path(done["init_from"])
        shipped = json.loads((source if source.is_absolute() else ROOT / source).with_suffix(".train.json").read_text())
        own = run.training()
        record = {
            "timesteps": int(shipped["timesteps"]) + int(done["chosen"]["timesteps"]),
            "wall_time_min": round(float(shipped["wall_time_min"]) + float(own["wall_time_min"]), 2),
            "machine": own["machine"],
            "stages": [
                shipped,
                {"run": str(run), "timesteps": done["chosen"]["timesteps"], "wall_time_min": own["wall_time_min"]},
            ],
        }
        name.with_suffix(".train.json").write_text(json.dumps(record, indent=1))


def first_design_lines(episodes: int) -> list[str]:
    """The first design's models on the default prey and zero-shot against the evading prey, and their fine-tunes
    against the evading prey, evaluated now."""
    first = {(t, m): first_design_model(t, m) for t in TEAMS for m in ("macd", "transfer")}
    evade = {
        (t, m): ROOT / "benchmarks" / "paper" / "prey" / f"predator_prey_{t}_evade_{m}.zip"
        for t in TEAMS
        for m in ("macd", "transfer")
    }
    how = (
        f"{episodes} episodes per model on the evaluation seeds {EVAL_SEED:,} + k, acting deterministically; "
        "Welch's t-test (5%) against TRANSFER, order success/steps/reward (`+` better, `=` no significant "
        f"difference, `-` worse); minutes: the wall-clock that trained the model, all stages ({machine()}, "
        "1 torch thread per run, two runs side by side)."
    )
    return [
        "## Table II, the first design's models (`benchmarks/paper/table2.py`)",
        "The first design: 4 observation slots per kind, one pooled team value and the joint ratio (shipped in "
        "`models/` until the current design's models replaced them; then kept in "
        "`benchmarks/paper/table2/first_design/`, where they still load and evaluate). " + STEPS_AND_REWARD + " " + how,
        "**Default prey** (`prey_policy=flee`: flees the predators' inverse-square "
        "weighted mass, speed 1.3 against the predators' 1.0, sees everything, 10% random moves). Chain: 3v1 "
        "from scratch, then 5v2, 7v2, 7v4 each warm-started from the previous team's model, 600k steps "
        "each, `predator_prey_<method>.yaml` (models/README.md). The 3v1 MACD-RL model was since retrained "
        "with the beta-VAE and `detach_kl` of the recipe study; the 5v2 MACD-RL model and the 3v1 evading-prey "
        "fine-tune below started from the earlier 3v1 model, whose cognitions had collapsed.",
        table(first, episodes),
        "**The same models zero-shot against the evading prey** (`prey_policy=evade`: takes the move that "
        "leaves the nearest predator farthest away 3 steps ahead, running for the gaps).",
        table(first, episodes, prey="evade"),
        "**Fine-tuned against the evading prey** (`studies/sweeps/prey_evade.yaml`: each default-prey model "
        "600k more steps with `prey_policy=evade`, both methods alike; models in benchmarks/paper/prey/; minutes "
        "include the default-prey model's).",
        table(evade, episodes),
    ]


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--records-only", action="store_true", help="only the section made of stored records")
    parser.add_argument("--collect", type=pathlib.Path, help="a finished prey_evade sweep folder to copy models from")
    args = parser.parse_args()
    if args.collect:
        collect(args.collect)
    current = [
        "## Table II: predator-prey (`benchmarks/paper/table2.py`)",
        "The current design (every entity in range, each predator its own reward, value and ratio): "
        "`studies/sweeps/table2_current.yaml`, against the evading prey (chosen on validation episodes, RESULTS "
        '"prey_choice"), MACD-RL, TRANSFER and no communication (the same network, self-loops only), three '
        "training seeds, one chain per method and seed (3v1 from scratch, then each team from the one before), "
        "`predator_prey_<method>.yaml` and 600k steps a cell for every method, each cell's model chosen by the "
        "checkpoint rule on 300 validation episodes. " + STEPS_AND_REWARD,
        *current_lines(RECORDS, SPEC),
    ]
    publish("table2", ["\n\n".join(current)], write=not args.no_write, check=args.check)
    if not args.records_only:
        publish("table2_first_design", ["\n\n".join(first_design_lines(args.episodes))], write=not args.no_write,
                check=args.check)  # fmt: skip


if __name__ == "__main__":
    main()
