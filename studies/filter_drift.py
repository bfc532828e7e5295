"""Does the filter stay selective over a long run? The kept fraction of in-range edges against training steps.

    python studies/filter_drift.py --record [RUN ...]   # read the runs' TensorBoard logs, write the record
    python studies/filter_drift.py [--no-write | --check]   # the section and figure, from the record alone
    python studies/filter_drift.py --supersede CELL WHY FOLDER   # keep a cell's row, labelled, before it trains anew

The filter study chose MACD-RL's filter after 200k steps at navigation N=15 by a rule that admits only settings
keeping at most half of the in-range edges (RESULTS "The filter's trade-off on validation episodes"). This asks
whether that holds at the chains' full budgets. Per run, ``comm/kept_edge_fraction`` (the sampled edges of each
rollout, as MACDPPO logs it) every 100k steps, and the kept fraction of the model the checkpoint rule chose on
300 validation episodes, acting deterministically (the run's ``sweep_cell.json``). ``--record`` defaults to the
MACD-RL cells of ``runs/sweeps/table1_current`` and ``runs/sweeps/table2_current``; it merges what it reads into
``studies/records/filter_drift.json`` (a run it does not read keeps its row), from which the section and
``studies/records/filter_drift.png`` come.
"""

from __future__ import annotations

import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from results_md import benchmark_parser, publish, saved_figure  # noqa: E402

RECORD = ROOT / "studies" / "records" / "filter_drift.json"
FIGURE = ROOT / "studies" / "records" / "filter_drift.png"
DEFAULT_RUNS = [ROOT / "runs" / "sweeps" / sweep for sweep in ("table1_current", "table2_current")]
TAG = "comm/kept_edge_fraction"
EVERY = 100_000


def read_run(run: pathlib.Path) -> dict:
    """One run's kept fraction in training, every ``EVERY`` steps (the last logged value up to each), its budget
    and its chosen model's kept fraction on validation episodes (None until the cell has ended)."""
    import yaml
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    points: dict[int, float] = {}
    for events in sorted((run / "tb").glob("*/events.out.tfevents*")):  # every segment of the run, in order
        accumulator = EventAccumulator(str(events), size_guidance={"scalars": 0})
        accumulator.Reload()
        if TAG in accumulator.Tags()["scalars"]:
            points.update({int(e.step): float(e.value) for e in accumulator.Scalars(TAG)})
    steps = sorted(points)
    curve = []
    for mark in range(EVERY, (steps[-1] if steps else 0) + 1, EVERY):
        last = max((s for s in steps if s <= mark), default=None)
        if last is not None:
            curve.append([mark, round(points[last], 4)])
    config = yaml.safe_load((run / "config.yaml").read_text())
    run_file = run / "run.json"
    cell = run / "sweep_cell.json"
    chosen = json.loads(cell.read_text())["chosen"] if cell.is_file() else None
    return {
        "run": str(run.relative_to(ROOT)) if run.is_relative_to(ROOT) else str(run),
        "run_id": json.loads(run_file.read_text())["run_id"] if run_file.is_file() else None,
        "env": config["env"],
        "env_kwargs": config.get("env_kwargs", {}),
        "target_kept_fraction": config.get("algo_kwargs", {}).get("target_kept_fraction"),
        "lagrange_kp": float(config.get("algo_kwargs", {}).get("lagrange_kp", 0.0)),
        "curve": curve,
        "chosen_kept_fraction": None if chosen is None else chosen.get("kept_fraction"),
        "chosen_timesteps": None if chosen is None else chosen["timesteps"],
    }


def merge(recorded: dict | None, read: dict) -> dict:
    """A run read again joins its recorded row: the curve keeps the recorded points the logs no longer hold (a
    run restored from ``models/wip`` has the TensorBoard logs of its later segments only), and the points read now
    win where both have one. Another run in the same folder (trained again: another ``run_id``, or other settings)
    replaces its row instead."""
    keys = ("env", "env_kwargs", "target_kept_fraction")
    same = recorded is not None and recorded.get("run_id", read.get("run_id")) == read.get("run_id")
    same = same and all(recorded[k] == read[k] for k in keys)
    if not same:
        return read
    curve = {int(step): value for step, value in recorded["curve"]}
    curve.update({int(step): value for step, value in read["curve"]})
    return {**read, "curve": [[step, curve[step]] for step in sorted(curve)]}


def record(runs: list[pathlib.Path]) -> None:
    """Read the runs' logs into the record. Runs already recorded and not read now keep their rows."""
    missing = [str(run) for run in runs if not run.is_dir()]
    if missing:
        raise SystemExit(f"expected run or sweep folders, found no folder {', '.join(missing)}")
    folders = []
    for run in runs:
        if (run / "tb").is_dir():
            folders.append(run)
        else:  # a sweep folder: its MACD-RL cells
            folders += sorted(p for p in run.glob("*_macd_s*") if (p / "tb").is_dir())
    if not folders:  # e.g. runs restored from models/wip on a new machine, before they log again
        print(f"no run with TensorBoard logs under {', '.join(map(str, runs))}: the record keeps its rows")
        return
    rows = json.loads(RECORD.read_text()) if RECORD.is_file() else {}
    for folder in folders:
        rows[folder.name] = merge(rows.get(folder.name), read_run(folder))
    RECORD.write_text(json.dumps(dict(sorted(rows.items(), key=lambda kv: kv[1]["run"])), indent=1) + "\n")
    print(f"wrote {RECORD} ({len(folders)} runs read, {len(rows)} in the record)")


def supersede(cell: str, why: str, folder: str) -> None:
    """Keep ``cell``'s row as ``"<cell> (<why>)"``, its records now in ``folder``: the cell's folder trains again
    (another run), and that run's row would replace it."""
    rows = json.loads(RECORD.read_text())
    if cell not in rows:
        raise SystemExit(f"--supersede: no row {cell!r} in {RECORD.name} (rows: {', '.join(rows)})")
    label = f"{cell} ({why})"
    if label in rows:
        raise SystemExit(f"--supersede: a row {label!r} exists already")
    rows[label] = {**rows.pop(cell), "run": folder}
    RECORD.write_text(json.dumps(rows, indent=1) + "\n")


def budget_text(row: dict) -> str:
    """ "none", "held at 0.5", or "held at 0.5 (PI, kp 30)" (rows recorded before ``lagrange_kp``: a plain multiplier)."""
    if row["target_kept_fraction"] is None:
        return "none"
    kp = row.get("lagrange_kp", 0.0)
    return f"held at {row['target_kept_fraction']}" + (f" (PI, kp {kp:g})" if kp > 0 else "")


def plot(rows: dict[str, dict]) -> None:
    """A panel per scenario; a chain's own cells solid, its superseded and stopped cells dashed and faint."""
    panels = {"navigation": "navigation (Table I)", "predator_prey": "predator-prey (Table II)"}
    with saved_figure(FIGURE, 1, 2, figsize=(12, 5.2), sharey=True) as (_, axes):
        for ax, (env, title) in zip(axes, panels.items()):
            colors = iter(plt_colors())
            for name, row in rows.items():
                if row["env"] != env:
                    continue
                own = "(" not in name
                ax.plot([c[0] / 1e6 for c in row["curve"]], [c[1] for c in row["curve"]], marker=".",
                        color=next(colors), linestyle="-" if own else "--", alpha=0.95 if own else 0.45,
                        label=f"{name} ({budget_text(row)})")  # fmt: skip
            ax.axhline(0.5, color="grey", linestyle=":", linewidth=0.8)
            ax.set(title=title, xlabel="env-steps of the cell (millions)", ylim=(0, 1.05))
            ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=1, frameon=False)
        axes[0].set_ylabel("kept fraction of in-range edges\n(sampled, in training)")


def plt_colors() -> list[str]:
    """Twenty distinct colours (matplotlib's tab20, dark shades first)."""
    import matplotlib

    cmap = matplotlib.colormaps["tab20"]
    return [cmap(i) for i in list(range(0, 20, 2)) + list(range(1, 20, 2))]


def lines(rows: dict[str, dict]) -> list[str]:
    out = [
        "## Does the filter stay selective over a long run? (`studies/filter_drift.py`)",
        "",
        "MACD-RL cells of the current design's chains: the kept fraction of in-range edges in training (the "
        "sampled edges of each rollout, `comm/kept_edge_fraction`) at 100k steps and every million steps after, "
        "and the kept fraction of the model the checkpoint rule chose on 300 validation episodes (seeds 500,000 + "
        "k, acting deterministically). Record: `studies/records/filter_drift.json` (from the runs' TensorBoard "
        "logs, `--record`, which merges a run's new points into its row and keeps the rows of runs it did not "
        "read); curves: `studies/records/filter_drift.png`. The dashed line is the filter study's "
        "condition, at most half of the in-range edges.",
        "",
        "| cell | budget | in training: at 100k | at 1M | at 2M | at 3M | at 4M | last (steps) | chosen model, validation |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, row in rows.items():
        at = dict((int(s), v) for s, v in row["curve"])
        cells = [f"{at[m]:.2f}" if m in at else "-" for m in (100_000, 1_000_000, 2_000_000, 3_000_000, 4_000_000)]
        last = f"{row['curve'][-1][1]:.2f} ({row['curve'][-1][0]:,})" if row["curve"] else "-"
        chosen = "-" if row["chosen_kept_fraction"] is None else f"{row['chosen_kept_fraction']:.2f}"
        out.append(f"| {name} | {budget_text(row)} | " + " | ".join(cells) + f" | {last} | {chosen} |")
    return out


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--record", nargs="*", type=pathlib.Path, help="runs or sweep folders to read (TensorBoard)")
    parser.add_argument("--supersede", nargs=3, metavar=("CELL", "WHY", "FOLDER"), help="relabel a cell's row")
    args = parser.parse_args()
    if args.supersede:
        supersede(*args.supersede)
    if args.record is not None:
        record(args.record or DEFAULT_RUNS)
    if not RECORD.is_file():
        parser.error(f"no record {RECORD.relative_to(ROOT)}: run with --record first")
    rows = json.loads(RECORD.read_text())
    if not args.check and not args.no_write:
        plot(rows)
    publish("filter_drift", lines(rows), write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
