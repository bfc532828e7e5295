"""``evaluate.py`` / ``sb3-macd-evaluate``: the paper's tables of model zips or of a sweep, with pictures."""

from __future__ import annotations

import argparse
import json
import pathlib
from typing import Any

import yaml

from sb3_macd import sweeps
from sb3_macd.cli.common import (
    EVALUATE_SWEEP_FLAGS,
    TEAM_FLAGS,
    dests,
    make_team_size,
    refuse_unused,
    set_threads,
    team_overrides,
)
from sb3_macd.envs import scenario_class
from sb3_macd.evaluation import results_table, run_episodes
from sb3_macd.extras import MissingExtraError, require
from sb3_macd.runs import RunDir, checkpoint_run_dir
from sb3_macd.training import load_saved_model, saved_scenario
from sb3_macd.visualize import (
    FIGURE_SUFFIXES,
    VIDEO_SUFFIXES,
    attention_plot,
    check_output,
    learning_curves_plot,
    read_evaluations,
    record_episode,
)


def model_label(path: str) -> str:
    p = pathlib.Path(path)
    return f"{p.parent.name}/{p.stem}" if p.stem in ("model", "best_model") else p.stem


def load_for_evaluation(path: str, args: argparse.Namespace) -> tuple[Any, str, dict[str, Any]]:
    """Load a model on the scenario it was trained on, with the command line's team sizes."""
    env_name, saved = saved_scenario(path, args.env)
    overrides = team_overrides(args, env_name)
    if not overrides:
        note = curriculum_note(path, env_name, saved)
        if note:
            print(note)
    return load_saved_model(path, env=args.env, trusted=args.trust_model, **overrides)


def curriculum_note(path: str, env_name: str, saved: dict[str, Any]) -> str | None:
    """A line saying so when ``path`` was saved at a curriculum stage before its run's last team size."""
    config_file = RunDir(checkpoint_run_dir(path)).config_file
    try:
        curriculum = (yaml.safe_load(config_file.read_text()) or {}).get("curriculum") if config_file.is_file() else None
    except (OSError, yaml.YAMLError):
        return None
    if not curriculum:
        return None
    cls = scenario_class(env_name)
    here, last = cls.team_size(saved), int(curriculum[-1])
    if here == last:
        return None
    flag = TEAM_FLAGS[cls.team_key]
    return (
        f"note: {path} was saved at the curriculum's team size {here} (its run trains "
        f"{' -> '.join(map(str, curriculum))}); evaluating at {here}, {flag} {last} for the last stage's"
    )


def run_evaluate(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """``evaluate.py`` once its command line is parsed (:func:`sb3_macd.cli.evaluate_main`)."""
    set_threads(args.threads)
    try:
        check_outputs(args)
        if args.sweep:
            refuse_unused(
                parser, args, "with --sweep (it evaluates each cell's chosen model as trained)", EVALUATE_SWEEP_FLAGS
            )
            return sweep_evaluation(args)
        refuse_unused(parser, args, "to model zips (it is a --sweep flag)", dests(parser) - {"sweep"})
        paths, loaded = load_models(args)
        curves = {model_label(path): read_evaluations(path) for path in args.models} if args.plot else {}
        results = {path: evaluate_model(path, *loaded[path], args) for path in paths}
    except (ValueError, FileNotFoundError, MissingExtraError) as error:
        parser.error(str(error))
    rows = [results[p] for p in paths]
    table = results_table(rows, results[args.baseline] if args.baseline else None, fmt=args.format)
    print(table)
    if args.out:
        text = json.dumps([r.to_json() for r in rows], indent=1) if args.format == "json" else table + "\n"
        pathlib.Path(args.out).write_text(text)
    draw(args, *loaded[paths[0]], curves)
    return 0


def check_outputs(args: argparse.Namespace) -> None:
    """Every output file and the extras it needs, checked before the evaluation runs, so a typo costs nothing."""
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    if args.out and not pathlib.Path(args.out).resolve().parent.is_dir():
        raise ValueError(f"--out: folder {pathlib.Path(args.out).parent} does not exist")
    if args.plot:
        check_output(args.plot, FIGURE_SUFFIXES, "--plot")
    if args.plot or args.attention:
        require("matplotlib", "viz")
    if args.render:
        check_output(args.render, VIDEO_SUFFIXES, "--render")
        if pathlib.Path(args.render).suffix.lower() == ".mp4":
            require("imageio.v2", "viz")
            require("imageio_ffmpeg", "viz")
    if args.attention:
        check_output(args.attention, FIGURE_SUFFIXES, "--attention")


def load_models(args: argparse.Namespace) -> tuple[list[str], dict[str, tuple[Any, str, dict[str, Any]]]]:
    """The models to evaluate (``--baseline`` added if it is not one of them), each with its scenario; checks
    that ``--agent`` exists in the first model's team and that a baseline shares the models' scenario."""
    if not args.models:
        raise ValueError("pass model zips to evaluate, or --sweep DIR")
    paths = list(args.models)
    if args.baseline and args.baseline not in paths:
        paths.append(args.baseline)
    loaded = {path: load_for_evaluation(path, args) for path in paths}
    _, first_env, first_kwargs = loaded[paths[0]]
    n_agents = make_team_size(first_env, first_kwargs)
    if args.attention and not 0 <= args.agent < n_agents:
        raise ValueError(f"--agent must be in 0..{n_agents - 1} for a team of {n_agents}, got {args.agent}")
    mismatch = [p for p in paths if loaded[p][1] != first_env]
    if mismatch and args.baseline:
        raise ValueError(f"--baseline compares models of one scenario, but {mismatch[0]} is not {first_env}")
    return paths, loaded


def evaluate_model(path: str, model: Any, env_name: str, env_kwargs: dict[str, Any], args: argparse.Namespace) -> Any:
    """``--episodes`` episodes of one model on seeds ``--seed + k`` (``EpisodeResults``, with where it came from)."""
    result = run_episodes(model, env_name, env_kwargs, args.episodes, seed=args.seed, deterministic=not args.stochastic,
                          name=model_label(path), edges=args.edges)  # fmt: skip
    result.extra = {"model": path, "env": env_name, "env_kwargs": env_kwargs, "seed": args.seed}
    return result


def draw(args: argparse.Namespace, model: Any, env_name: str, env_kwargs: dict[str, Any], curves: dict) -> None:
    """``--render``, ``--attention`` (the first model) and ``--plot`` (every model's learning curves)."""
    deterministic = not args.stochastic
    if args.render:
        record_episode(model, env_name, env_kwargs, args.render, seed=args.seed, deterministic=deterministic,
                       show_comm_range=args.show_comm_range)  # fmt: skip
        print(f"wrote {args.render}")
    if args.attention:
        attention_plot(model, env_name, env_kwargs, args.attention, agent=args.agent, seed=args.seed,
                       deterministic=deterministic)  # fmt: skip
        print(f"wrote {args.attention}")
    if args.plot:
        learning_curves_plot(curves, args.plot)
        print(f"wrote {args.plot}")


def sweep_evaluation(args: argparse.Namespace) -> int:
    """``evaluate.py --sweep DIR``: the tables of every finished cell, and ``--plot`` its learning curves
    (``--out`` and ``--plot`` are checked by :func:`evaluate_main`)."""

    if args.models:
        raise ValueError("--sweep evaluates the sweep's own models: pass no model zips with it")
    sweeps.read_cells(args.sweep)  # not a sweep folder: fail before any work
    table = sweeps.sweep_tables(args.sweep, args.episodes, args.seed, args.format)
    print(table)
    if args.out:
        pathlib.Path(args.out).write_text(table + "\n")
    if args.plot:
        sweeps.sweep_curves_plot(args.sweep, args.plot)
        print(f"wrote {args.plot}")
    return 0
