"""What held navigation back at N >= 15: probes of the current design's two changes, alone and together.

    python train.py --config studies/design_n3/<cell>.yaml --out runs/design_n3/<cell> --threads 1   # each cell
    python studies/design_probe.py [--collect] [--no-write]
    python studies/design_probe.py --score precision_n15/macd precision_n15/transfer   # then the section

``--score PROBE/CELL ...`` runs the checkpoint rule (``choose_model``: 300 validation episodes) over the cell's run
folder and keeps its scores as ``studies/records/<probe>/<cell>.choice.json``; the section tables them.

A probe is a folder of ``studies/<probe>/*.yaml`` configs; each config's run lives in ``runs/<probe>/<cell>`` and
its evaluation log is kept in ``studies/records/<probe>/<cell>.evaluations.jsonl`` (``--collect`` copies it there,
so the section regenerates without ``runs/``). Two cells run side by side, one torch thread each, on this
2-core machine; minutes are the wall-clock that produced the model (evaluations included), so a cell's
minutes also carry whatever else ran on the machine then (said in the section).

Writes the "design_probe" section of benchmarks/RESULTS.md and ``studies/records/<probe>.png``: validation success
against env-steps and against minutes, one line per cell.
"""

from __future__ import annotations

import json
import pathlib
import shutil
import sys
import textwrap

import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from results_md import benchmark_parser, check_section, saved_figure, update_section  # noqa: E402

from sb3_macd.runs import RunDir, read_jsonl  # noqa: E402

RECORDS = ROOT / "studies" / "records"
EPISODES = 300  # the checkpoint rule's validation episodes, as train.py --sweep's pick_episodes
#: probe folder -> what it asks, and what each cell changes
PROBES = {
    "design_n6_v1": "navigation, curriculum 3 -> 6 (80% at N=3), from scratch, the set encoder's first version "
    "(attention over the entities alone); stopped after 15 of its 30 minutes",
    "design_n6": "navigation N=6 from scratch, curriculum 3 -> 6 (80% at N=3), the package's configs, 30 minutes or "
    "95% validation success at N=6 (50 episodes every 100k steps); the target: 95% within 30 minutes",
    "design_n3": "navigation N=3, TRANSFER, from scratch, 6 minutes or 80% validation success (50 episodes every 50k steps)",
    "design_n15": "navigation N=15 from scratch, 15 minutes (50 validation episodes every 100k steps, and at the end)",
    "design_n15_warm": "navigation N=15 warm-started from the current design's N=6 models (models/wip/current_n6), the "
    "package's second-stage config at N=15, 20 minutes (50 validation episodes every 50k steps, and at the end)",
    "design_n15_alone": "navigation N=15, each design change alone (and neither) for both methods, beside "
    "design_n15_warm's both: the same second-stage config and 20 minutes, warm-started from the N=6 model of the same "
    "observation design (the current design's for entity sets, the shipped first-design one for 4 slots); one cell "
    "at a time beside the Table I chain's run, and `sets_team_macd` also beside a CI run for most of its 20 minutes "
    "(hence its 207 env-steps/s): compare it at the same steps, not the same minutes",
    "precision_n15": "navigation N=15 from the shipped current-design N=15 models, the package's second-stage config at "
    "N=15 for 300k steps (its learning rate decaying from 3e-4 over them), alone, with `coverage_bonus` 0.5 (each agent "
    "0.5 a step while its landmark in the optimal matching is covered) and with `uncovered_penalty` 0.5 (each agent "
    "-0.5 a step while it is not): the shipped models stop 0.1-0.2 from their landmark far more often than the "
    'scripted controller (RESULTS "coverage_time"). The bonus cells were stopped after their 150k-step evaluation, '
    "success having fallen (MACD-RL's at 188k steps, TRANSFER's at 150k); 50 validation episodes every 50k steps",
}
#: how a probe's cells shared the machine (default: two cells side by side)
SHARING = {
    "design_n15_alone": "each cell beside one other training run",
    "precision_n15": "two cells side by side: macd with macd_cov, then with macd_pen; transfer with transfer_pen; "
    "transfer_cov beside `studies/coverage_time.py --score`",
}
THRESHOLD = {"design_n6_v1": 0.8, "design_n6": 0.95, "design_n3": 0.8, "design_n15": 0.5, "design_n15_warm": 0.5,
             "design_n15_alone": 0.5, "precision_n15": 0.95}  # fmt: skip


def describe(config: dict) -> str:
    policy, env = config.get("policy_kwargs", {}), config.get("env_kwargs", {})
    seen = "4 slots, flat" if env.get("k_landmarks") == 4 else "every entity in range, set encoder"
    credit = "agent values" if policy.get("critic", "agent") == "agent" else "team value"
    if config.get("algo_kwargs", {}).get("agent_objective") == "sum":
        credit += ", agents' objectives summed"
    if env.get("reward") == "matched":
        credit += ", each agent's own matched distance as reward"
    epochs = config.get("algo_kwargs", {}).get("n_epochs", 4)
    bonus, penalty = config.get("coverage_bonus"), config.get("uncovered_penalty")
    return (
        f"{config['method']}: {seen}; {credit}"
        + (f"; {epochs} epochs" if epochs != 4 else "")
        + (f"; coverage bonus {bonus} per covered agent" if bonus else "")
        + (f"; penalty {penalty} per uncovered agent" if penalty else "")
    )


def cell_rows(probe: str) -> list[dict]:
    rows = []
    for path in sorted((ROOT / "studies" / probe).glob("*.yaml")):
        record = RECORDS / probe / f"{path.stem}.evaluations.jsonl"
        if not record.is_file():
            continue
        config = yaml.safe_load(path.read_text())
        evals = read_jsonl(record)
        training = RECORDS / probe / f"{path.stem}.training.json"
        final = json.loads(training.read_text()) if training.is_file() else None
        if final and final.get("final_evaluation") and final["timesteps"] > evals[-1]["timesteps"]:
            # the run's final evaluation, when it ended between two scheduled ones (the time limit)
            point = {k: final["final_evaluation"][k] for k in ("success", "steps", "reward")}
            evals = [*evals, {**point, "timesteps": final["timesteps"], "wall_time_min": final["wall_time_min"]}]
        size = int(config["env_kwargs"]["n_agents"])  # a curriculum's threshold counts at the final team size only
        hit = next((e for e in evals if e["success"] >= THRESHOLD[probe] and e.get("team_size", size) == size), None)
        best = max(evals, key=lambda e: (e["success"], -e["steps"]))
        last = evals[-1]
        rows.append(
            {
                "cell": path.stem,
                "what": describe(config),
                "evals": evals,
                "to_threshold": (hit["wall_time_min"], hit["timesteps"]) if hit else None,
                "best": best,
                "rate": evals[-1]["timesteps"] / (60 * evals[-1]["wall_time_min"]),
                "last": last,
                "machine": final["machine"] if final and "machine" in final else "machine not recorded",
            }
        )
    return rows


def plot(probe: str, rows: list[dict]) -> pathlib.Path:
    out = RECORDS / f"{probe}.png"
    rect = (0, 0.04 + 0.025 * ((len(rows) + 1) // 2), 1, 1)  # room for the figure legend below
    with saved_figure(out, 2, 2, rect=rect, figsize=(14, 7.5), sharey="row", sharex="col") as (fig, axes):
        for row in rows:
            steps = [e["timesteps"] for e in row["evals"]]
            minutes = [e["wall_time_min"] for e in row["evals"]]
            success = [e["success"] for e in row["evals"]]
            reward = [e["reward"] for e in row["evals"]]
            line = axes[0, 0].plot(steps, success, marker=".", label=f"{row['cell']} ({row['what']})")[0]
            axes[0, 1].plot(minutes, success, marker=".", color=line.get_color())
            axes[1, 0].plot(steps, reward, marker=".", color=line.get_color())
            axes[1, 1].plot(minutes, reward, marker=".", color=line.get_color())
        for ax in axes[1]:
            ax.set_xlabel("env-steps" if ax is axes[1, 0] else "minutes (wall-clock, one thread)")
        lowest = min(e["reward"] for row in rows for e in row["evals"])
        if lowest < -1.0:  # an early outlier would flatten every curve: cut the axis and say so
            axes[1, 0].set_ylim(bottom=-1.0)
            axes[1, 0].text(0.98, 0.04, f"axis cut at -1.0 (lowest point {lowest:.2f})",
                            transform=axes[1, 0].transAxes, ha="right", fontsize=7)  # fmt: skip
        axes[0, 0].set_ylabel("validation success")
        axes[1, 0].set_ylabel("validation reward per step")
        handles, labels = axes[0, 0].get_legend_handles_labels()
        fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=2, frameon=False)
        fig.suptitle(textwrap.fill(f"{probe}: {PROBES[probe]}", 230), fontsize=8)
    return out


def section(probe: str, rows: list[dict]) -> list[str]:
    threshold = int(100 * THRESHOLD[probe])
    machines = "; ".join(sorted({r["machine"] for r in rows}))
    lines = [
        f"**{probe}**: {PROBES[probe]}; seed 0; {SHARING.get(probe, 'two cells side by side')} ({machines}). "
        f"Curves: `studies/records/{probe}.png`.",
        "",
        f"| cell | what | minutes to {threshold}% | steps to {threshold}% | best success / steps | last reward "
        "| best reward | env-steps/s | ran |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        hit = f"{r['to_threshold'][0]:.1f} | {r['to_threshold'][1]:,}" if r["to_threshold"] else "- | -"
        best = f"{100 * r['best']['success']:.0f}% / {r['best']['steps']:.1f} at {r['best']['wall_time_min']:.1f} min"
        top = max(r["evals"], key=lambda e: e["reward"])
        rewards = f"{r['evals'][-1]['reward']:.3f} | {top['reward']:.3f} at {top['wall_time_min']:.1f} min"
        ran = f"{r['evals'][-1]['timesteps']:,} steps, {r['evals'][-1]['wall_time_min']:.1f} min"
        lines.append(f"| {r['cell']} | {r['what']} | {hit} | {best} | {rewards} | {r['rate']:,.0f} | {ran} |")
    lines += ["", "Reward: the validation episodes' mean per-step reward (minus the mean matched agent-landmark distance)."]
    lines += [""] + side_by_side(rows) + choice_lines(probe)
    return lines


def choice_lines(probe: str) -> list[str]:
    """The cells scored by the checkpoint rule (``--score``): the chosen candidate and every candidate's scores."""
    records = sorted((RECORDS / probe).glob("*.choice.json"))
    if not records:
        return []
    lines = ["", "The checkpoint rule on the cells' candidates (`--score`):", ""]
    lines += [
        "| cell | validation episodes | chosen: success / steps | every candidate: steps (success) |",
        "|---|---|---|---|",
    ]
    for path in records:
        record = json.loads(path.read_text())
        chosen = record["chosen"]
        each = ", ".join(
            f"{c['timesteps']:,}: {c['steps']:.2f} ({100 * c['success']:.1f}%)"
            for c in sorted(record["scores"], key=lambda c: c["timesteps"])
        )
        lines.append(
            f"| {path.name.removesuffix('.choice.json')} | {record['episodes']} | {100 * chosen['success']:.1f}% / "
            f"{chosen['steps']:.2f} ({chosen['file']}) | {each} |"
        )
    return lines


def score(cells: list[str], parser) -> None:
    """The checkpoint rule over each ``probe/cell``'s run folder; its scores kept in the probe's records."""
    from sb3_macd.training import choose_model

    for name in cells:
        probe, _, cell = name.partition("/")
        run = ROOT / "runs" / probe / cell
        if probe not in PROBES or not (run / "training.json").is_file():
            parser.error(f"--score: {name} is not a probe's trained cell (expected <probe>/<cell> with runs/{name}/)")
    for name in cells:
        probe, _, cell = name.partition("/")
        chosen, scores = choose_model(ROOT / "runs" / probe / cell, EPISODES)
        (RECORDS / probe).mkdir(parents=True, exist_ok=True)
        record = {"episodes": EPISODES, "chosen": chosen, "scores": scores}
        (RECORDS / probe / f"{cell}.choice.json").write_text(json.dumps(record, indent=1) + "\n")
        print(name, chosen, flush=True)


def side_by_side(rows: list[dict]) -> list[str]:
    """Each cell at the same env-steps (the largest evaluation every cell has) and at the same minutes (its last
    evaluation within the shortest cell's time, 2% slack): validation success and reward."""
    common = set.intersection(*({e["timesteps"] for e in r["evals"]} for r in rows))
    steps = max(common) if common else min(max(e["timesteps"] for e in r["evals"]) for r in rows)
    minutes = min(r["evals"][-1]["wall_time_min"] for r in rows) * 1.02  # time limits end within a few seconds
    out = [f"At the same env-steps ({steps:,}) and the same minutes ({minutes:.1f}), success / steps / reward:", ""]
    out += ["| cell | at the same steps | at the same minutes |", "|---|---|---|"]
    for r in rows:
        at_steps = [e for e in r["evals"] if e["timesteps"] <= steps]
        at_minutes = [e for e in r["evals"] if e["wall_time_min"] <= minutes]
        cells = [
            f"{100 * e['success']:.0f}% / {e['steps']:.1f} / {e['reward']:.3f} ({e['timesteps']:,} steps, "
            f"{e['wall_time_min']:.1f} min)"
            if (e := max(found, key=lambda x: x["timesteps"], default=None))
            else "no evaluation yet"
            for found in (at_steps, at_minutes)
        ]
        out.append(f"| {r['cell']} | {cells[0]} | {cells[1]} |")
    return out


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--collect", action="store_true", help="copy runs/<probe>/<cell>/evaluations.jsonl to the records")
    parser.add_argument("--score", nargs="+", metavar="PROBE/CELL", help="run the checkpoint rule over these cells")
    args = parser.parse_args()
    if args.score:
        score(args.score, parser)
    lines = [
        "## What held navigation back at N >= 15: the current design's changes, probed (`studies/design_probe.py`)",
        "",
        "The current design changes two things against the first: every entity within detection range is observed",
        "(32 slots per kind, read by a set encoder that also reads the nearest 4 of each kind in detail) instead of",
        "the nearest 4 agents and 4 landmarks, and each agent gets its own value, GAE and ratio instead of one",
        "pooled team value and the joint ratio. Each probe trains one cell per combination, from scratch or",
        "warm-started as it says.",
        "",
    ]
    for probe in PROBES:
        if args.collect:
            for run in sorted((ROOT / "runs" / probe).glob("*/evaluations.jsonl")):  # design_n6_v1: kept already
                (RECORDS / probe).mkdir(parents=True, exist_ok=True)
                shutil.copy(run, RECORDS / probe / f"{run.parent.name}.evaluations.jsonl")
                if RunDir(run.parent).training_file.is_file():
                    shutil.copy(RunDir(run.parent).training_file, RECORDS / probe / f"{run.parent.name}.training.json")
        rows = cell_rows(probe)
        if not rows:
            continue
        if not args.check:
            plot(probe, rows)
        lines += section(probe, rows) + [""]
    if args.check:
        check_section("design_probe", "\n".join(lines))
        return
    print("\n".join(lines))
    if not args.no_write:
        update_section("design_probe", "\n".join(lines))


if __name__ == "__main__":
    main()
