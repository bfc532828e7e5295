"""Which prey Table II uses: the one on which communication matters, chosen on validation episodes.

    python studies/prey_choice.py --score [--sweep runs/sweeps/prey_choice]   # score the finished cells
    python studies/prey_choice.py [--no-write | --check]                     # the section, from the records

``studies/sweeps/prey_choice.yaml`` trains TRANSFER and ``none`` (the same network, self-loops only) at 3v1 and 7v2
against the default fleeing prey and the documented "evade" prey; each cell's model is its checkpoint rule's choice
(``chosen_model.zip``). ``--score`` runs every finished cell's chosen model on 300 validation episodes (seeds
500,000 + k, deterministic, on the scenario it was trained on) and writes ``studies/records/prey_choice/<cell>.json``
(per-episode success, steps and reward). The section compares ``none`` with TRANSFER per prey and team (Welch,
5%) and applies the rule written in the spec before any cell ran: the prey on which ``none`` needs significantly
more steps than TRANSFER in both teams; the default prey if it is one of them; the default prey, reported as a
scenario where communication does not matter, if neither is. MACD-RL takes no part: the prey is chosen on the
baseline and the ablation, so the choice cannot favour the filter.
"""

from __future__ import annotations

import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from results_md import benchmark_parser, machine, publish  # noqa: E402

from sb3_macd.evaluation import HIGHER_IS_BETTER, METRICS, EpisodeResults, welch_mark  # noqa: E402
from sb3_macd.runs import RunDir  # noqa: E402
from sb3_macd.seeds import VALIDATION_SEED  # noqa: E402

RECORDS = ROOT / "studies" / "records" / "prey_choice"
EPISODES = 300
DEFAULT_PREY = "flee"
TEAMS = ("3v1", "7v2")
PREYS = ("flee", "evade")


def score(sweep: pathlib.Path, episodes: int) -> None:
    """Evaluate each finished cell's chosen model on validation episodes; one record per cell."""
    from sb3_macd.training import evaluate_saved_model

    RECORDS.mkdir(parents=True, exist_ok=True)
    cells = [RunDir(p) for p in sorted(sweep.iterdir()) if p.is_dir() and RunDir(p).sweep_cell() is not None]
    if not cells:
        raise SystemExit(f"{sweep} holds no finished cell (sweep_cell.json): run the prey_choice sweep first")
    for run in cells:
        record = run.sweep_cell()
        cell, config = record["cell"], record["config"]
        result = evaluate_saved_model(run.chosen_model_file, episodes, VALIDATION_SEED, name=cell["id"])[0]
        out = {
            "method": cell["method"],
            "team": cell["team"],
            "prey": config["env_kwargs"].get("prey_policy", DEFAULT_PREY),
            "chosen": record["chosen"],
            "trained_timesteps": record["result"]["timesteps"],
            "seed": VALIDATION_SEED,
            "machine": machine(),
            **result.to_json(),  # name, summary, per-episode results
        }
        (RECORDS / f"{cell['id']}.json").write_text(json.dumps(out) + "\n")
        summary = result.summary()
        print(cell["id"], out["prey"], f"success {summary['success_mean']:.1f}%, steps {summary['steps_mean']:.2f}")


def load_records() -> dict[tuple[str, str, str], dict]:
    """(prey, team, method) -> record."""
    records = {}
    for path in sorted(RECORDS.glob("*.json")):
        r = json.loads(path.read_text())
        records[(r["prey"], r["team"], r["method"])] = r
    return records


def as_results(record: dict) -> EpisodeResults:
    return EpisodeResults.from_json(record)


def choose(records: dict[tuple[str, str, str], dict]) -> tuple[str | None, dict[str, bool]]:
    """The rule. Returns the prey (None until every cell is scored) and, per prey, whether ``none`` needs
    significantly more steps than TRANSFER in both teams."""
    matters = {}
    for prey in PREYS:
        per_team = []
        for team in TEAMS:
            base, ablation = records.get((prey, team, "transfer")), records.get((prey, team, "none"))
            if base is None or ablation is None:
                return None, matters
            steps = welch_mark(as_results(ablation).steps, as_results(base).steps, HIGHER_IS_BETTER["steps"])
            per_team.append(steps == "-")  # "-": none significantly worse (more steps) than TRANSFER
        matters[prey] = all(per_team)
    if matters[DEFAULT_PREY] or not any(matters.values()):
        return DEFAULT_PREY, matters
    return next(p for p in PREYS if matters[p]), matters


def section(records: dict[tuple[str, str, str], dict]) -> list[str]:
    any_record = next(iter(records.values()), None)
    lines = [
        "## Which prey Table II uses: where communication matters (`studies/prey_choice.py`)",
        "",
        "`studies/sweeps/prey_choice.yaml`: TRANSFER and `none` (the same network, self-loops only) trained from "
        "scratch with the package's predator-prey configs (600k steps a cell, seed 0), each cell's model chosen by "
        "the checkpoint rule; here each chosen model on "
        + (
            f"{any_record['summary']['episodes']} validation episodes (seeds {any_record['seed']:,} + k, deterministic; "
            f"{any_record['machine']}). "
            if any_record
            else "validation episodes. "
        )
        + "Marks: `none` against TRANSFER (success, steps, reward; Welch 5%). The rule, written in the spec before any "
        "cell ran: the prey on which `none` needs significantly more steps than TRANSFER in both teams (the default, "
        "`flee`, if it is one).",
        "",
        "| prey | team | TRANSFER success % | TRANSFER steps | none success % | none steps | none vs TRANSFER |",
        "|---|---|---|---|---|---|---|",
    ]
    for prey in PREYS:
        for team in TEAMS:
            base, ablation = records.get((prey, team, "transfer")), records.get((prey, team, "none"))
            cells = []
            for r in (base, ablation):
                s = None if r is None else r["summary"]
                cells += ["-", "-"] if s is None else [f"{s['success_mean']:.1f}", f"{s['steps_mean']:.2f}"]
            marks = "-"
            if base is not None and ablation is not None:
                a, b = as_results(ablation), as_results(base)
                marks = " ".join(welch_mark(getattr(a, m), getattr(b, m), HIGHER_IS_BETTER[m]) for m in METRICS)
            lines.append(f"| {prey} | {team} | " + " | ".join(cells) + f" | {marks} |")
    prey, matters = choose(records)
    lines.append("")
    if prey is None:
        lines.append("Not chosen yet: not every cell is scored.")
    else:
        said = ", ".join(f"{p}: {'yes' if m else 'no'}" for p, m in matters.items())
        verdict = (
            f"**Table II uses the `{prey}` prey.**"
            if any(matters.values())
            else f"**Communication does not matter on either prey**: Table II uses the default `{prey}` prey, and "
            "cannot test the paper's claim there."
        )
        lines.append(f"`none` needs significantly more steps than TRANSFER in both teams ({said}). {verdict}")
    return lines


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--score", action="store_true", help="evaluate the sweep's finished cells, then write")
    parser.add_argument("--sweep", type=pathlib.Path, default=ROOT / "runs" / "sweeps" / "prey_choice")
    parser.add_argument("--episodes", type=int, default=EPISODES)
    args = parser.parse_args()
    if args.score:
        score(args.sweep, args.episodes)
    publish("prey_choice", section(load_records()), write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
