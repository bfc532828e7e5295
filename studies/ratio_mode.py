"""Per-agent vs joint ratio clipping in MACDPPO: which learns faster on navigation N = 6 (or ``--n-agents``)?

    python studies/ratio_mode.py --timesteps 1000000 --eval-freq 100000 --seeds 0 1 2

Trains MACD-RL with ``sb3_macd/configs/navigation_macd.yaml`` twice per seed, ``ratio_mode="agent"``
(each agent's ratio clipped separately, MAPPO-style) and ``"joint"`` (the joint action's ratio, SB3's
MultiDiscrete behaviour), the two runs side by side in two processes of one torch thread each. The learning
curve is the evaluation during training (deterministic policy, 50 episodes on the validation seeds, every
``--eval-freq`` steps); the table reports it at each evaluation point, averaged over seeds, and writes
benchmarks/RESULTS.md. Run folders go to ``runs/ratio_mode/``.
"""

from __future__ import annotations

import multiprocessing as mp
import pathlib
import sys

import numpy as np

sys.path.insert(
    0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks")
)  # results_md (and the paper scripts) beside it
from results_md import benchmark_parser, machine, publish  # noqa: E402

from sb3_macd.runs import RunDir  # noqa: E402

MODES = ("agent", "joint")


def run(args: tuple[str, int, int, int, int, str]) -> str:
    mode, seed, n_agents, timesteps, eval_freq, out = args
    from sb3_macd.training import load_config, train

    config = load_config(env="navigation", method="macd").override(
        {"seed": seed, "total_timesteps": timesteps, "eval_freq": eval_freq, "checkpoint_freq": timesteps,
         "torch_threads": 1, "algo_kwargs.ratio_mode": mode},
        team={"n_agents": n_agents},  # one N throughout
    )  # fmt: skip
    run_dir = pathlib.Path(out) / f"{mode}_s{seed}"
    RunDir(run_dir).evaluations_file.unlink(missing_ok=True)
    train(config, run_dir, progress=False)
    return str(run_dir)


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--timesteps", type=int, default=500_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--eval-freq", type=int, default=50_000)
    parser.add_argument("--n-agents", type=int, default=6, help="team size (a section of its own unless 6)")
    parser.add_argument("--out", default="runs/ratio_mode")
    parser.add_argument("--report-only", action="store_true", help="rebuild the table from the run folders in --out")
    args = parser.parse_args()
    jobs = [(mode, seed, args.n_agents, args.timesteps, args.eval_freq, args.out) for seed in args.seeds for mode in MODES]
    if args.report_only:
        run_dirs = [str(pathlib.Path(args.out) / f"{mode}_s{seed}") for mode, seed, *_ in jobs]
    else:
        with mp.get_context("spawn").Pool(2) as pool:
            run_dirs = pool.map(run, jobs)
    curves: dict[str, dict[int, list[dict]]] = {mode: {} for mode in MODES}
    for (mode, *_), run_dir in zip(jobs, run_dirs):
        for row in RunDir(run_dir).evaluations():
            curves[mode].setdefault(row["timesteps"] // args.eval_freq * args.eval_freq, []).append(row)
    points = sorted(set(curves["agent"]) & set(curves["joint"]))
    lines = [
        "## Per-agent vs joint ratio clipping (`studies/ratio_mode.py`"
        + ("" if args.n_agents == 6 else f" --n-agents {args.n_agents}")
        + ")",
        "",
        f"MACD-RL on navigation N={args.n_agents} with `navigation_macd.yaml`, seeds {args.seeds}, evaluation during training",
        "(deterministic, 50 episodes on validation seeds) at each point; mean over seeds. Both modes ran side by side,",
        f"one torch thread each, on {machine()}.",
        "",
        "| timesteps | agent: success % | agent: steps | agent: reward | joint: success % | joint: steps | joint: reward |",
        "|---|---|---|---|---|---|---|",
    ]
    for t in points:
        cells = []
        for mode in MODES:
            rows = curves[mode][t]
            cells += [
                f"{100 * np.mean([r['success'] for r in rows]):.0f}",
                f"{np.mean([r['steps'] for r in rows]):.1f}",
                f"{np.mean([r['reward'] for r in rows]):.3f}",
            ]
        lines.append(f"| {t:,} | " + " | ".join(cells) + " |")
    final = {m: np.mean([r["reward"] for r in curves[m][points[-1]]]) for m in MODES}
    # Area under each seed's curve (its mean evaluation reward over the points), then mean and spread over seeds.
    seed_area = {m: [np.mean([curves[m][t][i]["reward"] for t in points]) for i in range(len(args.seeds))] for m in MODES}
    area = {m: float(np.mean(seed_area[m])) for m in MODES}
    success = {m: 100 * np.mean([r["success"] for t in points for r in curves[m][t]]) for m in MODES}
    diff = [a - j for a, j in zip(seed_area["agent"], seed_area["joint"])]  # paired by seed
    diff_se = float(np.std(diff, ddof=1) / np.sqrt(len(diff))) if len(diff) > 1 else 0.0
    wall = {m: np.mean([row["wall_time"] for row in curves[m][points[-1]]]) for m in MODES}
    # A tie: the paired difference is within two standard errors (or under 0.01 with one seed); wall time decides.
    tie = abs(area["agent"] - area["joint"]) < max(0.01, 2 * diff_se)
    better = min(MODES, key=lambda m: wall[m]) if tie else max(MODES, key=lambda m: area[m])
    verdict = (
        f"the curves tie per sample (agent - joint = {area['agent'] - area['joint']:+.3f}, within "
        f"max(0.01, 2 x its standard error {diff_se:.3f})), so the cheaper update wins: **{better}**"
        if tie
        else f"**{better}** learns faster per sample (agent - joint = {area['agent'] - area['joint']:+.3f}, "
        f"standard error {diff_se:.3f})"
    )
    per_seed = ", ".join(f"seed {s}: {a:.3f} / {j:.3f}" for s, a, j in zip(args.seeds, seed_area["agent"], seed_area["joint"]))
    lines += [
        "",
        f"Mean evaluation reward over the curve (agent / joint): {per_seed}; mean agent {area['agent']:.3f}, joint "
        f"{area['joint']:.3f}. Mean success over the curve: agent {success['agent']:.1f}%, joint {success['joint']:.1f}%. "
        f"At the end: agent {final['agent']:.3f}, joint {final['joint']:.3f}. Wall time to the last "
        f"point: agent {wall['agent']:.0f} s, joint {wall['joint']:.0f} s (agent mode recomputes per-agent old "
        f"log-probabilities once per update). Verdict: {verdict}.",
    ]
    section = "ratio_mode" if args.n_agents == 6 else f"ratio_mode_n{args.n_agents}"
    publish(section, lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
