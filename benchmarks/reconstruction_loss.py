"""One throughput change measured alone: the VAE's masked reconstruction loss as one weighted sum.

    python benchmarks/reconstruction_loss.py [--repeats 5] [--no-write]

``sb3_macd.nn.entities.masked_reconstruction_loss`` sliced the reconstruction per entity kind; each slice's
backward filled and copied a tensor the size of the whole observation (``aten::fill_`` over ``(1024, N, D)`` was
the largest fill of a MACD-RL update at N = 15). It is now one weighted sum whose weights come from the flags (the
same loss and gradient: ``tests/test_nn.py``). Here: seconds of one PPO update of MACD-RL (the only method with a
VAE) with the package's config at N = 15 (32 envs) and 29 (8 envs), 1 torch thread, the slicing version (kept
below as the reference) and the weighted one interleaved in one process, the median over ``--repeats`` updates of
the same rollout. The ratio, measured side by side, is the figure; the seconds say how loaded the machine was.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import torch as th
import yaml
from results_md import benchmark_parser, machine, publish
from set_encoder_buckets import TEAMS, build, timed_update

import sb3_macd.nn.cdn as cdn
from sb3_macd.nn.entities import BUCKETS, masked_reconstruction_loss
from sb3_macd.training import CONFIG_DIR


def sliced_reconstruction_loss(recon: th.Tensor, obs: th.Tensor, layout: dict[str, Any]) -> th.Tensor:
    """The loss as it was computed before (per-kind slices of ``recon``)."""
    own = int(layout["own"])
    loss = (recon[..., :own] - obs[..., :own]).pow(2).sum(-1)
    offset = own
    for _, width, slots in layout["kinds"]:
        end = offset + width * slots
        target = obs[..., offset:end].unflatten(-1, (slots, width))
        error = (recon[..., offset:end].unflatten(-1, (slots, width)) - target).pow(2).sum(-1)
        visible = (target[..., -1] > 0).to(obs.dtype)
        loss = loss + (error * visible).sum(-1) / visible.sum(-1).clamp_min(1.0)
        offset = end
    return loss.mean()


SETTINGS = {"sliced": sliced_reconstruction_loss, "weighted": masked_reconstruction_loss}


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    th.set_num_threads(1)
    load = os.getloadavg()[0]
    epochs = yaml.safe_load((CONFIG_DIR / "navigation_macd.yaml").read_text())["algo_kwargs"]["n_epochs"]
    rows = []
    for n_agents, n_envs in TEAMS.items():
        model = build("cdn", n_agents, n_envs)
        seconds: dict[str, list[float]] = {name: [] for name in SETTINGS}
        for _ in range(args.repeats):
            for name, loss in SETTINGS.items():
                cdn.masked_reconstruction_loss = loss
                seconds[name].append(timed_update(model, BUCKETS))
        cdn.masked_reconstruction_loss = masked_reconstruction_loss
        rows.append((n_agents, {name: float(np.median(v)) for name, v in seconds.items()}))
        print(rows[-1], flush=True)
    lines = [
        "## The reconstruction loss as one weighted sum: one change alone (`benchmarks/reconstruction_loss.py`)",
        "",
        f"Seconds of one MACD-RL PPO update (`train()`: {epochs} epochs of the rollout's minibatches, forward and "
        f"backward), navigation, the package's config, 1 torch thread, median of {args.repeats} updates of one "
        f"rollout, the two versions interleaved in one process; {machine()}; load average {load:.1f} when it started "
        "(other work on the machine slows both alike: the ratio is the figure).",
        "",
        "| N (envs) | sliced (s) | weighted (s) | speed-up of the update |",
        "|---|---|---|---|",
    ]
    for n_agents, median in rows:
        ratio = median["sliced"] / median["weighted"]
        lines.append(f"| {n_agents} ({TEAMS[n_agents]}) | {median['sliced']:.2f} | {median['weighted']:.2f} | {ratio:.2f}x |")
    publish("reconstruction_loss", lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
