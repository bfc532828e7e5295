"""One throughput change measured alone: the set encoder summed in row buckets against one piece.

    python benchmarks/set_encoder_buckets.py [--repeats 5] [--no-write]

The current design's encoder attends over every entity in range; a batch is cut at the last slot visible
anywhere in it, so most agents' padding cost as much as the entities (at N = 15 the mean agent sees about 6
landmarks, the batch's most crowded one 15). ``sb3_macd.nn.entities.BUCKETS`` sorts the rows by their last
visible slot and cuts each bucket at its own; the result is the same (``tests/test_credit.py``). Here: seconds of
one PPO update (``train()``, forward and backward of every minibatch) of MACD-RL and TRANSFER with the package's
config (``navigation_macd.yaml``'s PPO settings, 32 envs x 128 steps, minibatch 1024) at N = 15 and 29 (8 envs),
1 torch thread, BUCKETS = 1 (one piece, the code before) and 8, interleaved in one process, the median over
``--repeats`` updates of the same rollout. The machine may carry other work: the ratio, measured side by side,
is the figure; the seconds say how loaded it was.
"""

from __future__ import annotations

import os
import time

import numpy as np
import torch as th
import yaml
from results_md import benchmark_parser, machine, publish

import sb3_macd.nn.entities as entities
from sb3_macd import MACDPPO, make_vec_env
from sb3_macd.training import CONFIG_DIR, parse_schedule

SETTINGS = (1, 8)
TEAMS = {15: 32, 29: 8}  # N -> envs


def build(comm: str, n_agents: int, n_envs: int) -> MACDPPO:
    config = yaml.safe_load((CONFIG_DIR / f"navigation_{'macd' if comm == 'cdn' else 'transfer'}.yaml").read_text())
    algo = {k: parse_schedule(v) for k, v in config["algo_kwargs"].items()}
    env = make_vec_env("navigation", n_envs, seed=0, n_agents=n_agents)
    model = MACDPPO("MACDPolicy", env, seed=0, policy_kwargs={**config["policy_kwargs"], "comm": comm}, **algo)
    model.learn(model.n_steps * model.n_envs)  # one rollout and update: warm-up, and a rollout to update on
    return model


def timed_update(model: MACDPPO, buckets: int) -> float:
    entities.BUCKETS = buckets
    state = {k: v.clone() for k, v in model.policy.state_dict().items()}
    start = time.perf_counter()
    model.train()
    seconds = time.perf_counter() - start
    model.policy.load_state_dict(state)  # every timed update starts from the same weights
    return seconds


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    th.set_num_threads(1)
    load = os.getloadavg()[0]  # other work on the machine when the measurement started
    epochs = yaml.safe_load((CONFIG_DIR / "navigation_macd.yaml").read_text())["algo_kwargs"]["n_epochs"]
    rows = []
    for n_agents, n_envs in TEAMS.items():
        for comm, label in (("cdn", "MACD-RL"), ("range", "TRANSFER")):
            model = build(comm, n_agents, n_envs)
            seconds = {b: [] for b in SETTINGS}
            for _ in range(args.repeats):
                for b in SETTINGS:
                    seconds[b].append(timed_update(model, b))
            median = {b: float(np.median(v)) for b, v in seconds.items()}
            rows.append((n_agents, label, median))
            print(n_agents, label, median, flush=True)
    entities.BUCKETS = 8
    lines = [
        "## The set encoder in row buckets: one change alone (`benchmarks/set_encoder_buckets.py`)",
        "",
        f"Seconds of one PPO update (`train()`: {epochs} epochs of the rollout's minibatches, forward and backward), "
        f"navigation, the package's configs, 1 torch thread, median of {args.repeats} updates of one rollout, the two "
        f"settings interleaved in one process; {machine()}; load average {load:.1f} when it started (other work on "
        "the machine slows both settings alike: the ratio is the figure).",
        "",
        "| N (envs) | method | one piece (s) | 8 buckets (s) | speed-up of the update |",
        "|---|---|---|---|---|",
    ]
    for n_agents, label, median in rows:
        lines.append(
            f"| {n_agents} ({TEAMS[n_agents]}) | {label} | {median[1]:.2f} | {median[8]:.2f} | {median[1] / median[8]:.2f}x |"
        )
    publish("set_encoder_buckets", lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
