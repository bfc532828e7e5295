"""Environment throughput: agent-steps per second with random actions, ours vs mpe2's simple_spread.

    python benchmarks/env_throughput.py            # full table, writes benchmarks/RESULTS.md
    python benchmarks/env_throughput.py --quick    # fewer repeats

Ours: ``sb3_macd.make_vec_env("navigation", B, n_agents=N)`` stepped through the SB3 VecEnv API (auto-reset
included), for N in 6, 15, 20, 29 and B in 1, 16, 64, 256. mpe2: ``simple_spread_vK.parallel_env(N=N)``
(v3, or v4 since mpe2 1.2) through the PettingZoo parallel API (one env; mpe2 has no batching). Everything
runs in this one process, one configuration after another, on one core (BLAS threads pinned to 1); each
figure is the median of several timed repeats.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import time  # noqa: E402

import numpy as np  # noqa: E402
from results_md import benchmark_parser, machine, publish  # noqa: E402

TEAM_SIZES = (6, 15, 20, 29)
BATCHES = (1, 16, 64, 256)


def time_ours(n_agents: int, n_envs: int, seconds: float) -> float:
    from sb3_macd import make_vec_env

    env = make_vec_env("navigation", n_envs, seed=0, n_agents=n_agents)
    env.reset()
    actions = np.random.default_rng(0).integers(0, 5, (64, n_envs, n_agents))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        env.step(actions[steps % 64])
        steps += 1
    return steps * n_envs * n_agents / (time.perf_counter() - start)


def time_mpe2(n_agents: int, seconds: float) -> float:
    from sb3_macd.envs.mpe2_compat import mpe2_env

    env = mpe2_env("simple_spread").parallel_env(N=n_agents, max_cycles=50)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        if not env.agents:
            env.reset()
        env.step({a: int(rng.integers(0, 5)) for a in env.agents})
        steps += 1
    return steps * n_agents / (time.perf_counter() - start)


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--quick", action="store_true", help="1 repeat of 0.5 s each")
    args = parser.parse_args()
    repeats, seconds = (1, 0.5) if args.quick else (5, 1.0)
    ours = {(n, b): [] for n in TEAM_SIZES for b in BATCHES}
    theirs = {n: [] for n in TEAM_SIZES}
    for _ in range(repeats):  # interleaved, so that load on the machine hits every configuration alike
        for n in TEAM_SIZES:
            theirs[n].append(time_mpe2(n, seconds))
            for b in BATCHES:
                ours[(n, b)].append(time_ours(n, b, seconds))
    lines = [
        "## Environment throughput (`benchmarks/env_throughput.py`)",
        "",
        f"Agent-steps per second with random actions, one core, median of {repeats} repeats of {seconds:g} s,",
        f"all in one run on {machine()}. Ours: navigation through the SB3 VecEnv API with B teams stepped",
        "together; mpe2: `simple_spread` through the PettingZoo parallel API. Ratio = ours / mpe2 at the same N.",
        "",
        "| N | mpe2 | " + " | ".join(f"ours B={b}" for b in BATCHES) + " | ratio at B=256 |",
        "|---|---|" + "---|" * len(BATCHES) + "---|",
    ]
    for n in TEAM_SIZES:
        base = float(np.median(theirs[n]))
        cells = [f"{np.median(ours[(n, b)]):,.0f} ({np.median(ours[(n, b)]) / base:.0f}x)" for b in BATCHES]
        lines.append(f"| {n} | {base:,.0f} | " + " | ".join(cells) + f" | **{np.median(ours[(n, 256)]) / base:.0f}x** |")
    publish("env_throughput", lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
