"""Where the current design's Table I and Table II chains stand: their cells' validation curves, from their records.

    python studies/chain_progress.py [--no-write | --check]
    python studies/chain_progress.py --score-start     # (re)score the N=6 start against the first design's N=6 models
    python studies/chain_progress.py --score-references  # (re)run the scripted controllers the steps figure shows

Reads ``models/wip/<sweep>/<cell>/evaluations.jsonl`` (50 validation episodes at every evaluation, written by
``train.py --sweep studies/sweeps/<sweep>.yaml``; models/wip/README.md), or once a chain has ended and its folder
there was removed, its records kept for good in ``benchmarks/paper/table<1|2>/current/<cell>/``, for
``table1_current`` and ``table2_current``, and writes a section of benchmarks/RESULTS.md and
``studies/records/<sweep>.png`` (validation success and steps against env-steps and against minutes) for each. A
chain cut by the end of a session is a curve, not a result: no model is chosen until a cell ends.

The chain's N=6 start (``models/wip/current_n6``) is scored beside the shipped first-design N=6 models on the same
300 validation episodes (``--score-start`` writes ``studies/records/table1_current_start.json``; the section reads it),
which decides whether the current design's N=6 models may replace the shipped ones.

Table I's steps target gets its own figure, ``studies/records/table1_current_steps.png``: each cell's validation
steps against env-steps, one panel per team size, beside the paper's MACD-RL row and two scripted controllers on
100 validation episodes (``--score-references`` writes ``studies/records/table1_current_references.json``): full
information (``benchmarks/paper/oracle.py``) and the decentralised controller that sees every entity in range and
does not communicate (``studies/slot_controller.py``, its horizon and exploring rule chosen on those episodes).
"""

from __future__ import annotations

import filecmp
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from results_md import benchmark_parser, publish, saved_figure  # noqa: E402

from sb3_macd.runs import RunDir, read_jsonl  # noqa: E402
from sb3_macd.seeds import VALIDATION_SEED  # noqa: E402
from sb3_macd.serialization import model_design  # noqa: E402
from sb3_macd.sweeps import how_measured, paper_tables, read_yaml, recorded_entries  # noqa: E402
from sb3_macd.training import evaluate_saved_model, recorded_choice  # noqa: E402

ARCHIVE = ROOT / "benchmarks" / "paper" / "table1" / "first_design"  # tools/pick.py --archive


def first_design_model(name: str) -> pathlib.Path:
    """The first design's model ``name``: archived once a current-design model replaced it, else the shipped one."""
    archived = ARCHIVE / f"{name}.zip"
    return archived if archived.is_file() else ROOT / "models" / f"{name}.zip"


WIP = ROOT / "models" / "wip" / "table1_current"
WIP_TABLE2 = ROOT / "models" / "wip" / "table2_current"
#: where each chain's cells' records stay once it ended and its models shipped (tools/keep_wip.py --records-only)
RECORDS_TABLE1 = ROOT / "benchmarks" / "paper" / "table1" / "current"
RECORDS_TABLE2 = ROOT / "benchmarks" / "paper" / "table2" / "current"


def chain_folder(wip: pathlib.Path, records: pathlib.Path) -> pathlib.Path:
    """A chain's run folders: in ``models/wip`` while it runs, its records alone once it has ended."""
    return wip if wip.is_dir() else records


CHAIN_TABLE1 = chain_folder(WIP, RECORDS_TABLE1)
SPEC_TABLE2 = ROOT / "studies" / "sweeps" / "table2_current.yaml"
#: Table II's first MACD-RL cell, run without a communication budget before the config held the kept fraction at 0.5
NOBUDGET = ROOT / "studies" / "records" / "table2_current_nobudget"
#: the chain's first MACD-RL N=15 cell, which held the kept fraction at 0.4 before the filter study chose no budget
TARGET40 = ROOT / "studies" / "records" / "table1_current_target40"
#: Table II's MACD-RL chain as far as it ran with one global gradient clip, which f's gradient held (RESULTS
#: "update_drift"), and Table I's nav29 restart with f clipped on its own, stopped at 200k steps by its rule
GLOBAL_CLIP_TABLE2 = ROOT / "studies" / "records" / "table2_current_global_clip"
GATE_CLIP_TABLE1 = ROOT / "studies" / "records" / "table1_current_gate_clip"
#: Table I's nav29 MACD-RL cell as first run, its kept fraction held at 0.5 by a plain multiplier that wound up,
#: stopped at 700k steps; the budget the cell trains with was then chosen on validation (studies/nav29_budget.py)
PLAIN_MULTIPLIER_TABLE1 = ROOT / "studies" / "records" / "table1_current_plain_multiplier"
START = ROOT / "studies" / "records" / "table1_current_start.json"
START_MODELS = {
    "current design, chain start": [
        ROOT / "models" / "wip" / "current_n6" / f"navigation_n6_{m}.zip" for m in ("macd", "transfer", "none")
    ],
    "first design": [first_design_model(f"navigation_n6_{m}") for m in ("macd", "transfer")],
}
START_EPISODES = 300
REFERENCES = ROOT / "studies" / "records" / "table1_current_references.json"
REFERENCE_EPISODES = 100
#: the papers' MACD-RL rows per cell name: Table I success / steps, Table II steps (every prey captured)
PAPER = {"nav6": "100% / 14.17", "nav15": "99% / 15.13", "nav20": "99% / 17.05", "nav29": "98% / 20.06",
         "pp3v1": "20.2", "pp5v2": "31.12", "pp7v2": "35.26", "pp7v4": "40.11"}  # fmt: skip


def plot(curves: dict[str, list[dict]], path: pathlib.Path, title: str, metric: str = "success") -> None:
    """Each cell's validation ``metric`` against env-steps (left) and minutes (right)."""
    with saved_figure(path, 1, 2, title=title, figsize=(10, 3.6), sharey=True) as (_, axes):
        for cell, evals in curves.items():
            values = [e[metric] for e in evals]
            line = axes[0].plot([e["timesteps"] for e in evals], values, marker=".", label=cell)[0]
            axes[1].plot([e["wall_time_min"] for e in evals], values, marker=".", color=line.get_color())
        axes[0].set_xlabel("env-steps at this team size")
        axes[1].set_xlabel("minutes (wall-clock, one thread, beside one other training run)")
        axes[0].set_ylabel(f"validation {metric}")
        axes[0].legend(fontsize=7, ncol=2)


METHOD_COLORS = {"macd": "tab:blue", "transfer": "tab:orange", "none": "tab:green"}


def plot_table2(curves: dict[str, list[dict]], path: pathlib.Path, title: str) -> None:
    """Validation steps against env-steps, a panel per team: a colour per method, a line per seed; superseded
    cells dashed and faint."""
    teams = sorted({cell_team(label) for label in curves}, key=lambda t: int(t[2:].split("v")[0]) * 10 + int(t[-1]))
    grid = dict(figsize=(3.2 * len(teams), 3.8), sharey=True, squeeze=False)
    from matplotlib.ticker import FuncFormatter

    with saved_figure(path, 1, len(teams), title=title, rect=(0, 0.1, 1, 1), **grid) as (fig, axes):
        for ax, team in zip(axes[0], teams):
            for label, evals in curves.items():
                if not label.startswith(f"{team}_"):
                    continue
                method = cell_method(label)
                superseded = "superseded" in label
                ax.plot([e["timesteps"] for e in evals], [e["steps"] for e in evals], color=METHOD_COLORS.get(method),
                        linestyle="--" if superseded else "-", alpha=0.35 if superseded else 0.9, marker=".")  # fmt: skip
            ax.set_title(f"{team[2:]} (paper MACD-RL: {PAPER.get(team, '-')})", fontsize=9)
            ax.set_xlabel("env-steps at this team size")
            ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:.0f}k"))
        axes[0][0].set_ylabel("validation steps to capture")

        from matplotlib.lines import Line2D

        handles = [Line2D([], [], color=c, label=m) for m, c in METHOD_COLORS.items()]
        handles.append(Line2D([], [], color="grey", linestyle="--", alpha=0.5, label="superseded cell"))
        fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)


def cell_team(cell: str) -> str:
    """A sweep cell's team, from its name ``<team>_<method>_s<seed>``: ``"pp5v2_macd_s0"`` -> ``"pp5v2"``."""
    return cell.split("_")[0]


def cell_method(cell: str) -> str:
    """A sweep cell's method, from its name ``<team>_<method>_s<seed>``: ``"pp5v2_macd_s0"`` -> ``"macd"``."""
    return cell.split("_")[1]


def team_size(cell: str) -> int:
    """``"nav15_macd_s0 (...)"`` -> 15."""
    return int(cell_team(cell).removeprefix("nav"))


def score_references() -> None:
    """Run the scripted controllers at every Table I team size on the same validation episodes; write REFERENCES."""
    sys.path.insert(0, str(ROOT / "benchmarks" / "paper"))
    sys.path.insert(0, str(ROOT / "studies"))
    import oracle
    import slot_controller

    teams = {}
    for n in slot_controller.TEAMS:
        horizon = oracle.choose_horizon(n, REFERENCE_EPISODES)
        full = oracle.run(n, REFERENCE_EPISODES, VALIDATION_SEED, horizon)
        h, explore = slot_controller.choose(n, REFERENCE_EPISODES)
        scripted = slot_controller.run(n, REFERENCE_EPISODES, VALIDATION_SEED, None, h, explore)
        teams[str(n)] = {
            f"full information (horizon {horizon})": {"success": float(full["success"]), "steps": full["steps"]},
            f"decentralised, every entity in range (horizon {h}, {explore})": {
                "success": float(scripted["success"]), "steps": scripted["steps"]},
        }  # fmt: skip
        print(n, teams[str(n)], flush=True)
    record = {"episodes": REFERENCE_EPISODES, "seed": VALIDATION_SEED, "teams": teams}
    REFERENCES.write_text(json.dumps(record, indent=1) + "\n")


def plot_steps(curves: dict[str, list[dict]], path: pathlib.Path) -> None:
    """Validation steps against env-steps, a panel per team size, with the paper's row and REFERENCES' controllers."""
    references = json.loads(REFERENCES.read_text())["teams"] if REFERENCES.is_file() else {}
    teams = sorted({team_size(cell) for cell in curves})
    title = "table1_current: steps against training, beside the paper's row and scripted controllers"
    grid = dict(figsize=(3.3 * len(teams), 4.6), sharey=True, squeeze=False)
    with saved_figure(path, 1, len(teams), title=title, **grid) as (_, axes):
        for ax, n in zip(axes[0], teams):
            for cell, evals in curves.items():
                if team_size(cell) == n:  # one colour per method in every panel; a superseded cell its own
                    superseded = "superseded" in cell
                    color = "tab:red" if superseded else METHOD_COLORS[cell_method(cell)]
                    steps = [e["steps"] for e in evals]
                    ax.plot([e["timesteps"] / 1e6 for e in evals], steps, marker=".", color=color, label=cell)
            paper = float(PAPER[f"nav{n}"].split("/")[1])
            ax.axhline(paper, color="black", linestyle="--", linewidth=1, label=f"paper MACD-RL ({paper})")
            for (name, score), style in zip(references.get(str(n), {}).items(), (":", "-.")):
                label = f"{name}: {score['steps']:.1f}"
                ax.axhline(score["steps"], color="grey", linestyle=style, linewidth=1, label=label)
            ax.set_title(f"N = {n}", fontsize=9)
            ax.set_xlabel("millions of env-steps at this team size", fontsize=8)
            ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.18))
        axes[0][0].set_ylabel("validation steps (a failure counts 50)", fontsize=8)


def reference_lines() -> list[str]:
    """REFERENCES as a table: the steps figure's scripted controllers per team size."""
    if not REFERENCES.is_file():
        return []
    record = json.loads(REFERENCES.read_text())
    lines = [
        "",
        f"The steps figure's references, {record['episodes']} validation episodes (seeds {record['seed']:,} + k; "
        "`--score-references`), success % / steps:",
        "",
        "| N | controller | success / steps | paper MACD-RL |",
        "|---|---|---|---|",
    ]
    for n, controllers in record["teams"].items():
        for name, score in controllers.items():
            lines.append(f"| {n} | {name} | {score['success']:.0f}% / {score['steps']:.2f} | {PAPER[f'nav{n}']} |")
    return lines


def progress_lines(curves: dict[str, list[dict]]) -> list[str]:
    """One row per cell: how far it ran, its last and best validation evaluation, and the paper's MACD-RL row."""
    lines = [
        "| cell | steps so far | minutes | last success / steps | best success / steps (at steps) | paper MACD-RL |",
        "|---|---|---|---|---|---|",
    ]
    for cell, evals in curves.items():
        last, best = evals[-1], max(evals, key=lambda e: (e["success"], -e["steps"]))
        lines.append(
            f"| {cell} | {last['timesteps']:,} | {last['wall_time_min']:.0f} | {last['success']:.0%} / {last['steps']:.1f} "
            f"| {best['success']:.0%} / {best['steps']:.1f} ({best['timesteps']:,}) | {PAPER.get(cell.split('_')[0], '-')} |"
        )
    return lines


def cell_folders(wip: pathlib.Path, *superseded: tuple[pathlib.Path, str]) -> dict[str, pathlib.Path]:
    """Each cell's record folder by its label: the chain's own (``wip``), and its superseded cells' (each
    ``(folder, why)``: kept in ``folder``, labelled with ``why``)."""
    folders = {path.name: path for path in sorted(wip.glob("*")) if (path / "evaluations.jsonl").is_file()}
    for folder, why in superseded:
        for path in sorted(folder.glob("*")):
            folders[f"{path.name} ({why}, superseded)"] = path
    return folders


def is_shipped(run: RunDir, chosen: dict, shipped: pathlib.Path) -> bool:
    """Whether ``shipped`` is the cell's chosen model: the same zip, or (its records alone, the models gone) the same
    choice in the shipped model's ``.best.json`` (``tools/pick.py`` reuses the sweep's choice)."""
    if not shipped.is_file():
        return False
    if run.chosen_model_file.is_file():
        return filecmp.cmp(run.chosen_model_file, shipped, shallow=False)
    best = shipped.with_suffix(".best.json")
    return best.is_file() and json.loads(best.read_text()).get("chosen") == chosen


def chosen_lines(folders: dict[str, pathlib.Path]) -> list[str]:
    """The ended cells' chosen models (``sweep_cell.json``: the checkpoint rule on validation episodes), beside
    the first design's model of the same team and method scored by the same rule on the same episodes (its
    ``.best.json``, written by ``tools/pick.py``: shipped, or archived once replaced), and whether the shipped zip
    is the chosen one."""
    rows = []
    for label, folder in folders.items():
        path = folder / "sweep_cell.json"
        if not path.is_file():
            continue
        record = json.loads(path.read_text())
        cell, chosen = record["cell"], record["chosen"]
        name = f"{cell['env']}_n{cell['team']}_{cell['method']}"
        shipped = ROOT / "models" / f"{name}.zip"
        first = first_design_model(name)
        is_first = first.is_file() and model_design(first) == "first"
        old = recorded_choice(first.with_suffix(".best.json"), record["pick_episodes"]) if is_first else None
        before = "-" if old is None else f"{old['success']:.1%} / {old['steps']:.2f}"
        status = "yes" if is_shipped(RunDir(folder), chosen, shipped) else "no"
        rows.append(
            f"| {label} | {record['pick_episodes']} | {chosen['file']} ({chosen['timesteps']:,} steps) | "
            f"{chosen['success']:.1%} / {chosen['steps']:.2f} | {chosen.get('kept_fraction', '-')} | {before} | {status} |"
        )
    if not rows:
        return []
    return [
        "",
        f"Ended cells: the model the checkpoint rule chose (validation seeds {VALIDATION_SEED:,} + k), the first "
        "design's model of the same team and method on the same episodes (shipped, or kept in "
        "`benchmarks/paper/table1/first_design/` once replaced), and whether the chosen model is the one shipped now.",
        "",
        "| cell | validation episodes | chosen | success / steps | kept fraction | first design | shipped |",
        "|---|---|---|---|---|---|---|",
        *rows,
    ]


def score_start() -> None:
    """Score the chain's N=6 start and the first design's N=6 models on the same validation episodes; write START."""
    rows = []
    for design, paths in START_MODELS.items():
        for path in paths:
            summary = evaluate_saved_model(path, START_EPISODES, VALIDATION_SEED)[0].summary()
            keep = ("success_mean", "steps_mean", "reward_mean", "kept_fraction")
            rows.append({"design": design, "model": str(path.relative_to(ROOT)), **{k: round(summary[k], 4) for k in keep}})
            print(rows[-1])
    START.write_text(json.dumps({"episodes": START_EPISODES, "seed": VALIDATION_SEED, "rows": rows}, indent=1) + "\n")


def start_lines() -> list[str]:
    """The N=6 start beside the first design's N=6 models, from START."""
    if not START.is_file():
        return []
    record = json.loads(START.read_text())
    lines = [
        "",
        f"The chain's N=6 start beside the first design's N=6 models, {record['episodes']} validation episodes (seeds "
        f"{record['seed']:,} + k, deterministic; `--score-start`, `studies/records/{START.name}`). A model of the current "
        "design replaces a shipped one only when validation says it is better.",
        "",
        "| design | model | success % | steps | reward | kept fraction |",
        "|---|---|---|---|---|---|",
    ]
    for r in record["rows"]:
        lines.append(
            f"| {r['design']} | `{r['model']}` | {r['success_mean']:.1f} | {r['steps_mean']:.2f} | {r['reward_mean']:.3f} "
            f"| {r['kept_fraction']:.2f} |"
        )
    return lines


def table1_lines(write_plot: bool) -> list[str]:
    folders = cell_folders(
        CHAIN_TABLE1,
        (TARGET40, "kept held at 0.4"),
        (GATE_CLIP_TABLE1, "f clipped on its own, stopped by its rule"),
        (PLAIN_MULTIPLIER_TABLE1, "kept held at 0.5 by a plain multiplier"),
    )
    curves = {label: read_jsonl(folder / "evaluations.jsonl") for label, folder in folders.items()}
    lines = [
        "## The current design's Table I chain, as far as it ran (`studies/chain_progress.py`)",
        "",
        "`studies/sweeps/table1_current.yaml`: N=15 (and the N=6 row, 1M steps) warm-started from "
        "`models/wip/current_n6` with "
        "`navigation_<method>_finetune.yaml` (the same config, budget and checkpoint rule for both methods; MACD-RL's "
        "filter without a budget up to N=20, as the filter study on validation episodes chose, and held at a kept "
        'fraction of 0.5 at N=29, set before that cell ran, since without one it opened up ("filter_drift"), by a PI '
        'multiplier that validation chose over no budget after the plain one wound up ("nav29_budget"); the '
        "first MACD-RL cell, which "
        "held the kept fraction at 0.4 before that choice, is labelled superseded), one thread per cell, each beside "
        "one other training run (the other cell, a probe or another sweep). 50 validation episodes every 100k "
        f"steps; the records are the committed `{CHAIN_TABLE1.relative_to(ROOT)}/<cell>/evaluations.jsonl`. "
        "Curves: `studies/records/table1_current.png`. A cell that has ended has a model chosen by the checkpoint "
        "rule (second table); a pair of one team size is shipped when validation prefers it to the first design's. "
        "Validation steps against env-steps, one panel per team size, beside the paper's row and the scripted "
        f"controllers on {REFERENCE_EPISODES} validation episodes (`--score-references`): "
        "`studies/records/table1_current_steps.png`.",
        "",
        *progress_lines(curves),
        *chosen_lines(folders),
        *start_lines(),
        *reference_lines(),
    ]
    if write_plot:
        title = "table1_current: the current design's chain, warm-started from N=6"
        plot(curves, ROOT / "studies" / "records" / "table1_current.png", title)
        plot_steps(curves, ROOT / "studies" / "records" / "table1_current_steps.png")
    return lines


def evaluation_lines(wip: pathlib.Path, spec_path: pathlib.Path, superseded: pathlib.Path | None = None) -> list[str]:
    """The paper's table of the teams whose cells have all ended, for every method and seed of the spec, each
    chosen model on the evaluation seeds (``sweep_eval.json``, written by ``evaluate.py --sweep`` and kept by
    tools/keep_wip.py); teams still running are left out, so no row mixes ended and missing seeds. With
    ``superseded``: the table as it stood with the superseded cells kept there in place of the chain's own, for the
    teams that chain reached."""
    spec = read_yaml(spec_path, "sweep spec")
    folders = sorted(wip.glob("*"))
    if superseded is not None:
        replaced = {path.name for path in superseded.glob("*")}
        teams = {cell_team(name) for name in replaced}  # only the teams the superseded chain reached
        kept = [f for f in folders if f.name not in replaced and cell_team(f.name) in teams]
        folders = kept + sorted(superseded.glob("*"))
    entries, measured = recorded_entries(folders, spec["methods"], spec["seeds"])
    if not entries:
        return []
    paper = {team[2:]: steps for team, steps in PAPER.items() if team.startswith("pp")}
    _, text = paper_tables(entries, "markdown", titles=False, columns={"paper MACD-RL steps": paper})
    episodes, seed = measured
    where = f"the episodes are kept in `{shown(wip)}/<cell>/sweep_eval.json`"
    if superseded is None:
        intro = "Teams whose cells have all ended, every method and seed, on the evaluation seeds"
    else:
        intro = (f"Superseded: the same table with the MACD-RL cells of `{shown(superseded)}/` (one global gradient "
                 "clip, RESULTS \"update_drift\"), as it stood before that chain was trained again")  # fmt: skip
        where += f" and `{shown(superseded)}/<cell>/sweep_eval.json`"
    return [
        "",
        f"{intro} (`python evaluate.py --sweep runs/sweeps/{spec_path.stem}`; {where}): "
        + how_measured(entries, episodes, seed),
        "",
        *text.splitlines(),
    ]


def shown(path: pathlib.Path) -> str:
    return str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path)


def table2_lines(records: pathlib.Path, write_plot: bool) -> list[str]:
    folders = cell_folders(records, (NOBUDGET, "no budget"), (GLOBAL_CLIP_TABLE2, "one global gradient clip"))
    curves = {label: read_jsonl(folder / "evaluations.jsonl") for label, folder in folders.items()}
    ended = {label: json.loads((f / "sweep_cell.json").read_text()) for label, f in folders.items()
             if (f / "sweep_cell.json").is_file()}  # fmt: skip
    lines = [
        "## The current design's Table II chains, as far as they ran (`studies/chain_progress.py`)",
        "",
        "`studies/sweeps/table2_current.yaml`: predator-prey against the evading prey (chosen on validation "
        'episodes, "prey_choice"), MACD-RL, TRANSFER and no communication, three training seeds each, one chain '
        "per method and seed (3v1 from scratch, then each team from the one before), `predator_prey_<method>.yaml` "
        "and 600k steps a cell for every method, one thread, beside one other training run. 50 validation episodes "
        f"every 100k steps; the records are the committed `{shown(records)}/<cell>/evaluations.jsonl`; "
        "curves (steps to capture): `studies/records/table2_current.png`. The tables come when a team's cells have "
        "all ended (`python evaluate.py --sweep runs/sweeps/table2_current`). MACD-RL holds the kept fraction at "
        "0.5; its first 3v1 cell, run without a budget (kept every edge), is labelled superseded "
        "(`studies/records/table2_current_nobudget/`). Its cells run with f's gradient clipped on its own and the "
        'cognitions replayed (`predator_prey_macd.yaml`, RESULTS "update_drift"), trained again from 3v1; its first '
        "chain, with one global clip, is labelled superseded (`studies/records/table2_current_global_clip/`). The "
        "other methods' cells stand: without f their updates are the same with or without those settings.",
        "",
        *progress_lines(curves),
    ]
    if ended:
        lines += [
            "",
            f"Ended cells: the model the checkpoint rule chose on {next(iter(ended.values()))['pick_episodes']} "
            f"validation episodes (seeds {VALIDATION_SEED:,} + k).",
            "",
            "| cell | chosen | success / steps | kept fraction |",
            "|---|---|---|---|",
        ]
        for label, record in ended.items():
            chosen = record["chosen"]
            lines.append(
                f"| {label} | {chosen['file']} ({chosen['timesteps']:,} steps) "
                f"| {chosen['success']:.1%} / {chosen['steps']:.2f} | {chosen.get('kept_fraction', '-')} |"
            )
    lines += evaluation_lines(records, SPEC_TABLE2)
    lines += evaluation_lines(records, SPEC_TABLE2, superseded=GLOBAL_CLIP_TABLE2)
    if write_plot and curves:
        title = "table2_current: predator-prey against the evading prey, one chain per method and seed (lines: seeds)"
        plot_table2(curves, ROOT / "studies" / "records" / "table2_current.png", title)
    return lines


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--score-start", action="store_true", help="(re)score the N=6 start, then write the section")
    parser.add_argument("--score-references", action="store_true", help="(re)run the steps figure's scripted controllers")
    args = parser.parse_args()
    if args.score_start:
        score_start()
    if args.score_references:
        score_references()
    write_plot = not args.check and not args.no_write
    publish("table1_current", table1_lines(write_plot), write=not args.no_write, check=args.check)
    table2 = chain_folder(WIP_TABLE2, RECORDS_TABLE2)
    if table2.is_dir():
        publish("table2_current", table2_lines(table2, write_plot), write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
