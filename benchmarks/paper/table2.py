"""Paper Table II on our predator-prey: the shipped models (default fleeing prey) and the harder evading prey.

    python benchmarks/paper/table2.py [--episodes 100] [--no-write] [--collect runs/sweeps/prey_evade]

Evaluates ``models/predator_prey_<team>_<method>.zip`` (trained against ``prey_policy="flee"``, the default) and
``benchmarks/paper/prey/predator_prey_<team>_evade_<method>.zip`` (the same models fine-tuned against
``prey_policy="evade"`` by ``studies/sweeps/prey_evade.yaml``) for ``--episodes`` episodes on the evaluation
seeds, acting deterministically, each on the prey it was trained against; the shipped models also run zero-shot
against the evading prey. Writes the "Table II" section of benchmarks/RESULTS.md: per team, success, steps
(until every prey is captured, or the 100-step limit), reward and messages per agent per step for MACD-RL and
TRANSFER, Welch marks against TRANSFER, the paper's steps, and the wall-clock that trained each model.
``--collect DIR`` first copies the chosen models of a finished ``prey_evade`` sweep into benchmarks/paper/prey/ (with
their config, ``sweep_cell.json`` as ``.best.json`` and a ``.train.json`` that adds the shipped model's time).
"""

from __future__ import annotations

import json
import pathlib
import shutil
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))  # results_md
from results_md import benchmark_parser, machine, publish  # noqa: E402

from sb3_macd.evaluation import EVAL_SEED  # noqa: E402
from sb3_macd.runs import RunDir  # noqa: E402
from sb3_macd.sweeps import paper_tables  # noqa: E402
from sb3_macd.training import evaluate_saved_model  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
TEAMS = ("3v1", "5v2", "7v2", "7v4")
#: paper Table II, steps to capture every prey (MACD-RL, TRANSFER)
PAPER_STEPS = {"3v1": (20.2, 22.17), "5v2": (31.12, 34.25), "7v2": (35.26, 40.13), "7v4": (40.11, 48.05)}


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
    _, text = paper_tables(entries, "markdown", titles=False)
    lines = text.splitlines()
    lines[0] += " paper MACD-RL steps | paper TRANSFER steps | minutes MACD-RL / TRANSFER |"
    lines[1] += "---|---|---|"
    for i, line in enumerate(lines[2:], start=2):
        team = line.split("|")[1].strip()
        times = " / ".join(minutes(files[(team, m)]) for m in ("macd", "transfer"))
        lines[i] += f" {PAPER_STEPS[team][0]} | {PAPER_STEPS[team][1]} | {times} |"
    return "\n".join(lines)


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


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--collect", type=pathlib.Path, help="a finished prey_evade sweep folder to copy models from")
    args = parser.parse_args()
    if args.collect:
        collect(args.collect)
    shipped = {(t, m): ROOT / "models" / f"predator_prey_{t}_{m}.zip" for t in TEAMS for m in ("macd", "transfer")}
    evade = {
        (t, m): ROOT / "benchmarks" / "paper" / "prey" / f"predator_prey_{t}_evade_{m}.zip"
        for t in TEAMS
        for m in ("macd", "transfer")
    }
    how = (
        f"{args.episodes} episodes per model on the evaluation seeds {EVAL_SEED:,} + k, acting deterministically; "
        "Welch's t-test (5%) against TRANSFER, order success/steps/reward (`+` better, `=` no significant "
        f"difference, `-` worse); minutes: the wall-clock that trained the model, all stages ({machine()}, "
        "1 torch thread per run, two runs side by side)."
    )
    body = "\n\n".join(
        [
            "## Table II: predator-prey (`benchmarks/paper/table2.py`)",
            "Steps: until every prey is captured (the episode ends), or the 100-step limit. Reward: the predators' "
            "mean per-agent reward per step (10 per predator touching a prey at its capture, minus 0.1 x the "
            "distance to the nearest remaining prey each step), averaged over the episode: not the paper's scale. "
            "Messages: kept neighbours per agent per step. " + how,
            "**The shipped models, default prey** (`prey_policy=flee`: flees the predators' inverse-square "
            "weighted mass, speed 1.3 against the predators' 1.0, sees everything, 10% random moves). Chain: 3v1 "
            "from scratch, then 5v2, 7v2, 7v4 each warm-started from the previous team's shipped model, 600k steps "
            "each, `predator_prey_<method>.yaml` (models/README.md). The 3v1 MACD-RL model was since retrained "
            "with the beta-VAE and `detach_kl` of the recipe study; the 5v2 MACD-RL model and the 3v1 evading-prey "
            "fine-tune below started from the earlier 3v1 model, whose cognitions had collapsed.",
            table(shipped, args.episodes),
            "**The same models zero-shot against the evading prey** (`prey_policy=evade`: takes the move that "
            "leaves the nearest predator farthest away 3 steps ahead, running for the gaps).",
            table(shipped, args.episodes, prey="evade"),
            "**Fine-tuned against the evading prey** (`studies/sweeps/prey_evade.yaml`: each shipped model "
            "600k more steps with `prey_policy=evade`, both methods alike; models in benchmarks/paper/prey/; minutes "
            "include the shipped model's).",
            table(evade, args.episodes),
        ]
    )
    publish("table2", [body], write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
