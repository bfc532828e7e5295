"""Command lines behind ``train.py`` and ``evaluate.py``."""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shlex
from typing import Any

from sb3_macd.evaluation import EDGE_RULES, EVAL_SEED, results_table, run_episodes
from sb3_macd.extras import MissingExtraError, require
from sb3_macd.runs import RunDir
from sb3_macd.seeds import check_training_seed

TEAM_FLAGS = {"n_agents": "--n-agents", "n_predators": "--n-predators", "n_preys": "--n-preys"}


class OneLineErrorParser(argparse.ArgumentParser):
    """Errors as one line, ``prog: error: message (see --help)``, exit status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _add_team_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--n-agents", type=int, help="navigation team size N")
    parser.add_argument("--n-predators", type=int, help="predator-prey: number of learned predators")
    parser.add_argument("--n-preys", type=int, help="predator-prey: number of scripted preys")


def _team_overrides(args: argparse.Namespace, env: str) -> dict[str, int]:
    allowed = {"navigation": {"n_agents"}, "predator_prey": {"n_predators", "n_preys"}}[env]
    overrides = {key: getattr(args, key) for key in TEAM_FLAGS if getattr(args, key) is not None}
    wrong = sorted(set(overrides) - allowed)
    if wrong:
        raise ValueError(f"{', '.join(TEAM_FLAGS[k] for k in wrong)} does not apply to {env}")
    return overrides


#: flags of --sweep / --tune only
GRID_FLAGS = {"sweep", "tune", "trials", "workers", "address"}
#: the flags each mode honours; any other flag given there is refused with one line (:func:`refuse_unused`)
TRAIN_MODES = {
    "--sweep": {"sweep", "out", "workers", "address", "threads", "device", "verbose", "trust_model", "no_progress"},
    "--tune": {"tune", "out", "trials", "workers", "address", "threads", "no_progress"},
}
EVALUATE_SWEEP_FLAGS = {"sweep", "episodes", "seed", "format", "out", "plot", "threads"}
#: flags that only mean something beside another one
REQUIRES = {"show_comm_range": "render", "agent": "attention"}


def refuse_unused(parser: argparse.ArgumentParser, args: argparse.Namespace, mode: str, honoured: set[str]) -> None:
    """Raise a ``ValueError`` naming the first flag that was given (differs from its default) but that ``mode``
    does not honour, or that needs a flag that was not given (:data:`REQUIRES`)."""
    for action in parser._actions:
        dest, value = action.dest, getattr(args, action.dest, None)
        unset = (None, False, [])
        if dest == "help" or value == action.default or (value in unset and action.default in unset):
            continue
        flag = action.option_strings[-1] if action.option_strings else dest
        if dest not in honoured:
            raise ValueError(f"{flag} does not apply {mode}")
        needed = REQUIRES.get(dest)
        if needed and getattr(args, needed, None) in (None, False):
            raise ValueError(f"{flag} needs --{needed.replace('_', '-')}")


def _dests(parser: argparse.ArgumentParser) -> set[str]:
    return {a.dest for a in parser._actions if a.dest != "help"}


def _set_threads(threads: int | None) -> None:
    import torch as th

    th.set_num_threads(threads or min(2, os.cpu_count() or 1))


# -- train.py ---------------------------------------------------------------------------------------


def train_parser() -> argparse.ArgumentParser:
    p = OneLineErrorParser(
        description="Train MACD-RL (or a baseline) with MACDPPO. With no argument: MACD-RL on cooperative "
        "navigation, N=6, from sb3_macd/configs/navigation_macd.yaml.",
    )
    p.add_argument("--env", choices=["navigation", "predator_prey"], help="scenario (default: the config's, or navigation)")
    _add_team_flags(p)
    p.add_argument(
        "--method", choices=["macd", "transfer", "full", "none"], help="macd = MACD-RL, transfer = TRANSFER baseline"
    )
    p.add_argument("--timesteps", type=_positive_count, help="total environment steps (team steps)")
    p.add_argument("--seed", type=int)
    p.add_argument("--n-envs", type=_positive_int, help="teams stepped together")
    p.add_argument("--config", help="YAML config (default: sb3_macd/configs/<env>_<method>.yaml)")
    p.add_argument("--out", help="run folder (default: runs/<env>_<team>_<method>_s<seed>)")
    p.add_argument("--resume", help="checkpoint to continue (timesteps, optimizer, schedules, curriculum stage)")
    p.add_argument("--init-from", help="model to warm-start from (any team size)")
    p.add_argument("--curriculum", help="team sizes to train through, e.g. 3,6,10")
    p.add_argument("--threads", type=_positive_int, help="torch threads (default: min(2, cores))")
    p.add_argument("--overwrite", action="store_true", help="replace a run already in the --out folder")
    p.add_argument("--eval-freq", type=_positive_int, help="evaluate every this many steps (default: the config's)")
    p.add_argument("--eval-episodes", type=_positive_int, help="episodes per evaluation during training")
    p.add_argument(
        "--save-freq", type=_positive_int, help="write a checkpoint every this many steps (config: checkpoint_freq)"
    )
    p.add_argument("--stop-success", type=float, help="end once evaluation success at the last stage reaches this")
    p.add_argument("--max-minutes", type=float, help="end once this many minutes of wall-clock produced the model")
    p.add_argument("--env-kwargs", nargs="+", metavar="KEY=VALUE", help="scenario arguments, e.g. max_steps=30 arena_size=1.5")
    p.add_argument("--device", default="cpu", help="torch device (default cpu; 'auto' picks CUDA when present)")
    p.add_argument("--verbose", type=int, choices=[0, 1, 2], default=0, help="SB3 verbosity (1: the training log table)")
    p.add_argument("--seeds", type=int, nargs="+", help="train one run per seed, one after the other (overrides --seed)")
    p.add_argument(
        "--trust-model", action="store_true", help="load --resume/--init-from with SB3's unpickling (see README, Security)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    grid = p.add_argument_group("experiment grids and hyperparameter search on Ray Tune (see README, Sweeps)")
    grid.add_argument(
        "--sweep", metavar="SPEC.yaml", help="train every cell of a sweep spec (e.g. sb3_macd/sweeps/paper.yaml)"
    )
    grid.add_argument(
        "--tune", metavar="SPACE.yaml", help="hyperparameter search (Optuna + ASHA), e.g. sb3_macd/sweeps/tune_navigation.yaml"
    )
    grid.add_argument("--trials", type=_positive_int, help="--tune: number of trials (default 16)")
    grid.add_argument("--workers", type=_positive_int, help="trials at once (default 1; torch threads split between them)")
    grid.add_argument("--address", metavar="HOST:PORT", help="join a running Ray cluster instead of starting one here")
    return p


def grid_main(args: argparse.Namespace) -> int:
    """``train.py --sweep`` and ``train.py --tune``."""
    from sb3_macd import sweeps

    if args.sweep and args.tune:
        raise ValueError("pass one of --sweep and --tune")
    mode = "--sweep" if args.sweep else "--tune"
    refuse_unused(train_parser(), args, f"with {mode} (the spec says it)", TRAIN_MODES[mode])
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


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def _positive_count(text: str) -> int:
    """A step count such as 100000 or 1e6 (finite, >= 1)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a step count such as 1000000 or 1e6, got {text!r}") from None
    if not (value >= 1 and value < 1e15):
        raise argparse.ArgumentTypeError(f"expected a finite step count >= 1, got {text!r}")
    return int(value)


def parse_env_kwargs(pairs: list[str] | None) -> dict[str, Any]:
    """``["max_steps=30", "arena_size=1.5"]`` -> ``{"max_steps": 30, "arena_size": 1.5}`` (values read as YAML)."""
    import yaml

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


def resolve_train_config(args: argparse.Namespace) -> dict[str, Any]:
    from sb3_macd.training import load_config

    if args.resume and not pathlib.Path(args.resume).is_file():
        raise FileNotFoundError(f"no such model file: {args.resume}")
    if args.resume and not args.config:
        from sb3_macd.runs import checkpoint_run_dir

        found = checkpoint_run_dir(args.resume) / "config.yaml"
        if not found.is_file():
            raise ValueError(f"no config.yaml in {found.parent} for --resume {args.resume}: pass --config with its config")
        args.config = str(found)
    config = load_config(args.config, env=args.env or "navigation", method=args.method or "macd")
    if args.config and args.env and args.env != config["env"]:
        raise ValueError(f"--env {args.env} contradicts the config {args.config}, which is for {config['env']}")
    if args.method:
        config["method"] = args.method
    team = _team_overrides(args, config["env"])
    extra = parse_env_kwargs(args.env_kwargs)
    if set(extra) & set(TEAM_FLAGS):
        flags = ", ".join(TEAM_FLAGS[k] for k in sorted(set(extra) & set(TEAM_FLAGS)))
        raise ValueError(f"set team sizes with {flags}, not --env-kwargs")
    config["env_kwargs"].update(extra)
    config["env_kwargs"].update(team)
    if team and not args.curriculum:
        config["curriculum"] = None  # an explicit team size wins over the config's curriculum
    for flag, key, cast in (
        ("timesteps", "total_timesteps", int),
        ("seed", "seed", int),
        ("n_envs", "n_envs", int),
        ("eval_freq", "eval_freq", int),
        ("eval_episodes", "eval_episodes", int),
        ("save_freq", "checkpoint_freq", int),
        ("stop_success", "stop_success", float),
        ("max_minutes", "max_minutes", float),
    ):
        if getattr(args, flag) is not None:
            config[key] = cast(getattr(args, flag))
    if args.curriculum:
        try:
            config["curriculum"] = [int(n) for n in args.curriculum.split(",")]
        except ValueError:
            raise ValueError(
                f"--curriculum takes comma-separated team sizes such as 3,6,10, got {args.curriculum!r}"
            ) from None
    if args.threads:
        config["torch_threads"] = args.threads
    return config


def train_main(argv: list[str] | None = None) -> int:
    from sb3_macd.envs import make_scenario
    from sb3_macd.training import TrainingInterrupted, run_name, train, validate_config

    parser = train_parser()
    args = parser.parse_args(argv)
    if args.sweep or args.tune:
        try:
            return grid_main(args)
        except (ValueError, FileNotFoundError, MissingExtraError) as error:
            parser.error(str(error))
    try:
        refuse_unused(parser, args, "to a single run (it is a --sweep / --tune flag)", _dests(parser) - GRID_FLAGS)
        config = validate_config(resolve_train_config(args))
        make_scenario(config["env"], n_envs=1, **config["env_kwargs"])  # bad scenario arguments fail here, at once
        for path in (args.resume, args.init_from):
            if path and not pathlib.Path(path).is_file():
                raise FileNotFoundError(f"no such model file: {path}")
        if args.resume and args.init_from:
            raise ValueError("--resume continues a run and --init-from starts a new one: pass only one of them")
        if args.seeds and args.resume:
            raise ValueError("--seeds starts new runs; resume one run at a time with --resume")
        seeds = args.seeds or [config["seed"]]
        runs = []
        for seed in seeds:
            check_training_seed(seed, config["n_envs"])
            run_config = {**config, "seed": int(seed)}
            if args.out:
                out = pathlib.Path(args.out) / f"s{seed}" if args.seeds else pathlib.Path(args.out)
            elif args.resume:
                from sb3_macd.runs import checkpoint_run_dir

                out = checkpoint_run_dir(args.resume)  # a resume continues in the checkpoint's own run folder
                if not RunDir(out).is_run():
                    raise ValueError(f"{out} is not a run folder (no run.json or config.yaml): pass --out for the resumed run")
            else:
                out = pathlib.Path("runs") / run_name(run_config)
            runs.append((run_config, out))
        for run_config, run_dir in runs:
            sizes = run_config["curriculum"]
            team = f"curriculum {' -> '.join(map(str, sizes))}" if sizes else str(run_config["env_kwargs"])
            what = f"{run_config['method']} on {run_config['env']} ({team}), seed {run_config['seed']}"
            print(f"training {what} for {run_config['total_timesteps']:,} steps -> {run_dir}")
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
            )
            print_training_summary(final)
    except TrainingInterrupted as stop:
        print(f"resume with: python train.py --resume {shlex.quote(str(stop.checkpoint))}")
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
    best = run_dir / "best_model.zip"
    if best.is_file():
        print(f"best by evaluation success: {best}")
    print(f"model card: {run_dir / 'README.md'}")
    print(f"evaluate with: python evaluate.py {final}")


# -- evaluate.py ------------------------------------------------------------------------------------


EVALUATE_HELP = """\
Columns (per model, over --episodes episodes on seeds that training never uses, acting deterministically):
  success  percentage of episodes that succeeded: navigation, every agent within 0.1 of its optimally
           matched landmark; predator-prey, every prey captured
  steps    episode length: steps until success, or the time limit
  reward   the team's mean per-agent reward per step, averaged over the episode's steps
  messages     kept neighbours per agent per step (self excluded), mean over episodes: how much the
               agents communicate (MACD-RL keeps a subset of the candidates, TRANSFER keeps them all)
  candidates   agents within communication range per agent per step (self excluded), mean over episodes
  kept fraction  all messages over all candidates
  mean/std over episodes; t-test: Welch's two-tailed t-test at 5% of each model against --baseline,
  '+' significantly better, '=' no significant difference, '-' significantly worse
  (in the order success/steps/reward).
"""


def evaluate_parser() -> argparse.ArgumentParser:
    p = OneLineErrorParser(
        description="Evaluate MACD-RL models: the success / steps / reward table of the paper.",
        epilog=EVALUATE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("models", nargs="*", help="model zips (saved by train.py or MACDPPO.save)")
    p.add_argument("--sweep", metavar="DIR", help="a sweep folder (train.py --sweep): the paper's Tables I and II")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--baseline", help="model zip to compare against with the t-test (may be one of the models)")
    p.add_argument(
        "--env", choices=["navigation", "predator_prey"], help="scenario (default: the one the model was trained on)"
    )
    _add_team_flags(p)
    p.add_argument("--seed", type=int, default=EVAL_SEED, help=f"episode k runs on seed SEED + k (default {EVAL_SEED})")
    p.add_argument("--stochastic", action="store_true", help="sample actions and edges instead of acting deterministically")
    p.add_argument(
        "--edges",
        choices=EDGE_RULES,
        default="argmax",
        help="MACD-RL acting deterministically: keep the argmax edges (default, the tables' rule) or sample them",
    )
    p.add_argument("--format", choices=["markdown", "csv", "json"], default="markdown")
    p.add_argument("--out", help="also write the table (or, with --format json, the per-episode results) to this file")
    p.add_argument(
        "--render", metavar="FILE.gif|FILE.mp4", help="record one episode of the first model: kept edges bold, dropped dashed"
    )
    p.add_argument("--show-comm-range", action="store_true", help="--render: draw each agent's communication range")
    p.add_argument("--attention", metavar="FILE.png", help="plot one agent's attention over its neighbours (paper Fig. 5)")
    p.add_argument("--agent", type=int, default=0, help="agent whose attention --attention plots")
    p.add_argument("--plot", metavar="FILE.png", help="learning curves of the models' runs (their evaluations.jsonl)")
    p.add_argument("--threads", type=_positive_int)
    p.add_argument("--trust-model", action="store_true", help="load with SB3's unpickling (see README, Security)")
    return p


def model_label(path: str) -> str:
    p = pathlib.Path(path)
    return f"{p.parent.name}/{p.stem}" if p.stem in ("model", "best_model") else p.stem


def load_for_evaluation(path: str, args: argparse.Namespace) -> tuple[Any, str, dict[str, Any]]:
    """Load a model and work out the scenario to run it on (its own, with the command line's overrides)."""
    from sb3_macd.envs.vec import make_vec_env
    from sb3_macd.ppo import MACDPPO
    from sb3_macd.training import load_scenario_config

    if not pathlib.Path(path).is_file():
        raise FileNotFoundError(f"no such model file: {path}")
    try:
        trained = load_scenario_config(path) or {}
    except Exception as error:  # a file that is not an SB3 zip
        raise ValueError(f"{path} is not an SB3 model zip ({error})") from None
    env_name = trained.get("env") or args.env
    if env_name is None:
        raise ValueError(f"{path} does not record its scenario: pass --env")
    if args.env and trained.get("env") and args.env != trained["env"]:
        raise ValueError(f"{path} was trained on {trained['env']}, not {args.env}")
    env_kwargs = dict(trained.get("env_kwargs", {}))
    env_kwargs.update(_team_overrides(args, env_name))
    env = make_vec_env(env_name, 1, **env_kwargs)
    model = MACDPPO.load(path, env=env, device="cpu", trusted=args.trust_model)
    return model, env_name, env_kwargs


def evaluate_main(argv: list[str] | None = None) -> int:
    parser = evaluate_parser()
    args = parser.parse_args(argv)
    _set_threads(args.threads)
    try:
        if args.episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
        from sb3_macd.visualize import FIGURE_SUFFIXES, VIDEO_SUFFIXES, check_output, read_evaluations

        # Outputs are checked before the evaluation runs, so a typo costs nothing.
        if args.out and not pathlib.Path(args.out).resolve().parent.is_dir():
            raise ValueError(f"--out: folder {pathlib.Path(args.out).parent} does not exist")
        if args.plot:
            check_output(args.plot, FIGURE_SUFFIXES, "--plot")
        if args.plot or args.attention:
            require("matplotlib", "viz")
        if args.sweep:
            refuse_unused(
                parser, args, "with --sweep (it evaluates each cell's chosen model as trained)", EVALUATE_SWEEP_FLAGS
            )
            return sweep_evaluation(args)
        refuse_unused(parser, args, "to model zips (it is a --sweep flag)", _dests(parser) - {"sweep"})
        if not args.models:
            raise ValueError("pass model zips to evaluate, or --sweep DIR")
        paths = list(args.models)
        if args.baseline and args.baseline not in paths:
            paths.append(args.baseline)
        if args.render:
            check_output(args.render, VIDEO_SUFFIXES, "--render")
            if pathlib.Path(args.render).suffix.lower() == ".mp4":
                require("imageio.v2", "viz")
                require("imageio_ffmpeg", "viz")
        if args.attention:
            check_output(args.attention, FIGURE_SUFFIXES, "--attention")
        if args.plot:
            curves = {model_label(path): read_evaluations(path) for path in args.models}
        results, loaded = {}, {}
        for path in paths:
            model, env_name, env_kwargs = load_for_evaluation(path, args)
            loaded[path] = (model, env_name, env_kwargs)
        first_model, first_env, first_kwargs = loaded[paths[0]]
        n_agents = make_team_size(first_env, first_kwargs)
        if args.attention and not 0 <= args.agent < n_agents:
            raise ValueError(f"--agent must be in 0..{n_agents - 1} for a team of {n_agents}, got {args.agent}")
        if baseline_mismatch := [p for p in paths if loaded[p][1] != first_env]:
            if args.baseline:
                raise ValueError(f"--baseline compares models of one scenario, but {baseline_mismatch[0]} is not {first_env}")
        for path in paths:
            model, env_name, env_kwargs = loaded[path]
            result = run_episodes(
                model,
                env_name,
                env_kwargs,
                args.episodes,
                seed=args.seed,
                deterministic=not args.stochastic,
                name=model_label(path),
                edges=args.edges,
            )
            result.extra = {"model": path, "env": env_name, "env_kwargs": env_kwargs, "seed": args.seed}
            results[path] = result
    except (ValueError, FileNotFoundError, MissingExtraError) as error:
        parser.error(str(error))
    rows = [results[p] for p in paths]
    baseline = results[args.baseline] if args.baseline else None
    table = results_table(rows, baseline, fmt=args.format)
    print(table)
    if args.out:
        text = json.dumps([r.to_json() for r in rows], indent=1) if args.format == "json" else table + "\n"
        pathlib.Path(args.out).write_text(text)
    first = paths[0]
    if args.render or args.attention or args.plot:
        from sb3_macd.visualize import attention_plot, learning_curves_plot, record_episode

        model, env_name, env_kwargs = loaded[first]
        deterministic = not args.stochastic
        if args.render:
            record_episode(
                model,
                env_name,
                env_kwargs,
                args.render,
                seed=args.seed,
                deterministic=deterministic,
                show_comm_range=args.show_comm_range,
            )
            print(f"wrote {args.render}")
        if args.attention:
            attention_plot(
                model, env_name, env_kwargs, args.attention, agent=args.agent, seed=args.seed, deterministic=deterministic
            )
            print(f"wrote {args.attention}")
        if args.plot:
            learning_curves_plot(curves, args.plot)
            print(f"wrote {args.plot}")
    return 0


def sweep_evaluation(args: argparse.Namespace) -> int:
    """``evaluate.py --sweep DIR``: the tables of every finished cell, and ``--plot`` its learning curves
    (``--out`` and ``--plot`` are checked by :func:`evaluate_main`)."""
    from sb3_macd import sweeps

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


def make_team_size(env_name: str, env_kwargs: dict[str, Any]) -> int:
    from sb3_macd.envs import scenario_class

    return scenario_class(env_name).team_size(env_kwargs)
