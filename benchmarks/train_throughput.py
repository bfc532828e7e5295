"""End-to-end PPO training throughput (env-steps per second: rollouts + updates), side by side.

    python benchmarks/train_throughput.py           # writes benchmarks/RESULTS.md
    python benchmarks/train_throughput.py --quick

MACDPPO with ``comm="cdn"`` (MACD-RL), ``"range"`` (TRANSFER) and ``"none"``, the ``VARIANTS`` below, and SB3's
plain PPO with ``MultiInputPolicy`` (MLP over the flattened joint observation), on navigation at N = 6 and 29, 2 torch
threads, with the PPO settings of ``sb3_macd/configs/navigation_macd.yaml``. Configurations are interleaved
and each figure is the median over repeats of timed ``learn()`` calls after a warm-up.
"""

from __future__ import annotations

import inspect
import time

import numpy as np
import torch as th
import yaml
from results_md import benchmark_parser, machine, publish
from stable_baselines3 import PPO

from sb3_macd import MACDPPO, make_vec_env
from sb3_macd.training import CONFIG_DIR, parse_schedule

POLICIES = ("cdn", "range", "none", "mlp", "cdn-h32", "floor")
# Variants beside the comm modes: MACD-RL at hidden 32 (the width trade-off), and the floor of any policy that
# shares its networks across agents: the per-agent encoder, actor head and pooled critic alone, no communication.
VARIANTS = {"cdn-h32": dict(comm="cdn", hidden_dim=32), "floor": dict(comm="none", n_hops=0)}
LEGEND = [
    "`none`: the same network with self-loops only. `floor`: `none` with 0 hops, i.e. the per-agent networks alone",
    "(entity-set encoder, actor head, per-agent critic), what a policy that shares its networks across agents and",
    "reads every entity in range costs at least.",
]


# At N = 29 one iteration of 32 envs takes minutes for the attention policies; 8 envs keep the run short.
N_ENVS = {6: None, 29: 8}


PPO_KWARGS = set(inspect.signature(PPO.__init__).parameters)


def build(policy: str, n_agents: int, config: dict):
    env = make_vec_env("navigation", N_ENVS[n_agents] or config["n_envs"], seed=0, n_agents=n_agents)
    every = {k: parse_schedule(v) for k, v in config["algo_kwargs"].items()}  # "lin_1e-3" -> a schedule
    if policy == "mlp":
        return PPO("MultiInputPolicy", env, seed=0, **{k: v for k, v in every.items() if k in PPO_KWARGS})
    policy_kwargs = {**config["policy_kwargs"], "comm": policy, **VARIANTS.get(policy, {})}
    return MACDPPO("MACDPolicy", env, seed=0, policy_kwargs=policy_kwargs, **every)


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--repeats", type=int, default=7, help="timed iterations per configuration (median)")
    args = parser.parse_args()
    th.set_num_threads(2)
    config = yaml.safe_load((CONFIG_DIR / "navigation_macd.yaml").read_text())
    repeats, iters = (1, 1) if args.quick else (args.repeats, 1)
    fps = {(p, n): [] for p in POLICIES for n in (6, 29)}
    models, steps_per_iter = {}, {}
    for key in fps:
        models[key] = build(key[0], key[1], config)
        steps_per_iter[key] = models[key].n_envs * models[key].n_steps
        models[key].learn(steps_per_iter[key])  # warm-up
    for _ in range(repeats):
        for key, model in models.items():
            start = time.perf_counter()
            model.learn(steps_per_iter[key] * iters, reset_num_timesteps=False)
            fps[key].append(steps_per_iter[key] * iters / (time.perf_counter() - start))
    algo = config["algo_kwargs"]
    lines = [
        "## Training throughput (`benchmarks/train_throughput.py`)",
        "",
        "Env-steps (team steps) per second of `learn()`, rollouts and updates together, 2 torch threads, median of",
        f"{repeats} repeats x {iters} PPO iterations after a warm-up, interleaved, on {machine()}.",
        f"PPO settings from `navigation_macd.yaml`: {config['n_envs']} envs (8 at N=29) x {algo['n_steps']} steps, minibatch "
        f"{algo['batch_size']}, {algo['n_epochs']} epochs; policy hidden {config['policy_kwargs']['hidden_dim']}, "
        f"{config['policy_kwargs']['n_heads']} heads, {config['policy_kwargs']['n_hops']} hops.",
        *LEGEND,
        "",
        "| N | " + " | ".join(POLICIES) + " | MLP / MACD (cdn) | MLP / cdn-h32 | MLP / floor |",
        "|---|" + "---|" * len(POLICIES) + "---|---|---|",
    ]
    for n in (6, 29):
        med = {p: float(np.median(fps[(p, n)])) for p in POLICIES}
        lines.append(
            f"| {n} | "
            + " | ".join(f"{med[p]:,.0f}" for p in POLICIES)
            + "".join(f" | {med['mlp'] / med[p]:.2f}x" for p in ("cdn", "cdn-h32", "floor"))
            + " |"
        )
    publish("train_throughput", lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
