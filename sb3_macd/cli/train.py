"""``train.py`` / ``sb3-macd-train``: one run, or a grid (``--sweep``) or a search (``--tune``) on Ray."""

from __future__ import annotations

import argparse
import pathlib
import sys
from typing import Any

import yaml

from sb3_macd import sweeps
from sb3_macd.cli.common import (
    GRID_FLAGS,
    TEAM_FLAGS,
    TRAIN_MODES,
    dests,
    refuse_unused,
    team_overrides,
)
from sb3_macd.cli.parsers import train_parser
from sb3_macd.envs import make_scenario
from sb3_macd.extras import MissingExtraError, require
from sb3_macd.runs import RunDir, checkpoint_run_dir
from sb3_macd.seeds import check_training_seed
from sb3_macd.signals import guarded_output
from sb3_macd.training import TrainConfig, TrainingInterrupted, load_config, train
from sb3_macd.training.run import resume_line


def grid_main(args: argparse.Namespace) -> int:
    """``train.py --sweep`` and ``train.py --tune``."""

    if args.sweep and args.tune:
        raise ValueError("pass one of --sweep and --tune")
    mode = "--sweep" if args.sweep else "--tune"
    refuse_unused(train_parser(), args, f"with {mode} (the spec says it)", TRAIN_MODES[mode])
    if args.status:  # the run folders alone: no Ray
        spec, cells = sweeps.load_sweep(args.sweep, args.out)
        rows = sweeps.sweep_status(cells)
        done = [r["state"] for r in rows].count("done")
        print(f"sweep {spec['name']} ({cells[0].run_dir.parent}): {done} of {len(rows)} cells done")
        width = max(len(r["cell"]) for r in rows)
        print(f"{'cell':<{width}}  {'state':<11}  {'steps':>10}  (the newest checkpoint's: where a resume starts)")
        for r in rows:
            steps = f"{r['timesteps']:,}" if r["timesteps"] else "-"
            print(f"{r['cell']:<{width}}  {r['state']:<11}  {steps:>10}  {r['detail']}".rstrip())
        return 0
    require("ray.tune", "sweep")
    if args.tune:
        require("optuna", "sweep")
    workers = args.workers or 1
    if args.sweep:
        spec, cells = sweeps.load_sweep(args.sweep, args.out)  # a bad spec fails here, before Ray starts
        print(f"sweep {spec['name']}: {len(cells)} trials -> {cells[0].run_dir.parent} ({workers} at a time)")
        options = {"device": args.device, "verbose": args.verbose, "trusted": args.trust_model}
        status = sweeps.run_sweep(args.sweep, args.out, workers, args.address, args.threads, options)
        failed = {k: v for k, v in status.items() if v not in ("done", "not finished")}
        unfinished = [k for k, v in status.items() if v == "not finished"]
        print(f"{list(status.values()).count('done')} of {len(status)} cells done")
        for cell_id, error in failed.items():
            print(f"failed: {cell_id}: {error}")
        if unfinished:
            print(f"not finished: {' '.join(unfinished)}; resume with the same command")
        print(f"tables: python evaluate.py --sweep {cells[0].run_dir.parent}")
        return 1 if failed or unfinished else 0
    for best in sweeps.run_search(args.tune, args.trials or 16, args.out, workers, args.address, args.threads):
        print(f"best config: {best}\ntrain it with: python train.py --config {best}")
    return 0


def parse_env_kwargs(pairs: list[str] | None) -> dict[str, Any]:
    """``["max_steps=30", "arena_size=1.5"]`` -> ``{"max_steps": 30, "arena_size": 1.5}`` (values read as YAML)."""

    kwargs: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"--env-kwargs takes KEY=VALUE pairs, got {pair!r}")
        try:
            kwargs[key] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise ValueError(f"--env-kwargs {key}: cannot read the value {value!r}") from None
    return kwargs


def resolve_train_config(args: argparse.Namespace) -> TrainConfig:
    if args.resume and not pathlib.Path(args.resume).is_file():
        raise FileNotFoundError(f"no such model file: {args.resume}")
    if args.resume and not args.config:
        found = RunDir(checkpoint_run_dir(args.resume)).config_file
        if not found.is_file():
            raise ValueError(f"no config.yaml in {found.parent} for --resume {args.resume}: pass --config with its config")
        args.config = str(found)
    config = load_config(args.config, env=args.env or "navigation", method=args.method or "macd")
    if args.config and args.env and args.env != config.env:
        raise ValueError(f"--env {args.env} contradicts the config {args.config}, which is for {config.env}")
    team = team_overrides(args, config.env)
    extra = parse_env_kwargs(args.env_kwargs)
    if set(extra) & set(TEAM_FLAGS):
        flags = ", ".join(TEAM_FLAGS[k] for k in sorted(set(extra) & set(TEAM_FLAGS)))
        raise ValueError(f"set team sizes with {flags}, not --env-kwargs")
    settings: dict[str, Any] = {"env_kwargs": extra}
    for flag, key, cast in (
        ("method", "method", str),
        ("timesteps", "total_timesteps", int),
        ("seed", "seed", int),
        ("n_envs", "n_envs", int),
        ("eval_freq", "eval_freq", int),
        ("eval_episodes", "eval_episodes", int),
        ("save_freq", "checkpoint_freq", int),
        ("stop_success", "stop_success", float),
        ("stop_steps", "stop_steps", float),
        ("max_minutes", "max_minutes", float),
        ("threads", "torch_threads", int),
    ):
        if getattr(args, flag) is not None:
            settings[key] = cast(getattr(args, flag))
    if args.curriculum:
        try:
            settings["curriculum"] = [int(n) for n in args.curriculum.split(",")]
        except ValueError:
            raise ValueError(
                f"--curriculum takes comma-separated team sizes such as 3,6,10, got {args.curriculum!r}"
            ) from None
    return config.override(settings, team=team)


#: settings a resume may change without --change-config: how the run is computed, not what it learns
RESUME_FREE = {"torch_threads"}


def config_changes(before: TrainConfig, after: TrainConfig) -> dict[str, list[Any]]:
    """``{setting: [old, new]}`` for every setting ``after`` changes (dotted for mappings), but :data:`RESUME_FREE`."""
    old, new = before.to_dict(), after.to_dict()
    changes: dict[str, list[Any]] = {}
    for key in old:
        if key in RESUME_FREE or old[key] == new[key]:
            continue
        if isinstance(old[key], dict) and isinstance(new[key], dict):
            for sub in sorted(set(old[key]) | set(new[key])):
                if old[key].get(sub) != new[key].get(sub):
                    changes[f"{key}.{sub}"] = [old[key].get(sub), new[key].get(sub)]
        else:
            changes[key] = [old[key], new[key]]
    return changes


def check_resume_changes(args: argparse.Namespace, resolved: TrainConfig) -> dict[str, list[Any]]:
    """A resume trains on its folder's ``config.yaml``: a flag that changes it is refused in one line, unless
    ``--change-config`` asks for it; returns the changes, for ``training.json``'s segment."""
    recorded = RunDir(checkpoint_run_dir(args.resume)).config_file
    if not recorded.is_file():
        return {}
    changes = config_changes(TrainConfig.from_yaml(recorded), resolved)
    if changes and not args.change_config:
        listed = ", ".join(f"{k} {v[0]!r} -> {v[1]!r}" for k, v in changes.items())
        raise ValueError(
            f"--resume continues the run as {recorded} says; these flags would change it: {listed} "
            "(pass --change-config to record the change, or start a new run with --init-from)"
        )
    if changes:
        print(f"changing the resumed run's config (recorded in training.json): {changes}")
    return changes


def run_train(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """``train.py`` once its command line is parsed (:func:`sb3_macd.cli.train_main`)."""
    if args.sweep or args.tune:
        try:
            return grid_main(args)
        except (ValueError, FileNotFoundError, MissingExtraError) as error:
            parser.error(str(error))
    with guarded_output():  # a reader that goes away (train.py | tee, then Ctrl-C) stops the run like a signal
        return train_runs(parser, args)


def train_runs(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """One run, or one per ``--seeds``, one after the other."""
    try:
        refuse_unused(parser, args, "to a single run (it is a --sweep / --tune flag)", dests(parser) - GRID_FLAGS)
        config = resolve_train_config(args)
        changes = check_resume_changes(args, config) if args.resume else {}
        make_scenario(config.env, n_envs=1, **config.env_kwargs)  # bad scenario arguments fail here, at once
        for path in (args.resume, args.init_from):
            if path and not pathlib.Path(path).is_file():
                raise FileNotFoundError(f"no such model file: {path}")
        if args.resume and args.init_from:
            raise ValueError("--resume continues a run and --init-from starts a new one: pass only one of them")
        if args.seeds and args.resume:
            raise ValueError("--seeds starts new runs; resume one run at a time with --resume")
        seeds = args.seeds or [config.seed]
        runs = []
        for seed in seeds:
            check_training_seed(seed, config.n_envs)
            run_config = config.override({"seed": int(seed)})
            if args.out:
                out = pathlib.Path(args.out) / f"s{seed}" if args.seeds else pathlib.Path(args.out)
            elif args.resume:
                out = checkpoint_run_dir(args.resume)  # a resume continues in the checkpoint's own run folder
                if not RunDir(out).is_run():
                    raise ValueError(f"{out} is not a run folder (no run.json or config.yaml): pass --out for the resumed run")
            else:
                out = pathlib.Path("runs") / run_config.run_name
            runs.append((run_config, out))
        for run_config, run_dir in runs:
            sizes = run_config.curriculum
            team = f"curriculum {' -> '.join(map(str, sizes))}" if sizes else str(run_config.env_kwargs)
            what = f"{run_config.method} on {run_config.env} ({team}), seed {run_config.seed}"
            print(f"training {what} for {run_config.total_timesteps:,} steps -> {run_dir}")
            final = train(
                run_config,
                run_dir,
                resume=args.resume,
                init_from=args.init_from,
                progress=not args.no_progress,
                device=args.device,
                verbose=args.verbose,
                trusted=args.trust_model,
                overwrite=args.overwrite,
                config_changes=changes or None,
            )
            print_training_summary(final)
    except TrainingInterrupted as stop:
        print(resume_line(stop.checkpoint), file=sys.stderr)
        return 130
    except (ValueError, FileNotFoundError) as error:
        parser.error(str(error))
    return 0


def print_training_summary(final: pathlib.Path) -> None:
    """What the user needs at the end of a run: the team size reached, the final evaluation, what to run next."""
    run_dir = final.parent
    record = RunDir(run_dir).training()
    last = record.get("final_evaluation")
    if record.get("stopped_by") == "max_minutes":
        print(f"note: stopped after max_minutes, at team size {record['team_size']}")
    elif record.get("curriculum_incomplete"):
        print(
            f"note: the curriculum stopped at team size {record['team_size']} (success "
            f"{record['curriculum_threshold']:.0%} not reached); the model is trained for that size"
        )
    if last:
        print(
            f"final evaluation ({last['episodes']} validation episodes, team size {record['team_size']}): "
            f"success {100 * last['success']:.0f}%, steps {last['steps']:.1f}, reward {last['reward']:.3f}"
        )
    print(f"saved {final} after {record['timesteps']:,} steps in {record['wall_time_min']:.1f} min")
    best = RunDir(run_dir).best_model_file
    if best.is_file():
        print(f"best by evaluation success: {best}")
    print(f"model card: {run_dir / 'README.md'}")
    print(f"evaluate with: python evaluate.py {final}")


# -- evaluate.py ------------------------------------------------------------------------------------
