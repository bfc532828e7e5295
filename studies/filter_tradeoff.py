"""The cognition-difference filter: what each variant keeps, and what that costs or gains (issue: filter must filter).

One run trains one (scenario, setting) cell and evaluates it; ``--report`` writes the tables to RESULTS.md::

    python studies/filter_tradeoff.py --cell nav6 mono_target50      # train + evaluate one cell
    python studies/filter_tradeoff.py --cell scratch legacy          # today's recipe from scratch (diagnosis)
    python studies/filter_tradeoff.py --report                       # sections filter_tradeoff, filter_diagnosis

Scenarios. ``nav6`` and ``nav15``: navigation at N = 6 and 15 with the second-stage config
(``navigation_<method>_finetune.yaml``), warm-started from the N=6 model of the method's family shipped before
the filter existed (``studies/records/filter/start/``: MACD-RL variants from ``navigation_n6_macd.zip``, TRANSFER and
``none`` from ``navigation_n6_transfer.zip``). ``pp5v2``: predator-prey 5v2 with ``predator_prey_<method>.yaml``,
warm-started from the 3v1 models shipped then.
``scratch``: navigation N=6 from scratch with ``navigation_macd.yaml`` (curriculum 3 -> 6), for the diagnosis.
A warm start from a model with the unconstrained f leaves a monotone f at its initialisation (the rest is copied).

Every cell of a scenario has the same budget, seed, config and checkpoint rule (the final model), and is
evaluated on the 100 evaluation episodes of ``evaluate.py`` (seeds 1,000,000 + k, deterministic), with messages
per agent per step. The training curve of the filter (TensorBoard ``comm/*``) is stored beside the result.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))  # results_md

from results_md import machine, publish, read_tensorboard  # noqa: E402

from sb3_macd.evaluation import HIGHER_IS_BETTER, METRICS, EpisodeResults, run_episodes, welch_mark  # noqa: E402
from sb3_macd.runs import RunDir  # noqa: E402
from sb3_macd.seeds import VALIDATION_SEED  # noqa: E402
from sb3_macd.training import TrainConfig, load_config, train  # noqa: E402

OUT = ROOT / "runs" / "filter_tradeoff"
STORE = ROOT / "studies" / "records" / "filter"
#: the warm starts: the models shipped before the filter existed (commit a259f48), kept so that every cell starts
#: from the same weights whatever models/ holds now
START = STORE / "start"

#: name -> (method, policy_kwargs, algo_kwargs) on top of the scenario's config and of NO_FILTER_COST
MONO = {"edge_fn": "monotone", "kl_norm": True}
LEGACY = {"edge_fn": "mlp", "kl_norm": False}
#: every MACD-RL cell starts from these (the shipped configs hold the chosen default, target 0.4)
NO_FILTER_COST = {"target_kept_fraction": None, "target_messages": None, "comm_coef": 0.0, "lagrange_lr": 0.5,
                  "cost_through_kl": False}  # fmt: skip
#: the first cells ran before the update reused the rollout's edge noise (store_edge_noise=False)
RESAMPLED = {"store_edge_noise": False}
SETTINGS: dict[str, tuple[str, dict, dict]] = {
    "transfer": ("transfer", {}, {}),
    "none": ("none", {}, {}),
    "legacy": ("macd", LEGACY, {}),
    "mono": ("macd", MONO, {}),
    "mono_cost": ("macd", MONO, {"comm_coef": 0.1}),
    "mono_target50_fast": ("macd", MONO, {"target_kept_fraction": 0.5}),
    "mono_target40_fast": ("macd", MONO, {"target_kept_fraction": 0.4}),
    # ablations: edges resampled in the update, and the cost's gradient through the KL into the cognitions
    "mono_target40_fast_resample": ("macd", MONO, {"target_kept_fraction": 0.4, **RESAMPLED}),
    "mono_target40_fast_enc": ("macd", MONO, {"target_kept_fraction": 0.4, "cost_through_kl": True, **RESAMPLED}),
    "mono_target50_enc": (
        "macd",
        MONO,
        {"target_kept_fraction": 0.5, "lagrange_lr": 0.05, "cost_through_kl": True, **RESAMPLED},
    ),
    "mono_target50_tau": ("macd", MONO, {"target_kept_fraction": 0.5, "tau_final": 0.3}),
    # TRANSFER has no filter to search: as many training seeds as MACD-RL has filter settings (the same search)
    "transfer_s1": ("transfer", {}, {}),
    "transfer_s2": ("transfer", {}, {}),
}
#: the training seed of a setting (0 unless named here)
SEED = {"transfer_s1": 1, "transfer_s2": 2}

#: name -> (env, env_kwargs, config name pattern, warm-start pattern or None, timesteps)
CURRENT_START = "models/wip/current_n6/navigation_n6_{m}.zip"
SCENARIOS: dict[str, tuple[str, dict, str, str | None, int]] = {
    "nav6": ("navigation", {"n_agents": 6}, "navigation_{m}_finetune.yaml", "navigation_n6_{m}.zip", 300_000),
    "nav15": ("navigation", {"n_agents": 15}, "navigation_{m}_finetune.yaml", "navigation_n6_{m}.zip", 200_000),
    "nav15_400k": ("navigation", {"n_agents": 15}, "navigation_{m}_finetune.yaml", "navigation_n6_{m}.zip", 400_000),
    "pp5v2": (
        "predator_prey",
        {"n_predators": 5, "n_preys": 2},
        "predator_prey_{m}.yaml",
        "predator_prey_3v1_{m}.zip",
        300_000,
    ),
    # the stage-1 config as it was for the diagnosis (before the recipe study changed configs/navigation_macd.yaml)
    "scratch": ("navigation", {"n_agents": 6}, "../sweeps/recipe_n6/navigation_{m}.yaml", None, 1_000_000),
    # the rerun on validation, with the current design (every entity in range, per-agent credit): today's configs,
    # from the current design's N=6 models (a path with a folder is from the repository's root)
    "nav6_current": ("navigation", {"n_agents": 6}, "navigation_{m}_finetune.yaml", CURRENT_START, 300_000),
    "nav15_current": ("navigation", {"n_agents": 15}, "navigation_{m}_finetune.yaml", CURRENT_START, 200_000),
}
#: the rerun's cells per scenario: the filter's three settings for MACD-RL (none, budget 0.5, budget 0.4) against
#: three TRANSFER seeds, so that both methods get three trials of the same budget
VALIDATION_CELLS = {
    name: ["transfer", "transfer_s1", "transfer_s2", "mono", "mono_target50_fast", "mono_target40_fast"]
    for name in ("nav6_current", "nav15_current")
}
TB_KEYS = (
    "comm/kept_edge_fraction",
    "comm/expected_kept_fraction",
    "comm/kl_in_range_mean",
    "comm/kl_in_range_median",
    "comm/lagrange_multiplier",
    "train/cd_kl",
)


def family(method: str) -> str:
    """The shipped model and config a method starts from: MACD-RL's own, or TRANSFER's for the others."""
    return "macd" if method == "macd" else "transfer"


def cell_config(scenario: str, setting: str, timesteps: int | None, threads: int) -> tuple[TrainConfig, pathlib.Path | None]:
    env, env_kwargs, config_name, init_name, default_steps = SCENARIOS[scenario]
    method, policy_kwargs, algo_kwargs = SETTINGS[setting]
    config = load_config(ROOT / "sb3_macd" / "configs" / config_name.format(m=family(method)))
    steps = int(timesteps or default_steps)
    settings = {
        "method": method, "env": env, "env_kwargs": env_kwargs, "policy_kwargs": policy_kwargs,
        "algo_kwargs": {**(NO_FILTER_COST if method == "macd" else {}), **algo_kwargs},
        "total_timesteps": steps, "eval_freq": steps // 4, "checkpoint_freq": steps // 4, "torch_threads": threads,
        "seed": SEED.get(setting, 0),
    }  # fmt: skip
    if init_name is not None:
        settings["curriculum"] = None
    init = None
    if init_name:
        init = (ROOT if "/" in init_name else START) / init_name.format(m=family(method))
    return config.override(settings), init


#: cognition differences at which f's margin is reported
PROFILE_KL = (0.0, 0.01, 0.1, 1.0, 10.0, 1000.0)


def edge_map_profile(model) -> dict | None:
    """f's keep-minus-drop margin at fixed KLs, P(keep) = sigmoid(margin) and the straight-through gradient
    factor d sigmoid / d margin = p (1 - p) there: how hard the filter can still learn to drop an edge."""
    import torch as th

    if model.policy.comm_mode != "cdn":
        return None
    cdn = model.policy.features_extractor.cdn.eval()
    with th.no_grad():
        kl = th.tensor(PROFILE_KL).reshape(1, 1, -1)
        margin = cdn.edge_fn(cdn.edge_input(kl, th.ones(1, 1, 1))).flatten()
    p = th.sigmoid(margin)
    return {
        "kl": list(PROFILE_KL),
        "margin": [round(float(m), 3) for m in margin],
        "p_keep": [round(float(v), 6) for v in p],
        "st_gradient": [float(f"{float(v):.3g}") for v in p * (1 - p)],
        "kl_scale": float(cdn.kl_scale) if cdn.kl_norm else None,
    }


#: the rerun's episodes: validation seeds, which may choose (the first run's 100 evaluation episodes may not)
VALIDATION_EPISODES = 300
#: where the rerun's records go (the first run's stay in STORE, labelled as scored on evaluation seeds)
VALIDATION_STORE = STORE / "validation"


def run_cell(scenario: str, setting: str, timesteps: int | None, threads: int) -> dict:
    """Train one cell (or reuse its finished run) and score its final model on the validation episodes."""
    config, init = cell_config(scenario, setting, timesteps, threads)
    run_dir = OUT / "validation" / f"{scenario}_{setting}"
    final = RunDir(run_dir).model_file
    if final.is_file():  # trained already: evaluate only
        record = RunDir(run_dir).training()
        minutes = record["wall_time_min"]
        config = config.override({"total_timesteps": record["timesteps"]})
    elif run_dir.exists():
        raise SystemExit(f"{run_dir} holds an unfinished run: remove it to rerun this cell")
    else:
        started = time.time()
        final = train(config, run_dir, init_from=init, progress=False)
        minutes = (time.time() - started) / 60
    from sb3_macd.ppo import MACDPPO

    model = MACDPPO.load(final, device="cpu")
    name = f"{scenario}_{setting}"
    result = run_episodes(model, config.env, config.env_kwargs, VALIDATION_EPISODES, seed=VALIDATION_SEED, name=name)
    record = {
        "seeds": f"validation ({VALIDATION_SEED} + k, {VALIDATION_EPISODES} episodes)",
        "scenario": scenario,
        "setting": setting,
        "method": config.method,
        "timesteps": config.total_timesteps,
        "init_from": init.name if init else None,
        "wall_min": round(minutes, 1),
        "threads": threads,
        "machine": machine(),
        "summary": result.summary(),
        "episodes": result.to_json()["episodes"],
        "curves": read_tensorboard(run_dir, TB_KEYS),
        "edge_map": edge_map_profile(model),
    }
    VALIDATION_STORE.mkdir(parents=True, exist_ok=True)
    (VALIDATION_STORE / f"{scenario}_{setting}.json").write_text(json.dumps(record))
    print(json.dumps({k: record[k] for k in ("scenario", "setting", "wall_min", "summary")}, indent=1))
    return record


def load_records(store: pathlib.Path = STORE) -> dict[tuple[str, str], dict]:
    return {(r["scenario"], r["setting"]): r for r in (json.loads(p.read_text()) for p in sorted(store.glob("*.json")))}


def as_results(record: dict) -> EpisodeResults:
    return EpisodeResults.from_json(record, name=record["setting"])


SETTINGS_TEXT = [
    "Settings: `legacy` = the unconstrained f of the first shipped models; `mono` = f non-increasing in the KL,",
    "learned threshold and slope, on the normalised KL; `_cost` adds `comm_coef` 0.1; `_target50_fast`/`_target40_fast`",
    "hold the expected kept fraction at 0.5/0.4 with a Lagrange multiplier (`lagrange_lr` 0.5). Ablations: `_resample`",
    "draws new edges in the update instead of reusing the rollout's (`store_edge_noise=False`); `_enc` also lets the",
    "cost's gradient reach the cognitions through the KL (`cost_through_kl=True`); `mono_target50_enc` is that with",
    "`lagrange_lr` 0.05.",
]


def tradeoff_lines(records: dict[tuple[str, str], dict]) -> list[str]:
    """The first run (the first design), scored on evaluation seeds: kept, labelled, choosing nothing now."""
    lines = [
        "## The filter's trade-off (`studies/filter_tradeoff.py`)",
        "",
        "**The first design, scored on evaluation seeds, which may not choose.** The default filter was picked from",
        "these scores before that rule; the rerun on validation episodes with the current design (next section, as",
        "its cells finish) is what chooses. Each cell: one run of the setting from the same warm start, seed and",
        "config, then the final model on the 100 evaluation episodes of `evaluate.py` (seeds 1,000,000 + k,",
        "deterministic). Messages and candidates are per agent per step (self excluded); kept = messages /",
        "candidates. t-test: Welch, 5%, against `transfer` of the same scenario, in the order success/steps/reward.",
        *SETTINGS_TEXT,
        "Default then: `mono_target40_fast`, in every MACD-RL config but the N=6 navigation fine-tuning one, which",
        "has no budget (`mono`: as few edges in fewer steps; models/README.md).",
        "",
    ]
    scenarios = {name: list(SETTINGS) for name in ("nav6", "nav15", "nav15_400k", "pp5v2")}
    return lines + table_lines(records, scenarios) + verdict_lines(records)


def validation_lines(records: dict[tuple[str, str], dict]) -> list[str]:
    """The rerun with the current design, on validation episodes, and the choice it makes."""
    lines = [
        "## The filter's trade-off on validation episodes, current design (`studies/filter_tradeoff.py --rerun`)",
        "",
        "The current design (every entity in range, per-agent credit), today's fine-tuning configs, from the current",
        "design's N=6 models (`models/wip/current_n6`). Each cell: one run, then its final model on",
        f"{VALIDATION_EPISODES} validation episodes (seeds {VALIDATION_SEED:,} + k, deterministic), which may choose.",
        "MACD-RL gets three filter settings (`mono`: no budget; `mono_target50_fast`, `mono_target40_fast`: the kept",
        "fraction held at 0.5 / 0.4); TRANSFER, which has no filter, gets three training seeds (`transfer`,",
        "`transfer_s1`, `transfer_s2`): three trials of the same budget each. t-test: Welch, 5%, against `transfer`",
        "(seed 0). The rule, fixed before any cell ran: at N=15 the MACD-RL setting with the highest validation",
        "success (ties: fewer steps) among those that keep at most half of the in-range edges becomes the default.",
        "",
    ]
    lines += table_lines(records, VALIDATION_CELLS)
    lines += same_run_lines(records)
    scored = [(setting, r["summary"]) for (scenario, setting), r in records.items() if scenario == "nav15_current"]
    eligible = [(k, s) for k, s in scored if SETTINGS[k][0] == "macd" and s["kept_fraction"] <= 0.5]
    if len(scored) == len(VALIDATION_CELLS["nav15_current"]) and eligible:
        best = max(eligible, key=lambda item: (item[1]["success_mean"], -item[1]["steps_mean"]))
        name, summary = best
        lines += [
            f"**Chosen on validation: `{name}`** ({summary['success_mean']:.0f}% success, "
            f"{summary['steps_mean']:.2f} steps, kept {summary['kept_fraction']:.2f} at N=15). Followed through: "
            f"MACDPPO's default and the MACD-RL configs set `target_kept_fraction` to "
            f"`{json.dumps(SETTINGS[name][2].get('target_kept_fraction'))}`, and the current design's chains "
            "(`studies/sweeps/table1_current.yaml`, `table2_current.yaml`) run it; the Table I chain's first MACD-RL "
            "N=15 cell, trained before this choice with 0.4, is kept as a labelled record "
            '(`studies/records/table1_current_target40/`, RESULTS "table1_current").',
            "",
        ]
    else:
        lines += ["Not chosen yet: the N=15 cells are not all finished.", ""]
    return lines


def same_run_lines(records: dict[tuple[str, str], dict]) -> list[str]:
    """Cells of one scenario whose validation episodes are identical: a budget whose target the kept fraction
    stays under never moves its multiplier off 0, so that run is the no-budget run (same seed, same start)."""
    lines, seen = [], {}
    for (scenario, setting), record in records.items():
        key = (scenario, json.dumps(record["episodes"], sort_keys=True))
        if key in seen:
            kept, target = record["summary"]["kept_fraction"], SETTINGS[setting][2].get("target_kept_fraction")
            why = (
                f"its expected kept fraction in training stayed under its target ({target}; {kept:.2f} on these "
                "episodes), so its multiplier never left 0 and it was the same run"
                if target is not None and kept < target
                else "not explained by a budget: a defect to find before these cells choose anything"
            )
            lines.append(f"- {scenario}: `{setting}` played exactly `{seen[key]}`'s episodes: {why}.")
        else:
            seen[key] = setting
    return [*lines, ""] if lines else []


def table_lines(records: dict[tuple[str, str], dict], scenarios: dict[str, list[str]]) -> list[str]:
    """One table per scenario: each setting's scores, messages and marks against ``transfer``."""
    lines = []
    for scenario, settings in scenarios.items():
        cells = {s: r for (sc, s), r in records.items() if sc == scenario}
        if not cells:
            continue
        any_cell = next(iter(cells.values()))
        env, env_kwargs, config_name, init_name, _ = SCENARIOS[scenario]
        lines += [
            f"**{scenario}** ({env} {env_kwargs}; {any_cell['timesteps']:,} steps per cell from "
            f"`{init_name.format(m='<family>')}`, config `{config_name.format(m='<family>')}`; "
            f"{any_cell['threads']} torch thread(s) per run, two runs side by side on {any_cell['machine']})",
            "",
            "| setting | success % | steps | reward | messages | candidates | kept | t-test vs transfer | wall min |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        base = as_results(cells["transfer"]) if "transfer" in cells else None
        for setting in (s for s in settings if s in cells):
            r = cells[setting]
            s = r["summary"]
            mark = "base"
            if base is not None and setting != "transfer":
                res = as_results(r)
                mark = " ".join(welch_mark(getattr(res, m), getattr(base, m), HIGHER_IS_BETTER[m]) for m in METRICS)
            lines.append(
                f"| {setting} | {s['success_mean']:.0f} | {s['steps_mean']:.2f} | {s['reward_mean']:.3f} "
                f"| {s['messages_mean']:.2f} | {s['candidates_mean']:.2f} | {s['kept_fraction']:.2f} | {mark} "
                f"| {r['wall_min']} |"
            )
        lines.append("")
    return lines


DEFAULT = "mono_target40_fast"
#: the runs whose filter curves the diagnosis shows
DIAGNOSED = [
    ("scratch", "legacy"),
    ("nav6", "legacy"),
    ("nav6", DEFAULT),
    ("nav15", DEFAULT),
    ("nav15", "mono_target40_fast_resample"),
    ("nav15", "mono_target40_fast_enc"),
    ("pp5v2", DEFAULT),
]


def verdict_lines(records: dict[tuple[str, str], dict]) -> list[str]:
    """Does the default keep at most half of the in-range edges at N >= 15 and do at least as well as TRANSFER?"""
    lines = [f"**The default (`{DEFAULT}`) against TRANSFER**, same warm start, budget and seed:", ""]
    for scenario in ("nav6", "nav15", "nav15_400k", "pp5v2"):
        ours, base = records.get((scenario, DEFAULT)), records.get((scenario, "transfer"))
        if ours is None or base is None:
            continue
        a, b = as_results(ours), as_results(base)
        marks = {m: welch_mark(getattr(a, m), getattr(b, m), HIGHER_IS_BETTER[m]) for m in METRICS}
        as_good = "-" not in marks.values()
        kept = ours["summary"]["kept_fraction"]
        verdict = (
            "at least as well as TRANSFER"
            if as_good
            else "worse than TRANSFER in " + ", ".join(m for m, mark in marks.items() if mark == "-")
        )
        lines.append(
            f"- {scenario}: keeps {kept:.0%} of the in-range edges ({ours['summary']['messages_mean']:.2f} of "
            f"{ours['summary']['candidates_mean']:.2f} per agent per step) and does {verdict} "
            f"(success {ours['summary']['success_mean']:.0f}% vs {base['summary']['success_mean']:.0f}%, steps "
            f"{ours['summary']['steps_mean']:.2f} vs {base['summary']['steps_mean']:.2f}; marks "
            f"{' '.join(marks.values())})."
        )
    return lines + [""]


def diagnosis_lines(records: dict[tuple[str, str], dict]) -> list[str]:
    lines = [
        "## The filter over training (`studies/filter_tradeoff.py`, TensorBoard `comm/*`)",
        "",
        "Per PPO update, during training (stochastic Gumbel edges): the kept fraction of in-range edges, the mean",
        "soft keep probability sigmoid(f), and the mean and median cognition difference KL(q_i || q_j) over",
        "in-range pairs. Rows every ~10% of the run.",
        "",
    ]
    for key in DIAGNOSED:
        if key not in records or "comm/kl_in_range_mean" not in records[key]["curves"]:
            continue
        (scenario, setting), r = key, records[key]
        curves = r["curves"]
        kept = dict(map(tuple, curves.get("comm/kept_edge_fraction", [])))
        p_keep = dict(map(tuple, curves.get("comm/expected_kept_fraction", [])))
        kl_mean = dict(map(tuple, curves.get("comm/kl_in_range_mean", [])))
        kl_med = dict(map(tuple, curves.get("comm/kl_in_range_median", [])))
        steps = sorted(kl_mean)
        every = max(1, len(steps) // 10)
        lines += [
            f"**{scenario} / {setting}** ({r['timesteps']:,} steps)",
            "",
            "| timesteps | kept fraction | mean sigmoid(f) | KL mean | KL median |",
            "|---|---|---|---|---|",
        ]
        for step in steps[::every] + ([steps[-1]] if (len(steps) - 1) % every else []):
            lines.append(
                f"| {int(step):,} | {kept.get(step, float('nan')):.3f} | {p_keep.get(step, float('nan')):.3f} "
                f"| {kl_mean[step]:.3f} | {kl_med.get(step, float('nan')):.3f} |"
            )
        lines.append("")
    return lines


def why_lines(records: dict[tuple[str, str], dict]) -> list[str]:
    """The diagnosis in words, with the numbers of the stored runs."""
    scratch, shipped = records.get(("scratch", "legacy")), records.get(("nav6", "legacy"))
    if scratch is None or shipped is None:
        return []
    kept = scratch["curves"]["comm/kept_edge_fraction"]
    kl = scratch["curves"]["comm/kl_in_range_mean"]
    prior = scratch["curves"]["train/cd_kl"]
    profile = shipped["edge_map"]
    margins = profile["margin"]
    nav15 = {k[1]: r for k, r in records.items() if k[0] == "nav15"}
    lines = [
        "**Why the first filter kept every edge.** Today's recipe from scratch (`scratch / legacy`, navigation",
        f"curriculum stage N=3, {scratch['timesteps']:,} steps) and the first design's shipped N=6 model fine-tuned further",
        "(`nav6 / legacy`) show the four causes:",
        "",
        "1. *Nothing asks for fewer edges.* PPO's loss has no communication term, and a kept edge only adds input",
        "   to the attention, which can weigh it down. From scratch the kept fraction rose from "
        f"{kept[0][1]:.2f} to {kept[-1][1]:.2f}.",
        f"2. *The KL's scale drifts.* The in-range cognition difference fell from {kl[0][1]:.2f} to {kl[-1][1]:.3f}",
        f"   while the VAE's prior term KL(q || N(0, I)) went from {prior[0][1]:.2f} to {prior[-1][1]:.2f}: the",
        "   posteriors collapsed onto the prior (the cognitions carry little of the observation), so f's input",
        "   log(1 + KL) shrank toward 0",
        "   and a threshold learned early loses its meaning.",
        f"3. *f saturates.* The shipped model's f gives a margin of {margins[0]:+.1f} at KL = 0 and {margins[-1]:+.1f} at",
        f"   KL = 1000: P(keep) = {profile['p_keep'][0]:.5f}, and the straight-through gradient factor p(1 - p) is",
        f"   {profile['st_gradient'][0]:.1e}. Once there, the filter cannot learn to drop anything.",
        "4. *f's parametrisation.* A ReLU MLP of one scalar can be flat (dead units) and need not decrease: nothing",
        "   tied a larger cognition difference to a lower keep probability, which is the paper's reasoning.",
        "",
        "**What changed.** f is now non-increasing by construction (learned threshold and slope) on the KL divided",
        "by its running in-range mean; a Lagrange multiplier holds the expected kept fraction at a target; the",
        "budget's gradient reaches f only; and the update reuses the rollout's edge noise. The last two were found",
        "here: with the gradient through the KL (`_enc`) the encoder pushed the cognitions apart to drop edges",
    ]
    if "mono_target40_fast_enc" in nav15:
        enc = nav15["mono_target40_fast_enc"]["curves"]["comm/kl_in_range_mean"]
        lines.append(f"(in-range KL {enc[0][1]:.1f} -> {enc[-1][1]:.1f} at N=15) and the team scattered (reward "
                     f"{nav15['mono_target40_fast_enc']['summary']['reward_mean']:.2f});")  # fmt: skip
    if "mono_target40_fast_resample" in nav15:
        lines.append("with resampled edges (`_resample`) PPO's ratio was noise and N=15 learned nothing (success "
                     f"{nav15['mono_target40_fast_resample']['summary']['success_mean']:.0f}%).")  # fmt: skip
    return lines + [""]


def profile_lines(records: dict[tuple[str, str], dict]) -> list[str]:
    rows = [(key, r["edge_map"]) for key, r in sorted(records.items()) if r.get("edge_map")]
    if not rows:
        return []
    header = " | ".join(f"KL={kl:g}" for kl in PROFILE_KL)
    lines = [
        "**The learned map f at the end of each MACD-RL run**: keep-minus-drop margin f, and in brackets the",
        "straight-through gradient factor p(1 - p) with p = sigmoid(f) = P(keep). A margin of +10 keeps an edge with",
        "probability 0.99995 and passes back 5e-5 of the gradient: the filter can no longer learn to drop anything.",
        "",
        f"| run | {header} |",
        "|---|" + "---|" * len(PROFILE_KL),
    ]
    for (scenario, setting), profile in rows:
        cells = " | ".join(f"{m:+.2f} ({g:.2g})" for m, g in zip(profile["margin"], profile["st_gradient"]))
        lines.append(f"| {scenario} / {setting} | {cells} |")
    return lines + [""]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cell", nargs=2, metavar=("SCENARIO", "SETTING"), help=f"{sorted(SCENARIOS)} x {sorted(SETTINGS)}")
    parser.add_argument("--timesteps", type=int, help="override the scenario's budget")
    parser.add_argument("--rerun", metavar="SCENARIO", help=f"train, score on validation: {sorted(VALIDATION_CELLS)}")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--report", action="store_true", help="write the tables from studies/records/filter/*.json")
    parser.add_argument("--profile", action="store_true", help="add f's profile to stored results that lack it")
    parser.add_argument("--no-write", action="store_true", help="with --report: print only")
    parser.add_argument("--check", action="store_true", help="with --report: exit 1 if RESULTS.md's sections differ")
    args = parser.parse_args()
    if args.profile:
        from sb3_macd.ppo import MACDPPO

        for path in sorted(STORE.glob("*.json")):
            record = json.loads(path.read_text())
            model_path = RunDir(OUT / f"{record['scenario']}_{record['setting']}").model_file
            if "edge_map" not in record and model_path.is_file():
                record["edge_map"] = edge_map_profile(MACDPPO.load(model_path, device="cpu"))
                path.write_text(json.dumps(record))
    if args.cell:
        scenario, setting = args.cell
        if scenario not in SCENARIOS or setting not in SETTINGS:
            parser.error(f"--cell takes one of {sorted(SCENARIOS)} and one of {sorted(SETTINGS)}")
        run_cell(scenario, setting, args.timesteps, args.threads)
    if args.rerun:
        if args.rerun not in VALIDATION_CELLS:
            parser.error(f"--rerun takes one of {sorted(VALIDATION_CELLS)}")
        done = load_records(VALIDATION_STORE)
        for setting in VALIDATION_CELLS[args.rerun]:  # resumable: the cells without a record, in order
            if (args.rerun, setting) not in done:
                run_cell(args.rerun, setting, args.timesteps, args.threads)
    if args.report:
        records = load_records()
        publish("filter_tradeoff", tradeoff_lines(records), write=not args.no_write, check=args.check)
        rerun = load_records(VALIDATION_STORE)
        if rerun:
            publish("filter_tradeoff_validation", validation_lines(rerun), write=not args.no_write, check=args.check)
        diagnosis = diagnosis_lines(records) + profile_lines(records) + why_lines(records)
        publish("filter_diagnosis", diagnosis, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
