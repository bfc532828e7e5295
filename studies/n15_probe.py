"""Why navigation N=15 stalls: each probe cell against the Table I chain's TRANSFER cell, at the same timesteps.

    python train.py --sweep studies/sweeps/n15_probe.yaml --workers 2     # 12 minutes per cell
    python studies/n15_probe.py [--sweep runs/sweeps/n15_probe] [--chain runs/sweeps/table1] [--collect] [--no-write]
        [--first-chain runs/sweeps/table1_v1] [--shipped-chain runs/sweeps/table1_shipped]

Runs missing from ``runs/`` are read from their logs kept in studies/records/n15_probe/ (``--collect`` copies them there).

The chain's cell (``table1.yaml``'s ``nav15_transfer_s0``) and every probe cell start from the same N=6 model
with the same config, seed and 3M-step schedule; a probe changes one setting. Reads the runs'
``evaluations.jsonl`` (every 100k steps, 50 validation episodes, deterministic) and TensorBoard logs (PPO's
clip fraction and entropy), and writes the "n15_probe" section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import pathlib
import shutil
import sys

import numpy as np

sys.path.insert(
    0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks")
)  # results_md (and the paper scripts) beside it
from results_md import benchmark_parser, machine, publish, read_tensorboard  # noqa: E402

from sb3_macd.runs import RunDir  # noqa: E402
from sb3_macd.sweeps import load_sweep  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
SPEC = ROOT / "studies" / "sweeps" / "n15_probe.yaml"
BASELINE = "nav15_transfer_s0"
STORE = ROOT / "studies" / "records" / "n15_probe"  # the runs' evaluation and TensorBoard logs, kept with --collect
EPISODES = 50  # validation episodes per evaluation (the finetune config's eval_episodes)


def _slug(name: str) -> str:
    return name.split(" (")[0].replace(" ", "_")  # "first chain (from ...)" -> "first_chain"


def evaluations(run_dir: pathlib.Path) -> dict[int, dict]:
    return {int(r["timesteps"]): r for r in RunDir(run_dir).evaluations()}


def tensorboard_means(run_dir: pathlib.Path, until: int) -> tuple[float, float]:
    """Mean clip fraction and mean per-agent entropy over the updates up to ``until`` timesteps."""
    curves = read_tensorboard(run_dir, ("train/clip_fraction", "train/entropy_loss"))
    mean = lambda key: float(np.mean([v for s, v in curves.get(key, []) if s <= until] or [np.nan]))  # noqa: E731
    return mean("train/clip_fraction"), -mean("train/entropy_loss")


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--sweep", type=pathlib.Path, default=ROOT / "runs" / "sweeps" / "n15_probe")
    parser.add_argument("--chain", type=pathlib.Path, default=ROOT / "runs" / "sweeps" / "table1")
    parser.add_argument("--collect", action="store_true", help="copy the runs' logs (no models) to benchmarks/n15_probe")
    parser.add_argument(
        "--first-chain",
        type=pathlib.Path,
        default=ROOT / "runs" / "sweeps" / "table1_v1",
        help="the first Table I chain's folder (from the shipped N=6 models, 10 PPO epochs): shown if present",
    )
    parser.add_argument(
        "--shipped-chain",
        type=pathlib.Path,
        default=ROOT / "runs" / "sweeps" / "table1_shipped",
        help="the chain of table1_shipped.yaml (from the shipped N=6 models, the chain's config): shown if present",
    )
    args = parser.parse_args()

    _, cells = load_sweep(SPEC, args.sweep)
    runs = {"chain (as table1.yaml)": args.chain / BASELINE}
    runs.update({c.name: c.run_dir for c in cells})
    runs["first chain (from the shipped N=6 model)"] = args.first_chain / BASELINE
    runs["shipped-start chain (table1_shipped.yaml: from the shipped N=6 model)"] = args.shipped_chain / BASELINE
    for name, path in list(runs.items()):  # the run folders if present, else their copies in benchmarks/n15_probe
        kept = STORE / _slug(name)
        if RunDir(path).evaluations_file.is_file():
            if args.collect:
                shutil.rmtree(kept, ignore_errors=True)
                shutil.copytree(path, kept, ignore=shutil.ignore_patterns("*.zip", ".lock"))
        elif RunDir(kept).evaluations_file.is_file():
            runs[name] = kept
        else:
            del runs[name]
    curves = {name: evaluations(path) for name, path in runs.items()}
    probes = [curves[c.name] for c in cells if curves[c.name]]
    if not probes:
        raise SystemExit(f"no probe run with evaluations in {args.sweep}: run the sweep first")
    chain = curves[next(iter(runs))]
    longest = max(max(c) for c in probes)
    shown = sorted({t for c in curves.values() for t in c if t <= longest})
    lines = ["| timesteps | " + " | ".join(runs) + " |", "|---" * (len(runs) + 1) + "|"]
    for t in shown:
        lines.append(
            f"| {t:,} | " + " | ".join(f"{100 * c[t]['success']:.0f}" if t in c else "" for c in curves.values()) + " |"
        )
    summary = [
        "| run | evaluations to | mean success % | chain's, same steps | difference (standard error) | mean reward "
        "| clip fraction | entropy per agent |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, path in runs.items():
        steps = [t for t in curves[name] if t in chain and t <= longest]
        own = np.mean([curves[name][t]["success"] for t in steps])
        base = np.mean([chain[t]["success"] for t in steps])
        se = np.sqrt((own * (1 - own) + base * (1 - base)) / (EPISODES * len(steps)))  # binomial, both curves
        reward = np.mean([curves[name][t]["reward"] for t in steps])
        clip, entropy = tensorboard_means(path, max(steps))
        summary.append(
            f"| {name} | {max(steps):,} | {100 * own:.1f} | {100 * base:.1f} | {100 * (own - base):+.1f} ({100 * se:.1f}) "
            f"| {reward:.4f} | {clip:.2f} | {entropy:.2f} |"
        )
    body = "\n\n".join(
        [
            "## Why N=15 stalls: one change at a time (`studies/n15_probe.py`)",
            "Navigation N=15, TRANSFER, from `models/wip/n6_r2/navigation_n6_transfer.zip` with "
            "`navigation_transfer_finetune.yaml` and its 3M-step schedule, seed 0: the Table I chain's cell and "
            f"`studies/sweeps/n15_probe.yaml`'s cells, each changing one setting. Validation success (%, 50 "
            "episodes, deterministic) every 100k steps while the probes ran; the summary: each run's evaluations "
            "against the chain's at the same steps (binomial standard error of the difference); reward: the mean "
            "per-step reward (minus the mean matched agent-landmark distance) of those episodes; clip fraction "
            "and entropy: means over the PPO updates to then. One torch thread per run, two runs side by side "
            f"({machine()}). The first chain: the same seed from the shipped N=6 TRANSFER model (trained longer) "
            "with 10 PPO epochs; the shipped-start chain: the chain's config and seed from the shipped N=6 TRANSFER "
            "model, the start being the only change (Table I's shipped N >= 15 models).",
            "\n".join(lines),
            "\n".join(summary),
        ]
    )
    publish("n15_probe", [body], write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
