"""Does replaying the cognitions' noise change how MACD-RL learns? The 7v2 probe against its control.

    python train.py --sweep studies/sweeps/cognition_noise_7v2.yaml --workers 1 --threads 1
    python studies/cognition_noise.py --record     # read the runs (evaluations, TensorBoard), write the record
    python studies/cognition_noise.py [--no-write | --check]    # the section, from the record alone

The probe (``studies/sweeps/cognition_noise_7v2.yaml``) is Table II's 7v2 MACD-RL seed-0 cell again with
``store_cognition_noise=True``, for its first 200k steps: the same start, config and seed. Its control is that
cell itself (``runs/superseded/table2_current/pp7v2_macd_s0``, which ran without the flag; superseded since, its
records in ``studies/records/table2_current_global_clip/``), up to the same steps;
TRANSFER's and no communication's seed-0 cells of 7v2 are beside them for scale. Per run: validation success and
steps every 100k steps (50 episodes, seeds 500,000 + k) and the PPO updates' ``train/approx_kl`` and
``train/clip_fraction`` up to 200k steps. Writes ``studies/records/cognition_noise_7v2.json`` and the
"cognition_noise" section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import json
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from results_md import benchmark_parser, publish, read_tensorboard  # noqa: E402

from sb3_macd.runs import RunDir  # noqa: E402

RECORD = ROOT / "studies" / "records" / "cognition_noise_7v2.json"
UP_TO = 200_000
RUNS = {
    "MACD-RL, cognitions replayed (the probe)": "runs/sweeps/cognition_noise_7v2/pp7v2_replay_macd_s0",
    "MACD-RL, cognitions drawn afresh (the Table II cell)": "runs/superseded/table2_current/pp7v2_macd_s0",
    "TRANSFER (the Table II cell)": "runs/sweeps/table2_current/pp7v2_transfer_s0",
    "no communication (the Table II cell)": "runs/sweeps/table2_current/pp7v2_none_s0",
}
KEYS = ("train/approx_kl", "train/clip_fraction")
#: the 5v2 cells' chosen models every 7v2 cell starts from, run at 7v2 before any training there
STARTS = {method: f"models/wip/probe_starts/pp5v2_{method}_s0.zip" for method in ("macd", "transfer", "none")}
START_EPISODES = 100


def read(run: pathlib.Path) -> dict:
    evaluations = [
        {k: e[k] for k in ("timesteps", "success", "steps")} for e in RunDir(run).evaluations() if e["timesteps"] <= UP_TO
    ]
    scalars = read_tensorboard(run, KEYS)
    updates = {key: [value for step, value in scalars.get(key, []) if step <= UP_TO] for key in KEYS}
    return {"run": str(run.relative_to(ROOT)), "evaluations": evaluations, **updates}


def zero_shot() -> dict[str, dict]:
    """Each start at 7v2 against the evading prey, unchanged, on ``START_EPISODES`` validation episodes."""
    from sb3_macd.seeds import VALIDATION_SEED
    from sb3_macd.training import evaluate_saved_model

    out = {}
    for method, path in STARTS.items():
        result = evaluate_saved_model(ROOT / path, START_EPISODES, VALIDATION_SEED, name=method, n_predators=7,
                                      n_preys=2, prey_policy="evade")[0].summary()  # fmt: skip
        out[method] = {"model": path, "success": result["success_mean"], "steps": result["steps_mean"]}
    return out


def lines(record: dict) -> list[str]:
    out = [
        "## Replaying the cognitions' noise: the 7v2 probe (`studies/cognition_noise.py`)",
        "",
        "Table II's 7v2 MACD-RL seed-0 cell (from its 5v2 cell's chosen model, `predator_prey_macd.yaml`, the evading "
        "prey) again with `store_cognition_noise=True` for its first 200k steps, against the cell itself (which ran "
        "without it) up to the same steps; TRANSFER's and no communication's seed-0 cells beside them. Validation: "
        "50 episodes (seeds 500,000 + k) every 100k steps. One seed: indicative. Why the flag exists: RESULTS "
        '"ratio_at_rest". Record: `studies/records/cognition_noise_7v2.json`.',
        "",
        "| run | at 100k: success / steps | at 200k | PPO updates | approx_kl: median | max | updates above 0.05 "
        "| clip fraction: median |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, row in record["runs"].items():
        at = {e["timesteps"]: e for e in row["evaluations"]}
        cells = [f"{100 * at[s]['success']:.0f}% / {at[s]['steps']:.2f}" if s in at else "-" for s in (100_000, 200_000)]
        kl, clip = np.array(row["train/approx_kl"]), np.array(row["train/clip_fraction"])
        out.append(
            f"| {label} | {cells[0]} | {cells[1]} | {len(kl)} | {np.median(kl):.4f} | {kl.max():.3f} | "
            f"{100 * (kl > 0.05).mean():.0f}% | {np.median(clip):.3f} |"
        )
    starts = record["starts"]
    out += ["", f"The starts, the 5v2 cells' chosen models, unchanged at 7v2 ({START_EPISODES} validation episodes): "
            + ", ".join(f"{m} {s['success']:.0f}% / {s['steps']:.2f}" for m, s in starts.items()) + "."]  # fmt: skip
    return out


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--record", action="store_true", help="read the runs' evaluations and TensorBoard logs")
    args = parser.parse_args()
    if args.record:
        missing = [path for path in RUNS.values() if not (ROOT / path / "tb").is_dir()]
        if missing:
            parser.error(f"--record: {missing[0]} has no TensorBoard logs (run the probe, on the chain's machine)")
        record = {"runs": {label: read(ROOT / path) for label, path in RUNS.items()}, "starts": zero_shot()}
        RECORD.write_text(json.dumps(record, indent=1) + "\n")
    if not RECORD.is_file():
        parser.error(f"no record {RECORD.relative_to(ROOT)}: run with --record first")
    publish("cognition_noise", lines(json.loads(RECORD.read_text())), write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
