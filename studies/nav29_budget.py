"""Which communication budget Table I's N=29 MACD-RL cell trains with: the probe's two arms and the rule's choice.

    python train.py --sweep studies/sweeps/nav29_budget.yaml --workers 2 --threads 1
    python studies/nav29_budget.py --record     # read the runs (evaluations, TensorBoard), write the record
    python studies/nav29_budget.py [--no-write | --check]    # the section and figure, from the record alone

The arms (``studies/sweeps/nav29_budget.yaml``) start from the chain's N=20 MACD-RL model with the N=29 cell's
config, seed and learning-rate schedule and differ only in the budget: none, or the kept fraction held at 0.5 by a
PI multiplier. Beside them, the cell as it first ran (a plain Lagrange multiplier, superseded). Each run's curve is
kept up to 700k steps, that cell's last point; the chosen arm went on as Table I's cell ("table1_current").
The rule, set in the spec before either arm ran: the higher mean validation success over the evaluations from 200k
steps to the last point both arms reached (at most ``WINDOW_END``); within 2 points, fewer mean steps. Writes
``studies/records/nav29_budget.json``, ``studies/records/nav29_budget.png`` and the "nav29_budget" section of
benchmarks/RESULTS.md.
"""

from __future__ import annotations

import json
import pathlib
import sys

import numpy as np
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from results_md import benchmark_parser, publish, read_tensorboard, saved_figure  # noqa: E402

from sb3_macd.runs import RunDir  # noqa: E402

RECORD = ROOT / "studies" / "records" / "nav29_budget.json"
FIGURE = ROOT / "studies" / "records" / "nav29_budget.png"
WINDOW_START, WINDOW_END = 200_000, 400_000
#: each run's folder and its budget's lagrange_kp (None: no budget). The arm chosen went on as Table I's cell (its
#: folder moved there), and the cell as first run was moved aside to runs/superseded/
RUNS = {
    "no budget": ("runs/sweeps/nav29_budget/nav29_nobudget_macd_s0", None),
    "kept held at 0.5, PI multiplier (kp 30, lr 0.05)": ("runs/sweeps/table1_current/nav29_macd_s0", 30.0),
    "kept held at 0.5, plain multiplier (lr 0.5; the cell as first run, superseded)": (
        "runs/superseded/table1_current/nav29_macd_s0",
        0.0,
    ),
}
ARMS = tuple(RUNS)[:2]
KEYS = ("comm/kept_edge_fraction", "comm/lagrange_multiplier")
UP_TO = 700_000  # the old cell's last point: the record keeps each run's curve up to here


def find_run(label: str, folder: str, kp: float | None) -> pathlib.Path:
    """``folder``, checked to be this run: its config's budget is ``kp``'s."""
    config = ROOT / folder / "config.yaml"
    if not config.is_file():
        raise SystemExit(f"--record: {folder} has no config.yaml (run the probe, on the chain's machine)")
    algo = yaml.safe_load(config.read_text())["algo_kwargs"]
    found = None if algo.get("target_kept_fraction") is None else float(algo.get("lagrange_kp", 0.0))
    if found != kp:
        raise SystemExit(f"--record: {folder} is not '{label}' (its lagrange_kp is {found}, expected {kp})")
    return ROOT / folder


def read(run: pathlib.Path) -> dict:
    evaluations = [
        {k: e[k] for k in ("timesteps", "success", "steps", "wall_time_min")}
        for e in RunDir(run).evaluations()
        if e["timesteps"] <= UP_TO
    ]
    scalars = read_tensorboard(run, KEYS)
    # the last logged value at or before each evaluation point (an update ends every 4,096 steps)
    at = {}
    for key in KEYS:
        points = sorted((int(s), v) for s, v in scalars.get(key, []))
        at[key] = [next((v for s, v in reversed(points) if s <= e["timesteps"]), None) for e in evaluations]
    return {"run": str(run.relative_to(ROOT)), "evaluations": evaluations, **at}


def choose(record: dict) -> dict:
    """The rule of the spec, on the two arms' records."""
    common = min(max(e["timesteps"] for e in record["runs"][arm]["evaluations"]) for arm in ARMS)
    end = min(common, WINDOW_END)
    scores = {}
    for arm in ARMS:
        window = [e for e in record["runs"][arm]["evaluations"] if WINDOW_START <= e["timesteps"] <= end]
        scores[arm] = {
            "success": float(np.mean([e["success"] for e in window])) if window else float("nan"),
            "steps": float(np.mean([e["steps"] for e in window])) if window else float("nan"),
            "points": len(window),
        }
    a, b = ARMS
    if abs(scores[a]["success"] - scores[b]["success"]) <= 0.02:
        chosen = min(ARMS, key=lambda arm: scores[arm]["steps"])
    else:
        chosen = max(ARMS, key=lambda arm: scores[arm]["success"])
    return {"window": [WINDOW_START, end], "scores": scores, "chosen": chosen}


def _fmt(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def lines(record: dict) -> list[str]:
    decision = choose(record)
    out = [
        "## N=29's communication budget, chosen on validation (`studies/nav29_budget.py`)",
        "",
        "Table I's N=29 MACD-RL cell held its kept fraction at 0.5 with a plain Lagrange multiplier, a choice made from "
        'training statistics alone; the multiplier wound up and the kept fraction overshot ("filter_drift"). Two arms '
        "(`studies/sweeps/nav29_budget.yaml`) from the chain's N=20 MACD-RL model with the cell's config, seed 0 and "
        "3M-step learning-rate schedule, side by side on this machine's 2 cores, one thread each, differing only in "
        "the budget; the cell as first run beside them. Validation: 50 episodes (seeds 500,000 + k, deterministic) "
        "every 100k steps; kept fraction and multiplier: the training rollouts' (TensorBoard) at that point. The rule, "
        "set before either arm ran: the higher mean validation success from 200k steps to the last point both arms "
        "reached (at most 400k); within 2 points, fewer mean steps. One seed: indicative. Record: "
        "`studies/records/nav29_budget.json`; curves: `studies/records/nav29_budget.png`.",
        "",
        "| run | steps | minutes | validation success / steps | kept fraction (training) | multiplier |",
        "|---|---|---|---|---|---|",
    ]
    for label, row in record["runs"].items():
        for i, e in enumerate(row["evaluations"]):
            kept, lam = row["comm/kept_edge_fraction"][i], row["comm/lagrange_multiplier"][i]
            out.append(
                f"| {label if i == 0 else ''} | {e['timesteps']:,} | {e['wall_time_min']:.0f} | "
                f"{100 * e['success']:.0f}% / {e['steps']:.2f} | {_fmt(kept)} | {_fmt(lam)} |"
            )
    start, end = decision["window"]
    out += ["", f"The rule's window, {start:,} to {end:,} steps:", "", "| arm | points | mean success | mean steps |",
            "|---|---|---|---|"]  # fmt: skip
    for arm, score in decision["scores"].items():
        out.append(f"| {arm} | {score['points']} | {100 * score['success']:.1f}% | {score['steps']:.2f} |")
    if end < start:
        out += ["", "No choice yet: the arms have not both reached the window."]
    else:
        out += ["", f"Chosen: **{decision['chosen']}**; that arm's run continues as the N=29 MACD-RL cell of "
                "`studies/sweeps/table1_current.yaml`."]  # fmt: skip
    return out


def plot(record: dict) -> None:
    with saved_figure(FIGURE, 1, 2, figsize=(11, 4), title="Table I, N=29 MACD-RL: the budget probe") as (_, axes):
        for label, row in record["runs"].items():
            steps = [e["timesteps"] / 1e3 for e in row["evaluations"]]
            axes[0].plot(steps, [100 * e["success"] for e in row["evaluations"]], marker="o", label=label)
            kept = [np.nan if v is None else v for v in row["comm/kept_edge_fraction"]]
            axes[1].plot(steps, kept, marker="o", label=label)
        axes[0].set(xlabel="env steps (thousands)", ylabel="validation success %", title="50 validation episodes")
        axes[1].axhline(0.5, color="grey", linestyle="--", linewidth=1)
        axes[1].set(xlabel="env steps (thousands)", ylabel="kept fraction of in-range edges", title="training rollouts")
        axes[0].legend(fontsize=7)


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--record", action="store_true", help="read the runs' evaluations and TensorBoard logs")
    args = parser.parse_args()
    if args.record:
        record = {"runs": {label: read(find_run(label, *where)) for label, where in RUNS.items()}}
        RECORD.write_text(json.dumps(record, indent=1) + "\n")
    if not RECORD.is_file():
        parser.error(f"no record {RECORD.relative_to(ROOT)}: run with --record first")
    record = json.loads(RECORD.read_text())
    if not args.check:
        plot(record)
    publish("nav29_budget", lines(record), write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
