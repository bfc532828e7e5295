"""The limit, measured: this machine's matmul peak beside the rate MACD-RL's update achieves.

    python benchmarks/peak_flops.py [--threads 2] [--no-write]

Peak: a large square matmul (4096 x 4096, fp32 and bf16) and matmuls of the shapes MACD-RL's update runs most
(rows = minibatch x agents), timed with ``torch.matmul`` on ``--threads`` threads, the best of several repeats.
Achieved: the current design's PPO update (``train()`` of MACD-RL with ``navigation_macd.yaml``'s settings, 32 envs x
128 steps) at N = 6 and 15: its matrix-multiply FLOPs (forward and backward, ``torch.utils.flop_counter``) over
its median time. The gap between the two is the headroom an optimisation could still take; run it on an idle
machine (the section records the load average when it started).
"""

from __future__ import annotations

import os
import time

import numpy as np
import torch as th
from results_md import benchmark_parser, machine, publish
from set_encoder_buckets import build, timed_update
from torch.utils.flop_counter import FlopCounterMode

import sb3_macd.nn.entities as entities

#: (rows, inner, cols): the update's typical products at N = 15 (15,360 agent rows a minibatch; hidden 64)
SHAPES = ((15360, 64, 64), (15360, 64, 260), (15360, 320, 64), (230400, 5, 32))


def gflops(m: int, k: int, n: int, dtype: th.dtype, repeats: int = 10) -> float:
    """Best-of-``repeats`` GFLOP/s of an ``(m, k) @ (k, n)`` product."""
    a, b = th.randn(m, k).to(dtype), th.randn(k, n).to(dtype)
    th.matmul(a, b)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        th.matmul(a, b)
        best = min(best, time.perf_counter() - start)
    return 2 * m * k * n / best / 1e9


def update_rate(n_agents: int, repeats: int = 3) -> tuple[float, float, float]:
    """MACD-RL's update at team size N (32 envs, as the config): matmul GFLOP, median seconds, achieved GFLOP/s."""
    model = build("cdn", n_agents, 32)
    state = {k: v.clone() for k, v in model.policy.state_dict().items()}
    with FlopCounterMode(display=False) as counter:
        model.train()
    model.policy.load_state_dict(state)
    flops = counter.get_total_flops()
    median = float(np.median([timed_update(model, entities.BUCKETS) for _ in range(repeats)]))
    return flops / 1e9, median, flops / median / 1e9


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    load = os.getloadavg()[0]
    fp32, bf16 = gflops(4096, 4096, 4096, th.float32, 5), gflops(4096, 4096, 4096, th.bfloat16, 5)
    lines = [
        "## The limit: matmul peak against MACD-RL's update (`benchmarks/peak_flops.py`)",
        "",
        f"{args.threads} torch threads, torch {th.__version__}, {machine()}; load average {load:.1f} when it started. "
        "Peak: best of repeated `torch.matmul`; achieved: matrix-multiply FLOPs of one `train()` of MACD-RL (the "
        "current design, `navigation_macd.yaml`: 32 envs x 128 steps, minibatch 1024, 4 epochs) over its median time.",
        "",
        "| product | GFLOP/s |",
        "|---|---|",
        f"| 4096 x 4096 x 4096, fp32 | {fp32:.0f} |",
        f"| 4096 x 4096 x 4096, bf16 | {bf16:.0f} |",
    ]
    shape_rates = []
    for m, k, n in SHAPES:
        rate = gflops(m, k, n, th.float32)
        shape_rates.append(rate)
        lines.append(f"| {m} x {k} x {n}, fp32 (the update's shapes) | {rate:.0f} |")
    lines += ["", "| MACD-RL update | matmul GFLOP | seconds | achieved GFLOP/s | share of the fp32 peak | "
              "share of its shapes' median rate |", "|---|---|---|---|---|---|"]  # fmt: skip
    shapes_median = float(np.median(shape_rates))
    for n_agents in (6, 15):
        flop, seconds, rate = update_rate(n_agents)
        lines.append(
            f"| N = {n_agents} | {flop:.1f} | {seconds:.2f} | {rate:.1f} | {rate / fp32:.1%} | {rate / shapes_median:.1%} |"
        )
        print(lines[-1], flush=True)
    publish("peak_flops", lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
