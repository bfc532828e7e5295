"""Time to quality: wall-clock minutes until validation reaches a score, for today's recipe and the new one.

    python benchmarks/time_to_quality.py run t6 --recipe new          # 3 seeds x both methods, 2 runs side by side
    python benchmarks/time_to_quality.py run t15 --recipe new --max-minutes 48
    python benchmarks/time_to_quality.py record                       # copy the runs' records into the repo
    python benchmarks/time_to_quality.py [--no-write] [--check]       # the RESULTS section and the figures

Thresholds (validation episodes only: 50 every ``eval_freq`` steps, seeds 500,000 + k, deterministic):

- **T6**: navigation N=6 from scratch (each recipe's stage-1 config, curriculum included) to 95% success;
- **T15**: navigation N=15 from the shipped ``models/navigation_n6_<method>.zip`` to the scripted controller's
  score on the same 50 validation episodes (``studies/slot_controller.py``, every entity in range, its horizon and
  exploring rule chosen on 100 validation episodes): its success or more *and* its steps or fewer. Capped at 4 h;
  a run the cap ends reports its best point.

Recipes: ``today`` is the configs at the commit where the time-to-quality issue started
(``benchmarks/time_to_quality/today_navigation_<method>.yaml``; its T15 is read from the shipped chain's records,
``benchmarks/paper/table1/current/nav15_<method>_s0``, seed 0, where it never reached the threshold: it counts as
the cap); ``new`` is the candidate (``new_navigation_<method>.yaml``, and ``..._finetune.yaml`` at N=15), which
becomes the shipped configs only where validation says it is faster. Every run: one torch thread, two runs side
by side, as a chain runs; its minutes are the wall-clock that produced the model, evaluations included
(``evaluations.jsonl``).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import pathlib
import shutil
import statistics
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "studies"))
from results_md import machine, publish, saved_figure  # noqa: E402

RUNS = ROOT / "runs" / "time_to_quality"
RECORDS = ROOT / "benchmarks" / "records" / "time_to_quality"
FIGURES = ROOT / "benchmarks" / "records" / "time_to_quality"
METHODS = ("macd", "transfer")
LABEL = {"macd": "MACD-RL", "transfer": "TRANSFER"}
RECIPES = ("today", "new")
#: minutes after which a run counts as never reaching its threshold (a run the cap ended reports its best point)
CAPS = {"t6": 30.0, "t15": 240.0}
#: the shipped chain's N=15 cells: today's T15, one seed
TODAY_T15 = ROOT / "benchmarks" / "paper" / "table1" / "current" / "nav15_{method}_s0"
RECORD_FILES = ("evaluations.jsonl", "training.json", "config.yaml")


def config_path(threshold: str, recipe: str, method: str) -> pathlib.Path:
    """A recipe's config: ``benchmarks/time_to_quality/<recipe>_navigation_<method>[_finetune].yaml``."""
    if recipe == "today" and threshold == "t15":
        raise SystemExit("today's T15 is the shipped chain's record (benchmarks/paper/table1/current): not rerun")
    suffix = "" if threshold == "t6" else "_finetune"
    return ROOT / "benchmarks" / "time_to_quality" / f"{recipe}_navigation_{method}{suffix}.yaml"


def controller_threshold() -> dict[str, float]:
    """The scripted controller's success (%) and steps on the 50 validation episodes the runs evaluate on."""
    path = RECORDS / "t15_threshold.json"
    if path.is_file():
        return json.loads(path.read_text())
    from slot_controller import choose, run

    from sb3_macd.seeds import VALIDATION_SEED

    horizon, explore = choose(15)
    score = run(15, 50, VALIDATION_SEED, None, horizon, explore)
    record = {"success": float(score["success"]), "steps": float(score["steps"]), "horizon": horizon, "explore": explore}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=1) + "\n")
    return record


def train_command(threshold: str, recipe: str, method: str, seed: int, max_minutes: float) -> list[str]:
    """train.py's command for one run: a new run, the resume of an unfinished one, or [] for a finished one."""
    out = RUNS / threshold / recipe / f"{method}_s{seed}"
    if (out / "model.zip").is_file():
        return []
    common = [sys.executable, str(ROOT / "train.py"), "--threads", "1", "--no-progress", "--out", str(out)]
    checkpoints = sorted((out / "checkpoints").glob("*.zip"), key=lambda p: p.stat().st_mtime)
    if checkpoints:  # the run folder's config.yaml holds its settings
        return common + ["--resume", str(checkpoints[-1])]
    cmd = common + ["--config", str(config_path(threshold, recipe, method)), "--seed", str(seed), "--overwrite"]
    cmd += ["--max-minutes", str(max_minutes)]
    if threshold == "t6":  # the configs are N=6 with their curriculum (--n-agents would replace the curriculum)
        return cmd + ["--stop-success", "0.95"]
    goal = controller_threshold()
    cmd += ["--n-agents", "15", "--stop-success", str(goal["success"] / 100), "--stop-steps", str(goal["steps"])]
    return cmd + ["--init-from", str(ROOT / "models" / f"navigation_n6_{method}.zip")]


def run_all(args: argparse.Namespace) -> None:
    minutes = min(args.max_minutes or CAPS[args.threshold], CAPS[args.threshold])
    jobs = [train_command(args.threshold, args.recipe, m, s, minutes) for s in args.seeds for m in args.methods]
    jobs = [j for j in jobs if j]
    if args.threshold == "t15":
        controller_threshold()  # once, before the workers start

    def one(cmd: list[str]) -> int:
        out = pathlib.Path(cmd[cmd.index("--out") + 1])
        out.parent.mkdir(parents=True, exist_ok=True)
        with open(out.parent / f"{out.name}.log", "a") as log:
            print("start:", " ".join(cmd[1:]), flush=True)
            return subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT)

    with concurrent.futures.ThreadPoolExecutor(args.workers) as pool:
        codes = list(pool.map(one, jobs))
    if any(codes):
        raise SystemExit(f"{sum(1 for c in codes if c)} of {len(codes)} runs failed: see their .log files")


def record_all() -> None:
    """Copy every run's evaluations, training record and config into benchmarks/records (small text files)."""
    for run in sorted(RUNS.glob("*/*/*_s*")):
        if not (run / "evaluations.jsonl").is_file():
            continue
        target = RECORDS / run.relative_to(RUNS)
        target.mkdir(parents=True, exist_ok=True)
        for name in RECORD_FILES:
            if (run / name).is_file():
                shutil.copy2(run / name, target / name)
        print("recorded", target.relative_to(ROOT))


def read_run(folder: pathlib.Path, team: int) -> dict | None:
    path = folder / "evaluations.jsonl"
    if not path.is_file():
        return None
    evals = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    training = json.loads((folder / "training.json").read_text()) if (folder / "training.json").is_file() else {}
    return {"evals": evals, "final": [e for e in evals if e["team_size"] == team], "training": training}


def time_to(run: dict, success: float, steps: float | None) -> dict:
    """The first evaluation at the final team size meeting the threshold (minutes), else the best one."""
    final = run["final"]
    hit = next((e for e in final if e["success"] >= success and (steps is None or e["steps"] <= steps)), None)
    best = max(final, key=lambda e: (e["success"], -e["steps"])) if final else None
    minutes = run["training"].get("wall_time_min") or (run["evals"][-1]["wall_time_min"] if run["evals"] else 0.0)
    return {"hit": hit, "best": best, "minutes": float(minutes), "last": final[-1] if final else None}


def goals() -> dict[str, tuple[float, float | None]]:
    path = RECORDS / "t15_threshold.json"
    t15 = json.loads(path.read_text()) if path.is_file() else None
    return {"t6": (0.95, None), "t15": (t15["success"] / 100, t15["steps"]) if t15 else (None, None)}


def collect() -> dict[tuple[str, str, str], list[tuple[int, dict]]]:
    """(threshold, recipe, method) -> [(seed, time_to result)] from the records."""
    thresholds = goals()
    out: dict[tuple[str, str, str], list[tuple[int, dict]]] = {}
    for threshold, team in (("t6", 6), ("t15", 15)):
        success, steps = thresholds[threshold]
        if success is None:
            continue
        for recipe in RECIPES:
            for method in METHODS:
                folders = sorted((RECORDS / threshold / recipe).glob(f"{method}_s*"))
                if threshold == "t15" and recipe == "today":
                    folders = [pathlib.Path(str(TODAY_T15).format(method=method))]
                rows = []
                for folder in folders:
                    run = read_run(folder, team)
                    if run is not None:
                        seed = int(folder.name.rsplit("_s", 1)[-1])
                        rows.append((seed, time_to(run, success, steps) | {"curve": run["final"]}))
                out[(threshold, recipe, method)] = rows
    return out


def minutes_or_cap(result: dict, threshold: str) -> float:
    """Minutes to the threshold, at most the threshold's cap (:data:`CAPS`); a run that never reached it counts as
    the cap, also when it was stopped sooner (a cap below a run's real time only lowers the ratio)."""
    if result["hit"] is not None:
        return min(float(result["hit"]["wall_time_min"]), CAPS[threshold])
    return CAPS[threshold]


def fmt_point(e: dict | None) -> str:
    return "-" if e is None else f"{100 * e['success']:.0f}% / {e['steps']:.1f} at {e['wall_time_min']:.1f} min"


def report(args: argparse.Namespace) -> None:
    data = collect()
    thresholds = goals()
    t15 = thresholds["t15"]
    lines = [
        "## Time to quality: minutes to a validation score (`benchmarks/time_to_quality.py`)",
        "",
        "Wall-clock minutes that produced the model (evaluations included) until validation (50 episodes, seeds "
        "500,000 + k, deterministic) first reaches **T6**: 95% success at navigation N=6 from scratch; **T15**: the "
        "scripted controller's score on the same episodes at N=15 "
        + (f"({100 * t15[0]:.0f}% success and {t15[1]:.2f} steps or fewer)" if t15[0] else "(not computed yet)")
        + ", from the shipped N=6 model of the same method. Minutes count at most the cap "
        f"({CAPS['t6']:.0f} min for T6, {CAPS['t15']:.0f} min for T15), and a run that never reached its threshold "
        "counts as the cap, also when it was stopped sooner: a cap can only lower today's minutes and the ratio. "
        "`today`: the configs at the commit where this benchmark started (`benchmarks/time_to_quality/today_*`; "
        "its T15 is the shipped chain's seed-0 record, validation every 100k steps); `new`: the candidate "
        "(`new_*`). One torch thread a run, two runs side by side, on "
        f"{machine()}. Median over seeds; the ratio is today's median over the new one.",
        "",
        "| threshold | method | recipe | seeds | minutes per seed | median | ratio | at the end (last evaluation) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    ratios = {}
    for threshold in ("t6", "t15"):
        for method in METHODS:
            medians = {}
            for recipe in RECIPES:
                rows = data.get((threshold, recipe, method), [])
                if not rows:
                    continue
                minutes = [minutes_or_cap(r, threshold) for _, r in rows]
                medians[recipe] = statistics.median(minutes)
                per_seed = ", ".join(
                    f"{m:.1f}" if r["hit"] else f"> {r['minutes']:.0f} (best {fmt_point(r['best'])})"
                    for m, (_, r) in zip(minutes, rows)
                )
                ratio = ""
                if recipe == "new" and "today" in medians:
                    ratios[(threshold, method)] = medians["today"] / medians["new"]
                    ratio = f"{ratios[(threshold, method)]:.2f}x"
                ends = "; ".join(fmt_point(r["last"]) for _, r in rows)
                lines.append(
                    f"| {threshold.upper()} | {LABEL[method]} | {recipe} | {', '.join(str(s) for s, _ in rows)} | "
                    f"{per_seed} | {medians[recipe]:.1f} | {ratio} | {ends} |"
                )
    lines += verdict_lines(ratios, data)
    publish("time_to_quality", lines + screen_lines(), write=not args.no_write, check=args.check)
    if not args.check and not args.no_write:
        plot(data, ratios)


def verdict_lines(ratios: dict, data: dict) -> list[str]:
    """What the ratios decide: the candidate ships only if it is faster for both methods (one recipe for all), and
    the issue's target is 5x for each method and threshold."""
    if not ratios:
        return []
    shown = ", ".join(f"{LABEL[m]} {t.upper()} {r:.2f}x" for (t, m), r in sorted(ratios.items()))
    faster = all(r > 1 for (t, _), r in ratios.items() if t == "t6")
    missing = [f"{t.upper()} {LABEL[m]}" for t in ("t6", "t15") for m in METHODS if not data.get((t, "new", m))]
    lines = [
        "",
        f"Today's median minutes over the new ones: {shown} (target: 5x each). "
        + ("The candidate is faster for both methods at T6 and becomes the shipped recipe." if faster else
           "The candidate is not faster for both methods at T6, so the shipped configs keep today's recipe "
           "(with `stop_success: 0.95`, which changes no learning)."),
    ]  # fmt: skip
    if missing:
        lines[-1] += f" Not run for the candidate: {', '.join(missing)} (it did not pass T6 first)."
    lines[-1] += (
        " The machine also ran development work (test suites) beside some runs, of both recipes; a seed's minutes "
        "vary more between seeds than between recipes (the per-seed columns)."
    )
    return lines


#: the levers probed one at a time (seed 0, MACD-RL, today's recipe with one change; the runs are stopped at a cap or
#: by hand once they could no longer beat today's): what each changed
SCREEN = {
    "e2": "2 PPO epochs instead of 4",
    "e2_nocur": "2 epochs and no curriculum (N=6 from the start)",
    "lr2": "learning rate from 2e-3 (instead of 1e-3) decaying linearly over the budget",
    "b512": "minibatch 512 instead of 1024 (twice the gradient steps, about the same update cost)",
    "b256": "minibatch 256",
}


def screen_lines() -> list[str]:
    """The screening table: per lever, when N=3 reached the curriculum's 80%, the best N=6 point, how it ended."""
    lines = [
        "",
        "**Levers probed one at a time** before the candidate was chosen (MACD-RL, seed 0, today's recipe with the "
        "one change named; validation every 100k steps; each stopped at its cap or by hand once it had fallen "
        "behind; the `today` rows above are the reference). The machine also ran development work (test suites) "
        "beside some of these runs, so their env-steps/s do not compare across rows. Every curve is kept in "
        "`benchmarks/records/time_to_quality/screen/`.",
        "",
        "| lever | change | minutes to 80% at N=3 | best at N=6 (success / steps at minutes) | env-steps/s | ran |",
        "|---|---|---|---|---|---|",
    ]
    for name, change in SCREEN.items():
        run = read_run(RECORDS / "screen" / f"{name}_macd_s0", 6)
        if run is None:
            continue
        small = [e for e in run["evals"] if e["team_size"] == 3]
        switch = next((e for e in small if e["success"] >= 0.8), None)
        best = max(run["final"], key=lambda e: (e["success"], -e["steps"])) if run["final"] else None
        steps, minutes = run["training"].get("timesteps", 0), run["training"].get("wall_time_min", 0.0)
        ended = {"max_minutes": "to its cap"}.get(run["training"].get("stopped_by"), "stopped by hand")
        to_80 = f"{switch['wall_time_min']:.1f}" if switch else "-"
        ran = f"{steps:,} steps, {minutes:.1f} min, {ended}"
        lines.append(f"| `{name}` | {change} | {to_80} | {fmt_point(best)} | {steps / (60 * minutes):,.0f} | {ran} |")
    return lines


RECIPE_STYLE = {"today": {"color": "0.45", "ls": "--"}, "new": {"color": "tab:blue", "ls": "-"}}


def plot(data: dict, ratios: dict) -> None:
    """Per threshold, both recipes' validation curves against wall-clock minutes, one panel per method (T15: a row
    of steps too), the threshold dotted; and today's minutes over the new minutes per method and threshold."""
    targets = goals()
    for threshold in ("t6", "t15"):
        success, steps = targets[threshold]
        rows = 1 if steps is None else 2
        size = (10, 3.6 * rows)
        with saved_figure(FIGURES / f"{threshold}_curves.png", rows, 2, figsize=size, sharex="col", squeeze=False) as (
            fig,
            axes,
        ):
            for column, method in enumerate(METHODS):
                for recipe in RECIPES:
                    for i, (_, r) in enumerate(data.get((threshold, recipe, method), [])):
                        xs = [e["wall_time_min"] for e in r["curve"]]
                        label = f"{recipe}" if i == 0 else None
                        axes[0, column].plot(xs, [100 * e["success"] for e in r["curve"]], label=label, lw=1.2,
                                             **RECIPE_STYLE[recipe])  # fmt: skip
                        if rows == 2:
                            axes[1, column].plot(xs, [e["steps"] for e in r["curve"]], lw=1.2, **RECIPE_STYLE[recipe])
                axes[0, column].axhline(100 * success, color="tab:red", ls=":", lw=1)
                axes[0, column].set_title(f"{LABEL[method]}, {threshold.upper()} (one line per seed)", fontsize=9)
                axes[0, column].legend(fontsize=8)
                if rows == 2:
                    axes[1, column].axhline(steps, color="tab:red", ls=":", lw=1)
                    axes[1, column].set_ylabel("validation steps")
                axes[-1, column].set_xlabel("wall-clock minutes")
                for ax in axes[:, column]:
                    ax.grid(alpha=0.3)
            axes[0, 0].set_ylabel("validation success %")
    if ratios:
        with saved_figure(FIGURES / "speedup.png", 1, 1, figsize=(5, 3.5)) as (_, ax):
            keys = sorted(ratios)
            ax.bar([f"{LABEL[m]}\n{t.upper()}" for t, m in keys], [ratios[k] for k in keys], color="tab:blue")
            ax.axhline(5, color="tab:red", ls="--", lw=1, label="target 5x")
            ax.axhline(1, color="0.5", lw=0.8)
            ax.set_ylabel("today's minutes / new minutes (median)")
            ax.legend(fontsize=8)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command")
    run = sub.add_parser("run", help="train the runs of one threshold and recipe (resumes unfinished ones)")
    run.add_argument("threshold", choices=("t6", "t15"))
    run.add_argument("--recipe", choices=RECIPES, default="new")
    run.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    run.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    run.add_argument("--workers", type=int, default=2)
    run.add_argument("--max-minutes", type=float, help="stop a run sooner than its threshold's cap")
    sub.add_parser("record", help="copy the runs' records into benchmarks/records/time_to_quality")
    parser.add_argument("--no-write", action="store_true", help="print the section, leave RESULTS.md as it is")
    parser.add_argument("--check", action="store_true", help="exit 1 if RESULTS.md's section differs from this run's")
    args = parser.parse_args()
    if args.command == "run":
        run_all(args)
    elif args.command == "record":
        record_all()
    else:
        report(args)


if __name__ == "__main__":
    main()
