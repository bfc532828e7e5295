"""What more compute would give Table I's cells at N >= 15, and what it would not: the chain's own curves, projected.

    python studies/compute_trend.py --score-cross    # run the N=20 models at N=15 on validation episodes (minutes)
    python studies/compute_trend.py [--no-write | --check]    # the section and figure, from the records alone

The Table I issue asks, of a missed target, what the next 10x of compute would give and what does not change with
compute. The full-information controller (``benchmarks/paper/oracle.py``: the team assigned optimally with every
position known, each agent driven straight to its landmark; its steps F on the validation seeds,
``studies/records/table1_current_references.json``) is taken as the floor, and each ended cell's validation curve
(50 episodes every 100k steps, ``benchmarks/paper/table1/current``) is read as a gap above F that shrinks as a power law
of the budget:
steps = F + A * t^-b. A least-squares line of log(steps - F) against log2(t) over each of the budget T's last two
doublings, (T/4, T/2] and (T/2, T], gives b per doubling (the gap shrinks by 2^-b per doubling) with its standard
error. From the chosen model's steps S (300 validation episodes), 10x the budget gives F + (S - F) * 10^-b, with
b from the last doubling (+- one standard error). It extrapolates one seed, and a learning-rate schedule that
decays to 0 within the budget, stretched 10x.

A check of the method on the chain itself: the N=20 models run at N=15 (``--score-cross``, the same 300 validation
episodes) have had 3M steps more than the N=15 cells; the N=15 cells' projections at that budget are set beside
what they get. What compute does not move is read from the records as well: the kept fraction of the filter
without a budget over training (``studies/records/filter_drift.json``). Writes ``studies/records/compute_trend.json``
(the cross scores), ``studies/records/compute_trend.png`` and the "compute_trend" section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import json
import math
import pathlib
import sys

import numpy as np
from scipy.stats import linregress

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "studies"))
from chain_progress import CHAIN_TABLE1, METHOD_COLORS, PAPER, REFERENCES, cell_method, team_size  # noqa: E402
from results_md import benchmark_parser, publish, saved_figure  # noqa: E402

from sb3_macd.runs import read_jsonl  # noqa: E402
from sb3_macd.seeds import VALIDATION_SEED  # noqa: E402
from sb3_macd.training import evaluate_saved_model  # noqa: E402

RECORD = ROOT / "studies" / "records" / "compute_trend.json"
FIGURE = ROOT / "studies" / "records" / "compute_trend.png"
DRIFT = ROOT / "studies" / "records" / "filter_drift.json"
CROSS_EPISODES = 300
#: the models run at another team size for the check: (model, team size it is run at, its cell, the cell it extends)
CROSS = [
    ("models/navigation_n20_macd.zip", 15, "nav20_macd_s0", "nav15_macd_s0"),
    ("models/navigation_n20_transfer.zip", 15, "nav20_transfer_s0", "nav15_transfer_s0"),
]


def floors() -> dict[int, dict[str, float]]:
    """Per team size, the steps of the full-information controller (the floor) and of the decentralised controller
    that sees every entity in range and does not communicate, on the references' validation episodes."""
    if not REFERENCES.is_file():
        raise SystemExit(f"no {REFERENCES.relative_to(ROOT)}: python studies/chain_progress.py --score-references")
    teams = json.loads(REFERENCES.read_text())["teams"]
    pick = lambda scores, prefix: next(s["steps"] for k, s in scores.items() if k.startswith(prefix))  # noqa: E731
    return {int(n): {"full": pick(c, "full information"), "scripted": pick(c, "decentralised")} for n, c in teams.items()}


def exponent(evaluations: list[dict], floor: float, low: float, high: float) -> dict | None:
    """Least squares of log(steps - floor) on log2(env-steps) over the evaluations in (low, high]: b, the gap's
    shrink per doubling (the gap is multiplied by 2^-b), and its standard error; None with fewer than 3 points."""
    points = [(math.log2(e["timesteps"]), math.log(e["steps"] - floor))
              for e in evaluations if low < e["timesteps"] <= high and e["steps"] > floor]  # fmt: skip
    if len(points) < 3:
        return None
    fit = linregress(*np.array(points).T)
    return {"points": len(points), "b": -float(fit.slope) / math.log(2), "se": float(fit.stderr) / math.log(2)}


def project(start: float, floor: float, fit: dict, factor: float) -> dict:
    """The chosen model's steps ``start`` at ``factor`` times the budget: F + (start - F) * factor^-b, and the same at
    b -+ one standard error (a fit that does not shrink the gap, b <= 0, projects no change)."""
    at = lambda b: floor + (start - floor) * factor ** -max(0.0, b)  # noqa: E731
    return {"steps": at(fit["b"]), "high": at(fit["b"] - fit["se"]), "low": at(fit["b"] + fit["se"])}


def cells() -> dict[str, dict]:
    """The ended cells at N >= 15: their validation curves and the checkpoint rule's choice."""
    found = {}
    for folder in sorted(CHAIN_TABLE1.glob("nav*")):
        done = folder / "sweep_cell.json"
        if team_size(folder.name) < 15 or not done.is_file():
            continue
        record = json.loads(done.read_text())
        evaluations = read_jsonl(folder / "evaluations.jsonl")
        found[folder.name] = {"evaluations": evaluations, "chosen": record["chosen"]}
    return found


def analyse(cell: dict, floor: float) -> dict:
    budget = max(e["timesteps"] for e in cell["evaluations"])
    last = exponent(cell["evaluations"], floor, budget / 2, budget)
    before = exponent(cell["evaluations"], floor, budget / 4, budget / 2)
    out = {"budget": budget, "last": last, "before": before, "start": cell["chosen"]["steps"]}
    if last is not None:
        out["10x"] = project(out["start"], floor, last, 10.0)
    if before is not None:
        out["10x_before"] = project(out["start"], floor, before, 10.0)
    return out


def score_cross() -> None:
    rows = []
    for model, n, cell, extends in CROSS:
        summary = evaluate_saved_model(ROOT / model, CROSS_EPISODES, VALIDATION_SEED, n_agents=n)[0].summary()
        rows.append({"model": model, "team_size": n, "cell": cell, "extends": extends,
                     "success": round(summary["success_mean"], 2), "steps": round(summary["steps_mean"], 2)})  # fmt: skip
        print(rows[-1])
    record = {"episodes": CROSS_EPISODES, "seed": VALIDATION_SEED, "cross": rows}
    RECORD.write_text(json.dumps(record, indent=1) + "\n")


def kept_rows() -> list[str]:
    """The kept fraction of MACD-RL cells without a budget, at the first and last training point (filter_drift)."""
    if not DRIFT.is_file():
        return []
    rows = []
    for cell, row in json.loads(DRIFT.read_text()).items():
        if cell.startswith("nav") and team_size(cell) >= 15 and row.get("target_kept_fraction") is None:
            (t0, k0), (t1, k1) = row["curve"][0], row["curve"][-1]
            rows.append(f"| {cell} | {k0:.2f} ({t0:,}) | {k1:.2f} ({t1:,}) |")
    return rows


def lines(found: dict[str, dict], cross: dict) -> list[str]:
    floor = floors()
    out = [
        "## What more compute would give at N >= 15, and what it would not (`studies/compute_trend.py`)",
        "",
        f"Each ended Table I cell of the current design with N >= 15 (`{CHAIN_TABLE1.relative_to(ROOT)}`), read as a gap "
        "above F, the steps of the full-information controller (`benchmarks/paper/oracle.py`: the team assigned "
        "optimally with every position known, each agent driven straight to its landmark; 100 validation episodes, "
        "`studies/records/table1_current_references.json`; taken as the floor), a gap that shrinks as a power law "
        "of the cell's env-steps t: "
        "steps = F + A t^-b. b: a least-squares line of log(validation steps - F) against log2 t (50 validation "
        "episodes, seeds 500,000 + k, every 100k steps; a failure counts 50) over each of the budget T's last two "
        "doublings, (T/4, T/2] and (T/2, T]; per doubling the gap is multiplied by 2^-b. 10x: F + (S - F) 10^-b from "
        "the chosen model's steps S on 300 validation episodes and the last doubling's b, in brackets at b -+ one "
        "standard error; beside it with the earlier doubling's b, since the last doubling is also where the "
        "learning rate anneals to 0 and b grows in most cells (a run 10x as long anneals 10x later). It "
        "extrapolates one seed per cell and a learning-rate schedule that decays to 0 within the budget, stretched "
        "10x. The last column: ten times the cell's own training time (one thread, beside one other training run, "
        "this machine). Record: `studies/records/compute_trend.json`; figure: "
        "`studies/records/compute_trend.png`.",
        "",
        "| cell | budget T | chosen: success / steps S | F | b over (T/4, T/2] | b over (T/2, T] | steps at 10x T "
        "| at 10x T, the earlier b | paper MACD-RL | decentralised scripted, no communication | 10x T at the cell's "
        "pace (hours) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    fmt = lambda fit: "-" if fit is None else f"{fit['b']:.2f} +- {fit['se']:.2f} ({fit['points']})"  # noqa: E731
    for name, cell in found.items():
        n = team_size(name)
        a = analyse(cell, floor[n]["full"])
        p, q = a.get("10x"), a.get("10x_before")
        ten = "-" if p is None else f"{p['steps']:.1f} ({p['low']:.1f} to {p['high']:.1f})"
        ten_before = "-" if q is None else f"{q['steps']:.1f}"
        out.append(
            f"| {name} | {a['budget']:,} | {cell['chosen']['success']:.1%} / {a['start']:.2f} | {floor[n]['full']:.2f} "
            f"| {fmt(a['before'])} | {fmt(a['last'])} | {ten} | {ten_before} | {PAPER[f'nav{n}']} "
            f"| {floor[n]['scripted']:.2f} | {10 * cell['evaluations'][-1]['wall_time_min'] / 60:.1f} |"
        )
    checks = []
    for row in cross.get("cross", []):
        base, extra = found.get(row["extends"]), found.get(row["cell"])
        if base is None or extra is None:
            continue
        f = floor[team_size(row["extends"])]["full"]
        a = analyse(base, f)
        factor = (a["budget"] + max(e["timesteps"] for e in extra["evaluations"])) / a["budget"]
        p = project(a["start"], f, a["last"], factor)
        q = "-" if a["before"] is None else f"{project(a['start'], f, a['before'], factor)['steps']:.2f}"
        checks.append(
            f"| `{row['model']}` | {factor:.2f}x | {p['steps']:.2f} ({p['low']:.2f} to {p['high']:.2f}) | {q} | "
            f"{row['success']:.1f}% / {row['steps']:.2f} |"
        )
    if checks:
        out += [
            "",
            f"The method checked on the chain ({cross['episodes']} validation episodes, seeds {cross['seed']:,} + k, "
            "`--score-cross`): each N=20 model run at N=15 has had its N=20 cell's budget on top of its N=15 cell's; "
            "the N=15 cell's projection at that budget beside what the N=20 model gets at N=15:",
            "",
            "| model at N=15 | budget over the N=15 cell's | projected steps | with the earlier b | "
            "measured: success / steps |",
            "|---|---|---|---|---|",
            *checks,
        ]
    kept = kept_rows()
    if kept:
        out += [
            "",
            "What compute does not give: without a budget MACD-RL's filter keeps more of the in-range edges the "
            "longer it trains (training rollouts, `studies/records/filter_drift.json`; the target is at most 0.5):",
            "",
            "| cell | kept fraction, first point (steps) | last point (steps) |",
            "|---|---|---|",
            *kept,
        ]
    return out


def plot(found: dict[str, dict], cross: dict) -> None:
    teams = sorted({team_size(name) for name in found})
    if not teams:
        return
    floor = floors()
    grid = dict(figsize=(4.2 * len(teams), 4.6), sharey=True, squeeze=False)
    title = "Table I, N >= 15: validation steps against the budget, the power law above the floor to 10x"
    with saved_figure(FIGURE, 1, len(teams), title=title, **grid) as (_, axes):
        for ax, n in zip(axes[0], teams):
            f = floor[n]["full"]
            for name, cell in found.items():
                if team_size(name) != n:
                    continue
                a, color = analyse(cell, f), METHOD_COLORS[cell_method(name)]
                evals = cell["evaluations"]
                ax.plot([e["timesteps"] for e in evals], [e["steps"] for e in evals], ".", color=color, label=name)
                t = np.geomspace(a["budget"], 10 * a["budget"], 20)
                for fit, style in ((a["last"], "--"), (a["before"], ":")):
                    if fit is not None:
                        ax.plot(t, [project(a["start"], f, fit, x / a["budget"])["steps"] for x in t], style, color=color)
            for row in cross.get("cross", []):
                if row["team_size"] == n and row["cell"] in found and row["extends"] in found:
                    budget = sum(max(e["timesteps"] for e in found[c]["evaluations"]) for c in (row["cell"], row["extends"]))
                    color = METHOD_COLORS[cell_method(row["cell"])]
                    ax.plot([budget], [row["steps"]], "x", color=color, markersize=9, label=f"{row['cell']} run at N={n}")
            paper = float(PAPER[f"nav{n}"].split("/")[1])
            ax.axhline(paper, color="black", linestyle="--", linewidth=1, label=f"paper MACD-RL ({paper})")
            ax.axhline(f, color="grey", linestyle=(0, (1, 3)), linewidth=1, label=f"full information, the floor ({f})")
            ax.axhline(floor[n]["scripted"], color="grey", linestyle="-.", linewidth=1,
                       label=f"decentralised scripted ({floor[n]['scripted']})")  # fmt: skip
            ax.set_xscale("log")
            ax.set_title(f"N = {n}", fontsize=9)
            ax.set_xlabel("env-steps of the cell (log); projected: dashed last, dotted earlier b", fontsize=7)
            ax.legend(fontsize=6)
        axes[0][0].set_ylabel("validation steps (a failure counts 50)", fontsize=8)


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--score-cross", action="store_true", help="run the N=20 models at N=15 (validation episodes)")
    args = parser.parse_args()
    if args.score_cross:
        score_cross()
    cross = json.loads(RECORD.read_text()) if RECORD.is_file() else {}
    found = cells()
    if not args.check and not args.no_write:
        plot(found, cross)
    publish("compute_trend", lines(found, cross), write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
