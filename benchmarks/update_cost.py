"""Where a PPO iteration's time goes, and how much of it is arithmetic the architecture needs.

    python benchmarks/update_cost.py           # writes the "update_cost" section of benchmarks/RESULTS.md
    python benchmarks/update_cost.py --no-write

Navigation N = 6, the PPO settings of ``navigation_macd.yaml``, 2 torch threads. For each policy of
``train_throughput.py``: seconds per iteration spent collecting the rollout and in ``train()`` (median over
repeats), the matrix-multiply FLOPs of one ``train()`` (forward and backward, counted by
``torch.utils.flop_counter``) and the rate they ran at. The per-agent networks of MACD-RL run on B*N rows
where the MLP runs on B team rows, so the update's arithmetic, not Python overhead, sets the ratio; the last
lines say what the iteration would cost if MACD-RL's products ran at the MLP's own FLOP rate.
"""

from __future__ import annotations

import time

import numpy as np
import torch as th
import yaml
from results_md import benchmark_parser, machine, publish
from torch.utils.flop_counter import FlopCounterMode
from train_throughput import LEGEND, POLICIES, build

from sb3_macd.training import CONFIG_DIR


def timed(model, repeats: int) -> tuple[float, float]:
    """Median seconds per iteration in ``collect_rollouts`` and in ``train``."""
    spent = {"collect_rollouts": [], "train": []}
    for name in spent:
        original = getattr(model, name)

        def wrapper(*args, _original=original, _name=name, **kwargs):
            start = time.perf_counter()
            out = _original(*args, **kwargs)
            spent[_name].append(time.perf_counter() - start)
            return out

        setattr(model, name, wrapper)
    model.learn(model.n_envs * model.n_steps * repeats, reset_num_timesteps=False)
    for name in spent:
        delattr(model, name)  # back to the class's method
    return float(np.median(spent["collect_rollouts"])), float(np.median(spent["train"]))


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    th.set_num_threads(2)
    config = yaml.safe_load((CONFIG_DIR / "navigation_macd.yaml").read_text())
    n_agents = 6
    models = {p: build(p, n_agents, config) for p in POLICIES}
    for model in models.values():
        model.learn(model.n_envs * model.n_steps)  # warm-up; leaves a full rollout buffer
    flops = {}
    for name, model in models.items():
        with FlopCounterMode(display=False) as counter:
            model.train()
        flops[name] = counter.get_total_flops()
    times = {name: timed(model, args.repeats) for name, model in models.items()}

    lines = [
        "## Where the update time goes (`benchmarks/update_cost.py`)",
        "",
        f"Navigation N = {n_agents}, PPO settings of `navigation_macd.yaml` ({config['n_envs']} envs x "
        f"{config['algo_kwargs']['n_steps']} steps, minibatch {config['algo_kwargs']['batch_size']}, "
        f"{config['algo_kwargs']['n_epochs']} epochs), 2 torch threads, median of {args.repeats} iterations, on {machine()}.",
        "Matmul GFLOP: forward + backward matrix products of one `train()`, counted by `torch.utils.flop_counter`.",
        *LEGEND,
        "",
        "| policy | rollout s/iter | update s/iter | update matmul GFLOP | GFLOP vs MLP | achieved GFLOP/s |",
        "|---|---|---|---|---|---|",
    ]
    for name in POLICIES:
        rollout, update = times[name]
        lines.append(
            f"| {name} | {rollout:.3f} | {update:.3f} | {flops[name] / 1e9:.2f} | {flops[name] / flops['mlp']:.1f}x | "
            f"{flops[name] / update / 1e9:.1f} |"
        )
    mlp_iter = sum(times["mlp"])
    mlp_rate = flops["mlp"] / times["mlp"][1]
    lines.append("")
    for name in ("cdn", "cdn-h32", "floor"):
        at_mlp_rate = times[name][0] + flops[name] / mlp_rate
        lines.append(
            f"- {name}: iteration {sum(times[name]):.2f} s vs MLP {mlp_iter:.2f} s ({sum(times[name]) / mlp_iter:.2f}x); "
            f"with its update at the MLP's FLOP rate, {at_mlp_rate:.2f} s ({at_mlp_rate / mlp_iter:.2f}x)."
        )
    budget = 2.5 * mlp_iter - times["cdn"][0]
    lines.append(
        f"- Within 2.5x of the MLP, MACD-RL's update could take at most {budget:.2f} s per iteration (2.5 x the MLP's "
        f"iteration minus MACD-RL's rollout). Without attention and CDN (`none`) the update takes {times['none'][1]:.2f} s, "
        f"with the per-agent networks alone (`floor`) {times['floor'][1]:.2f} s."
    )
    publish("update_cost", lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
