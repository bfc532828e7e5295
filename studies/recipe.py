"""The faster recipe (issue "Table I"): wall-clock minutes to 95% validation success at navigation N=6.

    python train.py --sweep studies/sweeps/recipe_n6.yaml --workers 2     # the runs (about 30 min a cell)
    python studies/recipe.py [--sweep runs/sweeps/recipe_n6] [--no-write] [--plot studies/records/recipe_n6.png]

Reads each run of the sweep (its ``evaluations.jsonl``: every 100k steps, 50 validation episodes, deterministic,
with the wall-clock minutes that produced the model; ``training.json``) and writes the "recipe" section of
benchmarks/RESULTS.md: per recipe and method, minutes and steps to the first evaluation at N=6 with at least
95% success (the run then stops), minutes to leave the curriculum's N=3 stage, the best N=6 success within the
30-minute budget, and env-steps per second. Both methods of a recipe ran side by side, one torch thread each.
"""

from __future__ import annotations

import pathlib
import sys

sys.path.insert(
    0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks")
)  # results_md (and the paper scripts) beside it
from results_md import benchmark_parser, machine, publish, read_tensorboard, saved_figure  # noqa: E402

from sb3_macd.runs import RunDir  # noqa: E402
from sb3_macd.sweeps import load_sweep  # noqa: E402
from sb3_macd.training import TrainConfig  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
SPEC = ROOT / "studies" / "sweeps" / "recipe_n6.yaml"
TARGET = 0.95
FINAL_TEAM = 6
LABEL = {"macd": "MACD-RL", "transfer": "TRANSFER"}


def run_summary(run_dir: pathlib.Path) -> dict | None:
    """Time to the target and the curve of one run, or None if it has not started."""
    run = RunDir(run_dir)
    evals = run.evaluations()
    if not evals:
        return None
    record = run.training()
    final = [e for e in evals if e["team_size"] == FINAL_TEAM]
    hit = next((e for e in final if e["success"] >= TARGET), None)
    switch = next((e for e in evals if e["team_size"] == FINAL_TEAM), None)
    last_small = [e for e in evals if e["team_size"] != FINAL_TEAM]
    best = max(final, key=lambda e: (e["success"], -e["steps"])) if final else None
    return {
        "evals": evals,
        "hit": hit,
        "switch_min": last_small[-1]["wall_time_min"] if last_small and switch else None,
        "best": best,
        "timesteps": int(record["timesteps"]),
        "minutes": float(record["wall_time_min"]),
        "stopped_by": record.get("stopped_by", "unfinished" if "final_evaluation" not in record else None),
    }


def fmt_row(cell: str, method: str, s: dict | None) -> str:
    if s is None:
        return f"| {cell} | {LABEL[method]} | not run | | | | | |"
    hit = f"**{s['hit']['wall_time_min']:.1f}**" if s["hit"] else f"> {s['minutes']:.0f}"
    hit_steps = f"{s['hit']['timesteps'] / 1e6:.1f}M" if s["hit"] else "-"
    switch = f"{s['switch_min']:.1f}" if s["switch_min"] is not None else "never"
    best = (
        f"{100 * s['best']['success']:.0f}% / {s['best']['steps']:.1f} at {s['best']['wall_time_min']:.0f} min"
        if s["best"]
        else "-"
    )
    rate = s["timesteps"] / (60 * s["minutes"]) if s["minutes"] else float("nan")
    state = {"stop_success": "95% reached", "max_minutes": "30 min", None: "ended", "unfinished": "unfinished"}[
        s["stopped_by"]
    ]
    return f"| {cell} | {LABEL[method]} | {hit} | {hit_steps} | {switch} | {best} | {rate:,.0f} | {state} |"


def plot(summaries: dict, path: pathlib.Path) -> None:
    with saved_figure(path, 1, 2, figsize=(11, 4), sharey=True) as (_, axes):
        for ax, method in zip(axes, LABEL):
            for (cell, m), s in summaries.items():
                if m != method or s is None:
                    continue
                small = [e for e in s["evals"] if e["team_size"] != FINAL_TEAM]
                final = [e for e in s["evals"] if e["team_size"] == FINAL_TEAM]
                minutes, success = [e["wall_time_min"] for e in final], [100 * e["success"] for e in final]
                (line,) = ax.plot(minutes, success, marker=".", label=cell)
                minutes, success = [e["wall_time_min"] for e in small], [100 * e["success"] for e in small]
                ax.plot(minutes, success, ls=":", color=line.get_color())
            ax.axhline(100 * TARGET, color="grey", lw=0.8, ls="--")
            ax.set(title=f"{LABEL[method]} (dotted: the N=3 stage)", xlabel="wall-clock minutes (1 torch thread)",
                   xlim=(0, 31), ylim=(0, 101))  # fmt: skip
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="upper left")
        axes[0].set_ylabel("validation success (%)")


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--sweep", default=str(ROOT / "runs" / "sweeps" / "recipe_n6"), help="the sweep's folder")
    parser.add_argument("--plot", default=str(ROOT / "studies" / "records" / "recipe_n6.png"), help="success against minutes")
    args = parser.parse_args()
    _, cells = load_sweep(SPEC, root=args.sweep)
    summaries = {(c.name, c.method): run_summary(c.run_dir) for c in cells}
    lines = [
        "## The recipe: minutes to 95% at navigation N=6 (`studies/recipe.py`)",
        "",
        "`studies/sweeps/recipe_n6.yaml`: navigation N=6 from scratch with each method's shipped stage-1 config",
        "(curriculum 3 -> 6), one change per recipe; seed 0; the run stops at the first evaluation at N=6 with",
        f"at least {TARGET:.0%} success (50 validation episodes every 100k steps, deterministic) or after 30 minutes.",
        "Both methods of a recipe ran side by side, one torch thread each "
        f"({machine()}); minutes are the wall-clock that produced the model (evaluations included).",
        "",
        "| recipe | method | minutes to 95% | steps to 95% | minutes at N=3 | best N=6 success / steps | env-steps/s | end |",
        "|---|---|---|---|---|---|---|---|",
    ]
    lines += [fmt_row(cell, method, s) for (cell, method), s in summaries.items()]
    lines += ["", *verdict(summaries), "", *cognition_table(cells)]
    lines += [
        "",
        "Recipes (MACD-RL's settings where a recipe has both methods; TRANSFER's are the same without the filter's; the "
        "starting point is the stage-1 config "
        "before this study, `studies/sweeps/recipe_n6/`):",
        "",
    ]
    recipes: dict[str, list] = {}
    for c in cells:
        recipes.setdefault(c.name, []).append(c)
    for name, group in recipes.items():
        shown = next((c for c in group if c.method == "macd"), group[0])
        only = f" ({LABEL[group[0].method]} only)" if len(group) == 1 else ""
        lines.append(f"- `{name}`: {_describe(shown.config)}{only}")
    if args.plot:
        plot(summaries, pathlib.Path(args.plot))
        print(f"plot: {args.plot}")
    publish("recipe", lines, write=not args.no_write, check=args.check)


TB_KEYS = ("comm/kl_in_range_mean", "train/cd_kl", "train/cd_recon", "comm/kept_edge_fraction")


def cognition_table(cells: list) -> list[str]:
    """MACD-RL's cognitions and filter at the end of each run (TensorBoard), and the chosen model's kept fraction."""
    lines = [
        "**MACD-RL's cognitions at the end of each run** (last PPO update; TensorBoard): the in-range cognition",
        "difference KL(q_i || q_j), the VAE's prior term KL(q || N(0, I)) and reconstruction, the kept fraction of",
        "in-range edges in training (stochastic edges) and of the chosen model acting deterministically (100",
        "validation episodes, `sweep_cell.json`).",
        "",
        "| recipe | steps | in-range KL | prior KL | reconstruction | kept (training) | kept (chosen model) |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in cells:
        if c.method != "macd" or not (c.run_dir / "tb").is_dir():
            continue
        last = {key: curve[-1] for key, curve in read_tensorboard(c.run_dir, TB_KEYS).items()}  # [step, value]
        if len(last) < len(TB_KEYS):
            continue
        done = RunDir(c.run_dir).sweep_cell()
        chosen = f"{done['chosen']['kept_fraction']:.2f}" if done else "-"
        values = " | ".join(f"{last[k][1]:.4f}" if "kl" in k else f"{last[k][1]:.2f}" for k in TB_KEYS)
        lines.append(f"| {c.name} | {last[TB_KEYS[0]][0]:,} | {values} | {chosen} |")
    return lines


def verdict(summaries: dict) -> list[str]:
    """The fastest recipe per method: fewest minutes to 95%, else the best N=6 success within the budget."""
    out = []
    for method, label in LABEL.items():
        runs = {cell: s for (cell, m), s in summaries.items() if m == method and s is not None}
        if not runs:
            continue
        hits = {cell: s["hit"]["wall_time_min"] for cell, s in runs.items() if s["hit"]}
        if hits:
            cell = min(hits, key=hits.get)
            out.append(
                f"- {label}: fastest to 95% is `{cell}`, {hits[cell]:.1f} min ({len(hits)} of {len(runs)} recipes reached it)."
            )
            continue
        scored = {
            cell: (s["best"]["success"], -s["best"]["wall_time_min"]) if s["best"] else (-1, 0) for cell, s in runs.items()
        }
        cell = max(scored, key=scored.get)
        best = runs[cell]["best"]
        what = f"{100 * best['success']:.0f}% at {best['wall_time_min']:.0f} min" if best else "never reached N=6"
        out.append(f"- {label}: no recipe reached 95% within the budget; the best N=6 success is `{cell}`'s, {what}.")
    return out


def _describe(config: TrainConfig) -> str:
    algo, policy = config.algo_kwargs, config.policy_kwargs
    text = (
        f"{config.n_envs} envs x {algo['n_steps']} steps, minibatch {algo['batch_size']}, {algo['n_epochs']} epochs, "
        f"learning rate {algo['learning_rate']}, curriculum {config.curriculum} at {config.curriculum_threshold:.0%}"
    )
    if config.coverage_bonus:
        text += f", coverage bonus {config.coverage_bonus}"
    if algo.get("target_messages") is not None:
        text += f", budget {algo['target_messages']} messages per agent"
    elif algo.get("target_kept_fraction") is not None:
        text += f", budget {algo['target_kept_fraction']} of the in-range edges"
    if policy.get("detach_kl"):
        text += ", detach_kl"
    if algo.get("cd_kl_weight", 1.0) != 1.0:
        text += f", VAE prior weight {algo['cd_kl_weight']}"
    return text


if __name__ == "__main__":
    main()
