"""Hyperparameter search (``train.py --tune``): Optuna proposals and ASHA stopping over one cell, per method."""

from __future__ import annotations

import json
import os
import pathlib
import time
from typing import Any

import torch as th

from sb3_macd.extras import require
from sb3_macd.fairness import METHOD_ALGO_SETTINGS, METHOD_POLICY_SETTINGS
from sb3_macd.sweeps.driver import ray_session, tune_run_config
from sb3_macd.sweeps.spec import CELL_KEYS, SpecError, check_keys, read_yaml, resolve_cell_config
from sb3_macd.training import MERGED, METHODS, SETTINGS, TrainConfig, train

SEARCH_KEYS = {"name", "description", "cell", "space", "metric", "asha", "seed"}
DISTRIBUTIONS = {"uniform", "loguniform", "randint", "choice"}


def load_search(path: str | os.PathLike) -> tuple[dict[str, Any], TrainConfig, dict[str, Any]]:
    """A search spec of one method: the spec, the base config and Tune's search space (see :func:`load_searches`)."""
    spec, searches = load_searches(path)
    return spec, *next(iter(searches.values()))


def load_searches(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, tuple[TrainConfig, dict[str, Any]]]]:
    """A search spec: ``cell`` (as in a sweep, with ``method: macd`` or ``methods: [macd, transfer]``), ``space``
    (dotted config keys -> distributions), ``asha`` (grace_period, reduction_factor). Returns the spec and, per
    method, its base config and Tune's search space. Every method searches the same space, less the settings only
    another method reads (MACD-RL's filter: :mod:`sb3_macd.fairness`), with the same trials and budget."""
    from ray import tune

    path = pathlib.Path(path)
    spec = read_yaml(path, "search spec")
    check_keys(spec, SEARCH_KEYS, str(path))
    cell = spec.get("cell")
    if not isinstance(cell, dict):
        raise SpecError(f"{path}: cell must be a mapping of cell settings (env, team, config, timesteps, ...)")
    check_keys(cell, (CELL_KEYS - {"init_from", "table", "seeds", "name"}) | {"method"}, f"{path}: cell")
    if "method" in cell and "methods" in cell:
        raise SpecError(f"{path}: cell: give method or methods, not both")
    methods = list(cell.get("methods", [cell.get("method", "macd")]))
    for method in methods:
        if method not in METHODS:
            raise SpecError(f"{path}: cell: unknown method {method!r}; expected one of {sorted(METHODS)}")
    settings = {k: v for k, v in cell.items() if k not in ("method", "methods")}
    seed = int(spec.get("seed", 0))
    bases = {m: resolve_cell_config(settings, m, seed, path.parent, f"{path}: cell") for m in methods}
    space: dict[str, Any] = {}
    if not isinstance(spec.get("space"), dict) or not spec["space"]:
        raise SpecError(f"{path}: space must map config keys such as algo_kwargs.learning_rate to distributions")
    for key, dist in spec["space"].items():
        head = key.split(".")[0]
        if head not in SETTINGS or (head in MERGED) != ("." in key):
            raise SpecError(f"{path}: space key {key!r} is not a config setting (or algo_kwargs.<name> and the like)")
        if not (isinstance(dist, dict) and len(dist) == 1 and next(iter(dist)) in DISTRIBUTIONS):
            raise SpecError(f"{path}: space {key}: expected one of {sorted(DISTRIBUTIONS)}, e.g. {{loguniform: [1e-4, 1e-3]}}")
        kind, args = next(iter(dist.items()))
        if kind == "choice":
            space[key] = tune.choice(list(args))
        else:
            low, high = (float(a) for a in args)
            space[key] = tune.randint(int(low), int(high)) if kind == "randint" else getattr(tune, kind)(low, high)
    asha = spec.get("asha") or {}
    check_keys(asha, {"grace_period", "reduction_factor"}, f"{path}: asha")
    own = {f"algo_kwargs.{k}" for k in METHOD_ALGO_SETTINGS} | {f"policy_kwargs.{k}" for k in METHOD_POLICY_SETTINGS}
    searches = {}
    for method in methods:
        method_space = space if method == "macd" else {k: v for k, v in space.items() if k not in own}
        if not method_space:
            raise SpecError(f"{path}: space holds only MACD-RL's own settings: nothing to search for {method}")
        searches[method] = (bases[method], method_space)
    return spec, searches


def apply_params(base: TrainConfig | dict[str, Any], params: dict[str, Any]) -> TrainConfig:
    """``{"algo_kwargs.learning_rate": 3e-4}`` applied to ``base`` (a config or its dict form, as Tune passes it)."""
    return TrainConfig.from_dict(base).override(params)


def search_trainable(params: dict[str, Any]) -> None:
    from ray import tune

    context = tune.get_context()
    run_dir = pathlib.Path(params["root"]) / context.get_trial_id()
    config = apply_params(params["base"], params["params"])
    th.set_num_threads(config.torch_threads)
    on_eval = lambda e: tune.report({k: e[k] for k in ("timesteps", "success", "steps", "reward")})  # noqa: E731
    train(config, run_dir, progress=False, overwrite=True, on_evaluation=on_eval)


def run_search(
    spec_path: str | os.PathLike,
    trials: int,
    root: str | os.PathLike | None = None,
    workers: int = 1,
    address: str | None = None,
    threads: int | None = None,
) -> list[pathlib.Path]:
    """Optuna's TPE over ``space`` with ASHA early stopping on evaluation success (validation seeds), ``trials``
    trials for each method of the spec; write each method's best resolved config (``<root>/best_config.yaml``
    for one method, ``best_config_<method>.yaml`` for several; ``train.py --config`` reads it) and its trials
    (``trials.json`` / ``trials_<method>.json``), and return the configs' paths."""
    if trials < 1 or workers < 1:
        raise SpecError(f"--trials and --workers must be >= 1, got {trials} and {workers}")
    require("ray.tune", "sweep")
    require("optuna", "sweep")
    spec, searches = load_searches(spec_path)
    name = spec.get("name", pathlib.Path(spec_path).stem)
    root = pathlib.Path(root) if root is not None else pathlib.Path("runs") / "tune" / name
    root.mkdir(parents=True, exist_ok=True)
    suffix = (lambda m: "") if len(searches) == 1 else (lambda m: f"_{m}")
    with ray_session(root, address, workers, threads) as (torch_threads, cpus):
        return [
            _search_one(spec, spec_path, base, space, trials, root, suffix(method), workers, torch_threads, cpus)
            for method, (base, space) in searches.items()
        ]


def _search_one(
    spec: dict[str, Any],
    spec_path: str | os.PathLike,
    base: TrainConfig,
    space: dict[str, Any],
    trials: int,
    root: pathlib.Path,
    suffix: str,
    workers: int,
    torch_threads: int,
    cpus: float,
) -> pathlib.Path:
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler
    from ray.tune.search.optuna import OptunaSearch

    base = base.override({"torch_threads": torch_threads})
    asha = spec.get("asha") or {}
    scheduler = ASHAScheduler(
        time_attr="timesteps",
        max_t=base.total_timesteps,
        grace_period=int(asha.get("grace_period", max(1, base.total_timesteps // 4))),
        reduction_factor=float(asha.get("reduction_factor", 3)),
    )
    searcher = OptunaSearch(seed=int(spec.get("seed", 0)))
    tuner = tune.Tuner(
        tune.with_resources(search_trainable, {"cpu": cpus}),
        param_space={"root": str(root.resolve()), "base": base.to_dict(), "params": space},
        tune_config=tune.TuneConfig(
            metric="success",
            mode="max",
            search_alg=searcher,
            scheduler=scheduler,
            num_samples=trials,
            max_concurrent_trials=workers,
        ),
        run_config=tune_run_config(
            f"search{suffix}_{time.strftime('%Y%m%d_%H%M%S')}",
            root,
            ["timesteps", "success", "steps"],
            {f"params/{k}": k for k in space},
        ),
    )
    return _write_best(tuner.fit(), spec_path, base, space, root, suffix)


def _write_best(results: Any, spec_path: Any, base: TrainConfig, space: dict[str, Any], root: pathlib.Path,
                suffix: str) -> pathlib.Path:  # fmt: skip
    """``best_config<suffix>.yaml`` from a search's results (the best final evaluation; ties: fewer steps) and
    ``trials<suffix>.json`` with every trial's parameters and metrics."""
    finished = [r for r in results if r.metrics and "success" in r.metrics]
    if not finished:
        errors = [str(r.error).strip().splitlines()[-1] for r in results if r.error is not None]
        raise RuntimeError(f"no trial reported an evaluation{': ' + errors[0] if errors else ''}")
    # ASHA-stopped trials end on their last evaluation
    best = max(finished, key=lambda r: (r.metrics["success"], -r.metrics["steps"], r.metrics["timesteps"]))
    config = apply_params(base, {k: best.config["params"][k] for k in space})
    out = root / f"best_config{suffix}.yaml"
    header = (
        f"# Best of {len(results)} trials of {spec_path} for {base.method} (Optuna TPE + ASHA on evaluation "
        f"success, validation seeds):\n# success {best.metrics['success']:.2f}, steps {best.metrics['steps']:.1f} at "
        f"{best.metrics['timesteps']:,} timesteps; run folder {root / best.metrics['trial_id']}\n"
    )
    out.write_text(header + config.to_yaml())
    summary = [{"trial": r.metrics.get("trial_id"), **{k: r.config["params"][k] for k in space},
                **{k: r.metrics.get(k) for k in ("timesteps", "success", "steps")}} for r in results]  # fmt: skip
    (root / f"trials{suffix}.json").write_text(json.dumps(summary, indent=1, default=float))
    return out
