"""One throughput change measured alone: ``torch.compile`` on MACD-RL's update, against eager PyTorch.

    python benchmarks/torch_compile.py [--repeats 7] [--no-write]

The update is most of an iteration ("profile_iteration"), and it reaches about a tenth of the matmul peak
("peak_flops"): many small ops, which a compiler that fuses them could make cheaper. Here: seconds of one
minibatch of the update (``MACDPPO._minibatch_loss``, forward and backward; ``navigation_macd.yaml``'s PPO settings,
32 envs x 128 steps, minibatch 1024) at N = 6 and 15, 1 torch thread, for two models built alike on the same
seed: one eager, one with ``torch.compile(dynamic=True)`` (inductor, CPU) on

- ``attend``: the entity-set encoder's per-kind attention (``EntitySetEncoder.attend``), the largest stage;
- ``policy``: the whole of ``MACDPolicy.evaluate_actions_detailed`` (encoder, CDN, SCN hops, heads).

The compiled and the eager model take turns on the same minibatches, ``--repeats`` times after a warm-up (the
compile itself is timed apart: the first three steps); the median of each is the figure. The machine may carry
other work, which slows both alike: the ratio is the figure. sb3_macd does not compile.
"""

from __future__ import annotations

import itertools
import os
import tempfile
import time
from collections import defaultdict

import numpy as np
import torch as th
from results_md import benchmark_parser, machine, publish
from set_encoder_buckets import build  # navigation_macd.yaml's model after one rollout and update

from sb3_macd import MACDPPO

TEAMS = (6, 15)
N_ENVS = 32  # navigation_macd.yaml's
TARGETS = ("attend", "policy")


def compile_target(model: MACDPPO, target: str) -> None:
    policy = model.policy
    if target == "attend":
        encoder = policy.features_extractor.cdn.encoder
        encoder.attend = th.compile(encoder.attend, dynamic=True)
    else:
        policy.evaluate_actions_detailed = th.compile(policy.evaluate_actions_detailed, dynamic=True)


def minibatch_step(model: MACDPPO, seed: int):
    """One minibatch's loss and backward on ``model``'s rollout; the same minibatches for every model."""
    batch, budget = model._update_inputs(), model.comm_budget()
    generator = th.Generator().manual_seed(seed)
    minibatches = [th.randperm(batch.size, generator=generator)[: model.batch_size] for _ in range(8)]
    turns = itertools.cycle(minibatches)

    def step() -> None:
        idx = next(turns)
        model._minibatch_loss(batch, idx, 0.2, None, budget, defaultdict(list))[0].backward()

    return step


def measure(n_agents: int, target: str, repeats: int) -> dict[str, float]:
    eager, compiled = build("cdn", n_agents, N_ENVS), build("cdn", n_agents, N_ENVS)
    for model in (eager, compiled):
        model.policy.set_training_mode(True)
    compile_target(compiled, target)
    steps = {"eager": minibatch_step(eager, 0), "compiled": minibatch_step(compiled, 0)}
    start = time.perf_counter()
    for _ in range(3):
        steps["compiled"]()
    compile_seconds = time.perf_counter() - start
    steps["eager"]()
    times: dict[str, list[float]] = {name: [] for name in steps}
    for _ in range(repeats):
        for name, step in steps.items():
            start = time.perf_counter()
            step()
            times[name].append(time.perf_counter() - start)
    medians = {name: float(np.median(spent)) for name, spent in times.items()}
    return {**medians, "compile": compile_seconds, "speedup": medians["eager"] / medians["compiled"]}


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--repeats", type=int, default=7, help="timed minibatches per model (median)")
    args = parser.parse_args()
    # a cold compile every run: inductor's cache would otherwise hide what a fresh machine pays
    os.environ["TORCHINDUCTOR_CACHE_DIR"] = tempfile.mkdtemp(prefix="sb3_macd_inductor_")
    th.set_num_threads(1)
    load = os.getloadavg()[0]
    rows = []
    for n_agents in TEAMS:
        for target in TARGETS:
            r = measure(n_agents, target, args.repeats)
            print(n_agents, target, r, flush=True)
            seconds = f"{r['eager']:.3f} | {r['compiled']:.3f} | {r['speedup']:.2f}x | {r['compile']:.0f}"
            rows.append(f"| {n_agents} | {target} | {seconds} |")
    lines = [
        "## `torch.compile` on the update: one change alone (`benchmarks/torch_compile.py`)",
        "",
        "Seconds of one minibatch of MACD-RL's update (forward and backward, `navigation_macd.yaml`: 32 envs x 128 "
        "steps, minibatch 1024), eager against `torch.compile(dynamic=True)` (inductor) on the set encoder's "
        "attention (`attend`) or on the whole `evaluate_actions_detailed` (`policy`), two models built alike, "
        f"taking turns on the same minibatches, median of {args.repeats}; compile: seconds of the compiled model's "
        "first three minibatches, the compile cache empty when the run starts (the N=15 rows reuse what N=6 "
        f"compiled in the same process: the shapes are dynamic). 1 torch thread, torch {th.__version__}, {machine()}; "
        f"load average {load:.1f} when it started (other work slows both alike: the ratio is the figure). "
        "sb3_macd does not compile.",
        "",
        "| N | compiled | eager s | compiled s | speed-up | compile s |",
        "|---|---|---|---|---|---|",
        *rows,
    ]
    publish("torch_compile", lines, write=not args.no_write)


if __name__ == "__main__":
    main()
