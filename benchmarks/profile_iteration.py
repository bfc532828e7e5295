"""Where one PPO iteration of MACD-RL spends its time, stage by stage and op by op (issue 25's first step).

    python benchmarks/profile_iteration.py [--threads 1] [--repeats 5] [--no-write]

The current design (every entity in range, per-agent credit), ``navigation_macd.yaml``'s settings (32 envs x
128 steps, minibatch 1024, 4 epochs; 8 envs at N = 29, one minibatch), at N = 6 and 29:

- the iteration: seconds in ``collect_rollouts`` and in ``train()`` (median of ``--repeats`` iterations);
- one minibatch of the update, forward and backward, cut at nested stages: the entity-set encoder alone; the CDN
  (encoder, posterior, VAE decoder and loss, pairwise KL, edges); the feature extractor (CDN, node layer, the
  SCN's hops); the policy (the extractor, actor and critic heads); the minibatch's whole loss (PPO terms, VAE
  loss, the budget). Each stage's own share is its time minus the stage inside it, over the whole (median of
  ``--repeats``, the stages taken in turn); beside it, one minibatch's share of ``train()``;
- the ten aten ops with the most self time in one ``train()`` (``torch.profiler``).

The stages are timed in one process one after another; the machine may carry other work, so the shares, not the
seconds, are the figure (the section records the load average when it started).
"""

from __future__ import annotations

import os
import time
from collections import defaultdict
from collections.abc import Callable

import numpy as np
import torch as th
import yaml
from results_md import benchmark_parser, machine, publish
from torch.profiler import ProfilerActivity, profile
from train_throughput import build
from update_cost import timed

from sb3_macd.training import CONFIG_DIR

TEAMS = (6, 29)
TOP_OPS = 10


def interleaved_seconds(steps: dict[str, Callable[[], th.Tensor]], repeats: int) -> dict[str, float]:
    """Median seconds of each ``step()`` and the backward of the scalar it returns, the steps taken in turn
    ``repeats`` times after a warm-up round (so that the machine's other work slows each of them alike)."""
    times: dict[str, list[float]] = {name: [] for name in steps}
    for _ in range(repeats + 1):
        for name, step in steps.items():
            start = time.perf_counter()
            step().backward()
            times[name].append(time.perf_counter() - start)
    return {name: float(np.median(spent[1:])) for name, spent in times.items()}


def stage_steps(model) -> dict[str, Callable[[], th.Tensor]]:
    """One minibatch's forward (to a scalar) at each nested stage, outermost last."""
    policy = model.policy
    policy.set_training_mode(True)
    batch = model._update_inputs()
    idx = th.randperm(batch.size)[: model.batch_size]
    obs = {key: value[idx] for key, value in batch.data.observations.items()}
    noise = None if batch.noise is None else batch.noise.rows(idx)
    extractor = policy.features_extractor
    cdn = extractor.cdn
    budget = model.comm_budget()

    def cdn_step() -> th.Tensor:
        out = cdn(obs["obs"], obs["comm"], noise=noise)
        return out.hidden.sum() + out.cognition.sum() + out.edges.sum() + out.recon_loss + out.prior_kl

    def policy_step() -> th.Tensor:
        evaluated = policy.evaluate_actions_detailed(obs, batch.actions[idx], noise=noise)
        return evaluated.values.sum() + evaluated.agent_log_prob.sum() + evaluated.agent_entropy.sum()

    return {
        "entity-set encoder": lambda: cdn.encoder(obs["obs"]).sum(),
        "CDN: posterior, VAE decoder and loss, KL, edges": cdn_step,
        "node layer and SCN hops": lambda: extractor.communicate(obs, noise=noise).states.sum(),
        "actor and critic heads": policy_step,
        "PPO and VAE losses, budget": lambda: model._minibatch_loss(batch, idx, 0.2, None, budget, defaultdict(list))[0],
    }


def top_ops(model) -> list[tuple[str, float]]:
    """The ops with the most self CPU time in one ``train()``, as (name, share of the total)."""
    state = {k: v.clone() for k, v in model.policy.state_dict().items()}
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        model.train()
    model.policy.load_state_dict(state)
    events = [e for e in prof.key_averages() if e.key.startswith("aten::")]
    total = sum(e.self_cpu_time_total for e in prof.key_averages())
    events.sort(key=lambda e: e.self_cpu_time_total, reverse=True)
    return [(e.key, e.self_cpu_time_total / total) for e in events[:TOP_OPS]]


def profile_team(n_agents: int, config: dict, repeats: int) -> dict:
    model = build("cdn", n_agents, config)
    model.learn(model.n_envs * model.n_steps)  # warm-up; leaves a full rollout buffer
    rollout, update = timed(model, repeats)
    minibatches = model.n_epochs * -(-model.n_envs * model.n_steps // model.batch_size)
    stages = interleaved_seconds(stage_steps(model), repeats)
    model.policy.optimizer.zero_grad()
    return {"rollout": rollout, "update": update, "minibatch": update / minibatches, "stages": stages,
            "ops": top_ops(model)}  # fmt: skip


def section(results: dict[int, dict], config: dict, threads: int, repeats: int, load: float) -> list[str]:
    algo = config["algo_kwargs"]
    lines = [
        "## Where a PPO iteration of MACD-RL spends its time (`benchmarks/profile_iteration.py`)",
        "",
        f"The current design, `navigation_macd.yaml` ({config['n_envs']} envs, 8 at N=29, x {algo['n_steps']} steps, "
        f"minibatch {algo['batch_size']}, {algo['n_epochs']} epochs), {threads} torch thread(s), median of {repeats}, "
        f"torch {th.__version__}, {machine()}; load average {load:.1f} when it started (the shares are the figure). "
        "Stages: forward and backward of one minibatch cut at nested stages, each stage's own time (its time minus "
        "the stage inside it) as a share of the whole; a share below 0 is noise (a stage that costs next to nothing).",
        "",
        "| N | rollout s / iteration | update s / iteration | rollout share |",
        "|---|---|---|---|",
    ]
    for n, r in results.items():
        lines.append(f"| {n} | {r['rollout']:.2f} | {r['update']:.2f} | {r['rollout'] / (r['rollout'] + r['update']):.0%} |")
    names = list(next(iter(results.values()))["stages"])
    lines += [
        "",
        "| stage of one minibatch: own share of its forward + backward | " + " | ".join(f"N = {n}" for n in results) + " |",
    ]
    lines.append("|---|" + "---|" * len(results))
    own = {}
    for n, r in results.items():
        cumulative = list(r["stages"].values())
        own[n] = [p / cumulative[-1] for p in [cumulative[0], *np.diff(cumulative)]]
    for i, name in enumerate(names):
        lines.append(f"| {name} | " + " | ".join(f"{own[n][i]:.0%}" for n in results) + " |")
    lines.append(
        "| (seconds: the whole forward + backward; one minibatch's share of `train()`, optimizer step included) | "
        + " | ".join(f"{r['stages'][names[-1]]:.3f}; {r['minibatch']:.3f}" for r in results.values())
        + " |"
    )
    lines += ["", f"Top {TOP_OPS} ops of one `train()` by self time (share of the profiled total):", ""]
    lines.append("| rank | " + " | ".join(f"N = {n}" for n in results) + " |")
    lines.append("|---|" + "---|" * len(results))
    for i in range(TOP_OPS):
        cells = [
            f"{r['ops'][i][0].removeprefix('aten::')} {r['ops'][i][1]:.0%}" if i < len(r["ops"]) else ""
            for r in results.values()
        ]
        lines.append(f"| {i + 1} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    load = os.getloadavg()[0]
    config = yaml.safe_load((CONFIG_DIR / "navigation_macd.yaml").read_text())
    results = {n: profile_team(n, config, args.repeats) for n in TEAMS}
    publish("profile_iteration", section(results, config, args.threads, args.repeats, load), not args.no_write, args.check)


if __name__ == "__main__":
    main()
