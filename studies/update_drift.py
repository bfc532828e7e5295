"""Where MACD-RL's large PPO steps at a new team size come from: the 7v2 probe.

    python studies/update_drift.py --measure [--updates 6]   # the first updates under each variant (~9 min, 1 core)
    python train.py --sweep studies/sweeps/update_drift_7v2.yaml --workers 1 --threads 1    # the 200k-step probes
    python studies/update_drift.py --record      # the probes' evaluations and TensorBoard logs into the record
    python studies/update_drift.py [--no-write | --check]      # the section, from the record alone

Table II's 7v2 MACD-RL seed-0 cell lost its 5v2 start's level at 7v2 (RESULTS "cognition_noise": approx_kl up to
1.0 where TRANSFER's stays below 0.02), with or without the cognitions' noise replayed. ``--measure`` takes the
cell as ``studies/sweeps/update_drift_7v2.yaml`` builds it (the 5v2 cell's chosen model, the cell's config and
seed, cognitions replayed) and runs its first ``--updates`` PPO updates under each variant of ``VARIANTS``,
recording per update: ``train/approx_kl`` (SB3's: the mean over the last epoch's minibatches), the epochs run, the
clip fraction, the gradient norms before clipping (``train/grad_norm``, ``comm/gate_grad_norm``: the map f's), the
share of in-range edges whose keep decision differs from the rollout's in the last epoch's passes (the rollout's
noise replayed: a flip is f's input crossing its threshold), and approx_kl over the agents whose neighbours flipped
and over the others. ``--record`` adds the 200k-step probes (validation every 100k steps, 50 episodes, seeds
500,000 + k; approx_kl per update) beside the Table II cells as the cognition_noise record has them. Writes
``studies/records/update_drift_7v2.json`` and the "update_drift" section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import json
import pathlib
import sys
import tempfile
from typing import NamedTuple

import numpy as np
import torch as th

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from results_md import benchmark_parser, machine, publish  # noqa: E402

from sb3_macd.runs import RunDir  # noqa: E402
from sb3_macd.sweeps.spec import load_sweep  # noqa: E402
from sb3_macd.training.run import prepare_run  # noqa: E402

SPEC = ROOT / "studies" / "sweeps" / "update_drift_7v2.yaml"
RECORD = ROOT / "studies" / "records" / "update_drift_7v2.json"
CONTROLS = ROOT / "studies" / "records" / "cognition_noise_7v2.json"  # the Table II cells' first 200k steps
UP_TO = 200_000
TABLE1 = ROOT / "studies" / "sweeps" / "table1_current.yaml"


class Variant(NamedTuple):
    """A run to measure: a cell of a sweep spec, a change to its algo_kwargs or env_kwargs, its start."""

    method: str
    algo: dict = {}
    env: dict = {}
    cell: str = "pp7v2_targetkl"  #: the Table II cell's recipe (the probe spec's cell, without its target_kl)
    spec: pathlib.Path = SPEC
    start: str | None = None  #: the model whose weights start it; None: the cell's init_from
    updates: int | None = None  #: at most this many updates (navigation's are long)


#: cognitions replayed throughout (store_cognition_noise, as the probe spec sets)
VARIANTS = {
    "MACD-RL, the Table II recipe (cd_coef 0.05)": Variant("macd"),
    "MACD-RL, cd_coef 0.01 (a fifth of the VAE loss)": Variant("macd", {"cd_coef": 0.01}),
    "MACD-RL, cd_coef 0 (no VAE loss)": Variant("macd", {"cd_coef": 0.0}),
    "MACD-RL, target_kl 0.03": Variant("macd", {"target_kl": 0.03}),
    "MACD-RL, no gradient clip (max_grad_norm 1e6)": Variant("macd", {"max_grad_norm": 1e6}),
    "MACD-RL, f clipped on its own (separate_gate_clip)": Variant("macd", {"separate_gate_clip": True}),
    "TRANSFER, the Table II recipe": Variant("transfer"),
    "MACD-RL at 5v2, the team its start was trained at": Variant("macd", env={"n_predators": 5}),
    # navigation's learning rate decays linearly over a cell's budget: here the constant rate it starts a cell with
    "MACD-RL, navigation N=20 (the shipped model, Table I's recipe)": Variant(
        "macd", {"learning_rate": 3e-4}, cell="nav20", spec=TABLE1, start="models/navigation_n20_macd.zip", updates=2),
    # the first nav29 cell's recipe (one global clip; the spec's nav29 cell clips f on its own since)
    "MACD-RL, navigation N=29 (the first nav29 cell's 300k checkpoint, kept fraction held at 0.5)": Variant(
        "macd", {"separate_gate_clip": False, "learning_rate": 3e-4}, cell="nav29", spec=TABLE1,
        start="models/wip/probe_starts/nav29_macd_s0_ckpt300k.zip", updates=2),
}  # fmt: skip
PROBES = {
    "MACD-RL, target_kl 0.03": "runs/sweeps/update_drift_7v2/pp7v2_targetkl_macd_s0",
    "TRANSFER, target_kl 0.03": "runs/sweeps/update_drift_7v2/pp7v2_targetkl_transfer_s0",
    "MACD-RL, f clipped on its own": "runs/sweeps/update_drift_7v2/pp7v2_gateclip_macd_s0",
}


class UpdateRecorder:
    """Wraps a MACDPPO's update to record, per update, what ``--measure`` reports (see the module docstring)."""

    def __init__(self, model) -> None:
        self.model, self.updates = model, []
        policy = model.policy
        self.cdn = getattr(policy.features_extractor, "cdn", None)
        inputs, minibatch, evaluate, train = (model._update_inputs, model._minibatch_loss,
                                              policy.evaluate_actions_detailed, model.train)  # fmt: skip
        state: dict = {}

        def update_inputs():
            batch = inputs()
            state.update(flips=[], kl_flipped=[], kl_other=[], reference=None)
            if self.cdn is not None:  # the rollout's edges: its weights, its eval-mode pass, its noise
                policy.set_training_mode(False)
                with th.no_grad():
                    state["reference"] = policy._run(batch.data.observations, False, noise=batch.noise)[2].edges
                policy.set_training_mode(True)
            return batch

        def evaluate_detailed(obs, actions, noise=None):
            evaluated = evaluate(obs, actions, noise=noise)
            state["edges"] = evaluated.comm.edges.detach()
            return evaluated

        def minibatch_loss(batch, idx, *args):
            loss, log_ratio = minibatch(batch, idx, *args)
            if state["reference"] is not None:
                comm = batch.data.observations["comm"][idx]
                candidates = comm.sum() - comm.diagonal(dim1=1, dim2=2).sum()
                flipped = state["reference"][idx] != state["edges"]
                state["flips"].append(flipped.float().sum().item() / max(candidates.item(), 1.0))
                with th.no_grad():
                    kl = (log_ratio.exp() - 1) - log_ratio  # (B, N): per-agent ratios (agent credit)
                rows = flipped.any(-1)
                state["kl_flipped"].append(kl[rows].mean().item() if rows.any() else float("nan"))
                state["kl_other"].append(kl[~rows].mean().item())
            return loss, log_ratio

        def recorded_train():
            before = model._n_updates
            train()
            values = model.logger.name_to_value
            row = {
                "approx_kl": float(values["train/approx_kl"]),
                "epochs": model._n_updates - before,
                "clip_fraction": float(values["train/clip_fraction"]),
                "grad_norm": float(values["train/grad_norm"]),
            }
            if "comm/gate_grad_norm" in values:
                row["gate_grad_norm"] = float(values["comm/gate_grad_norm"])
            if state["flips"]:
                last = max(1, -(-len(state["flips"]) // row["epochs"]))  # the last epoch's minibatches
                row.update(edge_flips=float(np.mean(state["flips"][-last:])),
                           approx_kl_flipped=float(np.nanmean(state["kl_flipped"][-last:])),
                           approx_kl_other=float(np.mean(state["kl_other"][-last:])))  # fmt: skip
            self.updates.append(row)

        model._update_inputs, model._minibatch_loss = update_inputs, minibatch_loss
        policy.evaluate_actions_detailed, model.train = evaluate_detailed, recorded_train


def first_updates(n_updates: int, only: str | None = None) -> dict[str, list[dict]]:
    """Each variant's first ``n_updates`` updates, from its cell's start, config and seed (``only``: the variants
    whose label contains it)."""
    cells = {}
    for spec in {v.spec for v in VARIANTS.values()}:
        cells.update({(spec, c.name, c.method): c for c in load_sweep(spec, root=tempfile.mkdtemp())[1] if c.seed == 0})
    out = {}
    for label, variant in VARIANTS.items():
        if only is not None and only not in label:
            continue
        cell = cells[variant.spec, variant.cell, variant.method]
        config = cell.config.to_dict()
        config["env_kwargs"] = {**config["env_kwargs"], **variant.env}
        base = {k: v for k, v in config["algo_kwargs"].items() if k != "target_kl"}
        config["algo_kwargs"] = {**base, "store_cognition_noise": True, **variant.algo}
        config["torch_threads"] = 1
        start = ROOT / (variant.start or cell.init_file)
        run = prepare_run(config, pathlib.Path(tempfile.mkdtemp()) / "run", None, start, "cpu", 0, False, False)
        recorder = UpdateRecorder(run.model)
        run.model.learn(min(n_updates, variant.updates or n_updates) * run.model.n_steps * run.model.n_envs)
        out[label] = recorder.updates
        print(label, [round(u["approx_kl"], 3) for u in recorder.updates], flush=True)
    return out


def read_probe(run: pathlib.Path) -> dict:
    """A probe cell's curve and update statistics up to ``UP_TO`` (as the cognition_noise probe's), and its chosen model."""
    sys.path.insert(0, str(ROOT / "studies"))
    from cognition_noise import read  # here, not at the top: tests load this file as a script

    chosen = RunDir(run).sweep_cell()["chosen"]
    return {**read(run), "chosen": {k: chosen[k] for k in ("file", "success", "steps")}}


def _mean(rows: list[dict], key: str) -> float | None:
    values = [r[key] for r in rows if key in r]
    return float(np.nanmean(values)) if values else None


def _fmt(value: float | None, digits: int = 3) -> str:
    return "-" if value is None or not np.isfinite(value) else f"{value:.{digits}f}"


def lines(record: dict) -> list[str]:
    first = record["first_updates"]
    n = max(len(rows) for rows in first.values())
    out = [
        "## Where MACD-RL's large update steps come from (`studies/update_drift.py`)",
        "",
        "Table II's 7v2 seed-0 cell from its 5v2 start (`studies/sweeps/update_drift_7v2.yaml`: the cell's config "
        "and seed, the evading prey, cognitions replayed), its first "
        f"{n} PPO updates (4,096 steps each) under each variant. approx_kl is SB3's (the mean over the last epoch's "
        "minibatches, 10 epochs unless target_kl stops them); flips: the share of in-range edges whose keep decision "
        "differs from the rollout's in the last epoch (the rollout's noise replayed); gradient norms: the mean over "
        "the update's minibatches of the policy's whole gradient and of f's (its threshold and slope), before "
        "`max_grad_norm` 0.5 clips them. The navigation rows are Table I's cells instead (their configs, 4 epochs, "
        "the learning rate held at 3e-4, where a cell starts its linear decay; 2 updates). "
        f"{record.get('machine', '')}. Record: `studies/records/update_drift_7v2.json`.",
        "",
        "| variant | approx_kl per update | max | epochs run | gradient norm before clipping | f's part of it "
        "| edge flips | approx_kl: agents whose neighbours flipped | the others |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, rows in first.items():
        kl = [r["approx_kl"] for r in rows]
        means = [
            _fmt(_mean(rows, key), digits)
            for key, digits in (("grad_norm", 2), ("gate_grad_norm", 2), ("edge_flips", 4), ("approx_kl_flipped", 3),
                                ("approx_kl_other", 3))
        ]  # fmt: skip
        epochs = " ".join(str(r["epochs"]) for r in rows)
        out.append(f"| {label} | {' '.join(f'{v:.3f}' for v in kl)} | {max(kl):.3f} | {epochs} | {' | '.join(means)} |")
    runs = record.get("runs", {})
    if runs:
        out += [
            "",
            "The 200k-step probes (`studies/sweeps/update_drift_7v2.yaml`, the same start, config and seed as the "
            "Table II cell) beside the cognition_noise probe and the Table II cells up to the same steps (their "
            "values from the cognition_noise record). Validation: 50 episodes (seeds 500,000 + k) every 100k steps; "
            "the chosen model: the sweep's checkpoint rule on 300 validation episodes. One seed: indicative.",
            "",
            "| run | at 100k: success / steps | at 200k | chosen at 200k on 300 validation episodes | PPO updates | "
            "approx_kl: median | max | updates above 0.05 |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for label, row in runs.items():
            at = {e["timesteps"]: e for e in row["evaluations"]}
            cells = [f"{100 * at[s]['success']:.0f}% / {at[s]['steps']:.2f}" if s in at else "-" for s in (100_000, UP_TO)]
            kl = np.array(row["train/approx_kl"])
            chosen = row.get("chosen")
            pick = f"{100 * chosen['success']:.1f}% / {chosen['steps']:.2f}" if chosen else "-"
            out.append(f"| {label} | {cells[0]} | {cells[1]} | {pick} | {len(kl)} | {np.median(kl):.4f} | "
                       f"{kl.max():.3f} | {100 * (kl > 0.05).mean():.0f}% |")  # fmt: skip
    return out


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--measure", action="store_true", help="run each variant's first updates (compute)")
    parser.add_argument("--updates", type=int, default=6, help="updates per variant with --measure")
    parser.add_argument("--only", help="with --measure: only the variants whose label contains this (the rest kept)")
    parser.add_argument("--record", action="store_true", help="read the probe runs' evaluations and TensorBoard logs")
    args = parser.parse_args()
    if args.updates < 1:
        parser.error(f"--updates must be >= 1, got {args.updates}")
    if args.record:
        missing = [path for path in PROBES.values() if not (ROOT / path / "tb").is_dir()]
        if missing:
            parser.error(f"--record: {missing[0]} has no TensorBoard logs (run the probe first)")
    record = json.loads(RECORD.read_text()) if RECORD.is_file() else {}
    if args.measure:
        th.set_num_threads(1)
        measured = first_updates(args.updates, args.only)
        if not measured:
            parser.error(f"--only {args.only!r} names no variant; variants: {list(VARIANTS)}")
        # the record's order is VARIANTS'; variants not measured now keep their rows
        rows = {**record.get("first_updates", {}), **measured}
        record.update(first_updates={k: rows[k] for k in VARIANTS if k in rows}, machine=machine())
    if args.record:
        controls = json.loads(CONTROLS.read_text())["runs"]
        renamed = {
            "MACD-RL, cognitions replayed (the probe)": "MACD-RL, cognitions replayed, one global clip (RESULTS "
            '"cognition_noise")',
            "MACD-RL, cognitions drawn afresh (the Table II cell)": "MACD-RL, the Table II cell (one global clip)",
        }
        record["runs"] = {
            **{label: read_probe(ROOT / path) for label, path in PROBES.items()},
            **{renamed.get(label, label): row for label, row in controls.items()},
        }
    if args.measure or args.record:
        RECORD.write_text(json.dumps(record, indent=1) + "\n")
    if "first_updates" not in record:
        parser.error(f"no record {RECORD.relative_to(ROOT)}: run with --measure first")
    publish("update_drift", lines(record), write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
