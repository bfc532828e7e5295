"""A peer, side by side: BenchMARL's MAPPO (MLP and GATv2 GNN) beside MACD-RL and TRANSFER, training env-steps/s.

    pip install torch==2.13.0 -e ".[peer]"     # BenchMARL, VMAS, TorchRL, PyG (not in the core install)
    python benchmarks/peer.py                  # measure; writes benchmarks/records/peer.json and the section
    python benchmarks/peer.py --report --check # the section from the stored record (CI)

One process, 2 torch threads, CPU, at N = 6 and 29, the same batch for everyone: 32 envs (8 at N=29) x 128 steps,
minibatch 1024, the epochs of ``navigation_macd.yaml``; hidden width 64. Ours: ``MACDPPO`` with ``comm="cdn"``
(MACD-RL) and ``"range"`` (TRANSFER) on navigation, one ``learn()`` of one PPO iteration at a time, interleaved.
The peer: BenchMARL's MAPPO on VMAS ``simple_spread`` (N agents, N landmarks, discrete actions, the same episode
length), with a shared-parameter actor that is an MLP (64, 64) or a GNN: GATv2 over the agents within
communication range 1.5 (``topology="from_pos"``), then an MLP (64); its critic is MAPPO's centralised MLP (64, 64).
A BenchMARL iteration is timed from one collected batch to the next (training, then collection), over
``--repeats`` iterations after a warm-up one, in one block per model. Frames are env steps, as our env-steps.

The BenchMARL side is ``benchmarks/peer_benchmarl.py`` (imported only here, so the rest needs none of it).
"""

from __future__ import annotations

import json
import os
import pathlib
import tempfile
import time

import numpy as np
import torch as th
import yaml
from results_md import benchmark_parser, machine, publish
from train_throughput import build

from sb3_macd.extras import MissingExtraError, require
from sb3_macd.training import CONFIG_DIR

RECORD = pathlib.Path(__file__).parent / "records" / "peer.json"
OURS = {"cdn": "MACD-RL", "range": "TRANSFER"}
PEERS = {"mlp": "BenchMARL MAPPO, MLP", "gnn": "BenchMARL MAPPO, GATv2 GNN"}
TEAMS = (6, 29)


def measure(repeats: int) -> dict:
    """Env-steps per second of every configuration, in one process."""
    config = yaml.safe_load((CONFIG_DIR / "navigation_macd.yaml").read_text())
    epochs = int(config["algo_kwargs"]["n_epochs"])
    fps: dict[str, list[float]] = {f"{p}@{n}": [] for n in TEAMS for p in [*OURS, *PEERS]}
    ours = {(p, n): build(p, n, config) for n in TEAMS for p in OURS}
    for model in ours.values():
        model.learn(model.n_envs * model.n_steps)  # warm-up
    for _ in range(repeats):
        for (policy, n), model in ours.items():
            steps = model.n_envs * model.n_steps
            start = time.perf_counter()
            model.learn(steps, reset_num_timesteps=False)
            fps[f"{policy}@{n}"].append(steps / (time.perf_counter() - start))
    import peer_benchmarl  # BenchMARL, VMAS, TorchRL, PyG: the [peer] extra

    with tempfile.TemporaryDirectory() as folder:
        for n in TEAMS:
            for peer in PEERS:
                experiment, timer, frames = peer_benchmarl.experiment(peer, n, epochs, repeats + 2, folder)
                experiment.run()
                fps[f"{peer}@{n}"] = [frames / float(d) for d in np.diff(timer.stamps)[1:]]
    return {
        "machine": machine(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "torch_threads": th.get_num_threads(),
        "repeats": repeats,
        "epochs": epochs,
        "fps": fps,
    }


def section(record: dict) -> list[str]:
    med = {key: float(np.median(values)) for key, values in record["fps"].items()}
    lines = [
        "## A peer, side by side: BenchMARL's MAPPO (`benchmarks/peer.py`)",
        "",
        f"Training env-steps per second (rollouts and updates), {record['torch_threads']} torch threads, CPU, one "
        f"process on {record['machine']} (load average {record['load_average'][0]} when it ended); median of "
        f"{record['repeats']} iterations after a warm-up. The same batch everywhere: 32 envs (8 at N=29) x 128 "
        f"steps, minibatch 1024, {record['epochs']} epochs, hidden width 64. Ours on navigation; BenchMARL 1.5 "
        "MAPPO on VMAS simple_spread (N agents, N landmarks, discrete actions, 50-step episodes), its actor an MLP "
        "(64, 64) or GATv2 over the agents within 1.5 then an MLP (64), its critic MAPPO's centralised MLP.",
        "",
        "| N | " + " | ".join([*OURS.values(), *PEERS.values()]) + " | MACD-RL / GNN | MACD-RL / MLP | TRANSFER / GNN |",
        "|---|" + "---|" * (len(OURS) + len(PEERS)) + "---|---|---|",
    ]
    for n in TEAMS:
        row = [f"{med[f'{p}@{n}']:,.0f}" for p in [*OURS, *PEERS]]
        ratios = [med[f"cdn@{n}"] / med[f"gnn@{n}"], med[f"cdn@{n}"] / med[f"mlp@{n}"], med[f"range@{n}"] / med[f"gnn@{n}"]]
        lines.append(f"| {n} | " + " | ".join(row) + "".join(f" | {r:.1f}x" for r in ratios) + " |")
    return lines


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--report", action="store_true", help="write the section from benchmarks/records/peer.json")
    parser.add_argument("--repeats", type=int, default=5, help="timed iterations per configuration (median)")
    parser.add_argument("--quick", action="store_true", help="one timed iteration each, nothing written")
    args = parser.parse_args()
    if args.report:
        if not RECORD.is_file():
            parser.error(f"{RECORD} not found: run benchmarks/peer.py without --report first")
        record = json.loads(RECORD.read_text())
    else:
        try:
            for module in ("benchmarl", "vmas", "torchrl", "torch_geometric"):
                require(module, "peer")
        except MissingExtraError as error:
            parser.error(str(error))
        th.set_num_threads(2)
        record = measure(1 if args.quick else args.repeats)
        if not args.quick and not args.check:
            RECORD.parent.mkdir(parents=True, exist_ok=True)
            RECORD.write_text(json.dumps(record, indent=1))
    publish("peer", section(record), write=not (args.no_write or args.quick), check=args.check)


if __name__ == "__main__":
    main()
