"""``train``: a run from its config into its folder, stage by stage of the curriculum, resumable.

Preparing (:func:`prepare_run`) checks every input and builds the first model in memory, before anything is
written; each stage (:func:`run_stage`) is one ``model.learn`` with the stage's callbacks
(:mod:`sb3_macd.training.callbacks`); finishing (:func:`finish_run`) evaluates the final model on the validation
seeds and writes ``training.json`` and the model card. See :mod:`sb3_macd.runs` for what the folder guarantees.
"""

from __future__ import annotations

import json
import os
import pathlib
import shlex
from dataclasses import dataclass, field
from typing import Any

import torch as th
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from sb3_macd import runs
from sb3_macd.envs.vec import make_vec_env
from sb3_macd.evaluation import results_table, run_episodes
from sb3_macd.methods import label as method_label
from sb3_macd.ppo import MACDPPO
from sb3_macd.runs import RunDir, atomic_write, save_checkpoint
from sb3_macd.seeds import VALIDATION_SEED
from sb3_macd.signals import StopRequest
from sb3_macd.training.callbacks import stage_callbacks
from sb3_macd.training.config import TrainConfig, load_config
from sb3_macd.training.models import (
    build_model,
    load_scenario_config,
    reseed_segment,
    resume_model,
    warm_start,
)
from sb3_macd.training.shaping import shaped


@dataclass
class PreparedRun:
    """A run checked and built in memory: its config, curriculum and first model; nothing written yet."""

    config: TrainConfig
    run_dir: pathlib.Path
    sizes: list[int | None]  #: the curriculum's team sizes ([None]: the config's own)
    stage: int  #: the stage to start (resume: the checkpoint's)
    model: MACDPPO
    run_state: dict[str, Any] = field(default_factory=dict)  #: the resumed checkpoint's

    def stage_env(self, index: int, reward_stats: Any = None) -> Any:
        """The training VecEnv of stage ``index``: monitored, shaped, reward-normalised as the config says."""
        return training_env(self.config, self.config.stage_kwargs(self.sizes[index]), reward_stats)


def training_env(config: TrainConfig, env_kwargs: dict[str, Any], reward_stats: Any = None) -> Any:
    """``n_envs`` teams of the scenario; ``VecMonitor`` records the scenario's own returns, lengths and success
    (before shaping); then the shaping wrappers and SB3's ``VecNormalize`` on rewards (``reward_stats``: a
    running mean-std to continue from)."""
    env = make_vec_env(config.env, config.n_envs, seed=config.seed, **env_kwargs)
    env = VecMonitor(env, info_keywords=("is_success",))
    env = shaped(env, config.success_bonus, config.coverage_bonus, config.uncovered_penalty)
    if not config.normalize_reward:
        return env
    env = VecNormalize(env, norm_obs=False, norm_reward=True, gamma=float(config.algo_kwargs.get("gamma", 0.99)))
    if reward_stats is not None:
        env.ret_rms = reward_stats
    return env


def tuned_model(
    env: str = "navigation", method: str = "macd", seed: int = 0, tensorboard_log: str | None = None, **team: int
) -> MACDPPO:
    """A ``MACDPPO`` with a shipped config's settings (``sb3_macd/configs/<env>_<method>.yaml``: network, PPO
    settings, number of teams) on that config's training env (reward normalisation and bonus included), at the
    config's team size or ``team`` (e.g. ``n_agents=15``), for ``model.learn(...)`` with any SB3 callback. The
    config's curriculum and its stops are :func:`train`'s (``train.py``), not applied here.

    >>> model = tuned_model("navigation", "transfer", n_agents=6)  # doctest: +SKIP
    >>> model.learn(50_000)  # doctest: +SKIP
    """
    config = load_config(None, env=env, method=method).override({"seed": int(seed)}, team=team or None)
    model = build_model(config, training_env(config, config.stage_kwargs(None)), run_dir=None)
    model.tensorboard_log = tensorboard_log
    return model


def prepare_run(
    config: TrainConfig | dict[str, Any],
    run_dir: pathlib.Path,
    resume: str | os.PathLike | None,
    init_from: str | os.PathLike | None,
    device: str,
    verbose: int,
    trusted: bool,
    overwrite: bool,
) -> PreparedRun:
    """Every check that can fail on bad input, and the first model, in memory, before the folder is touched."""
    config = TrainConfig.from_dict(config)  # a copy, validated
    if resume is not None and init_from is not None:
        raise ValueError("--resume continues a run and --init-from starts a new one: pass only one of them")
    th.set_num_threads(config.torch_threads)
    runs.check_run_dir(run_dir, resume, overwrite)
    sizes: list[int | None] = list(config.curriculum) if config.curriculum else [None]
    stage, run_state, reward_stats = 0, {}, None
    if resume is not None:
        run_state = runs.read_run_state(resume) or {}
        stage = min(int((load_scenario_config(resume) or {}).get("stage", run_state.get("stage", 0))), len(sizes) - 1)
        if config.normalize_reward:
            reward_stats = runs.read_checkpoint_normalizer(resume)
            if reward_stats is None:
                legacy = pathlib.Path(resume).with_name(pathlib.Path(resume).stem + ".vecnormalize.pkl")
                hint = f" ({legacy.name} is an old pickle, not read: pickles can run code)" if legacy.is_file() else ""
                raise ValueError(f"{resume} carries no reward normaliser{hint}: resuming would restart it")
    env = training_env(config, config.stage_kwargs(sizes[stage]), reward_stats)
    largest = max((n for n in sizes if n is not None), default=config.team_size)
    runs.check_memory(config.override(team={config.scenario.team_key: largest}), env.observation_space["obs"].shape[-1])
    if resume is not None:
        model = resume_model(config, resume, env, run_dir, device=device, verbose=verbose, trusted=trusted)
        model.tensorboard_purge_step = model.num_timesteps  # the killed segment's later events are dropped
        if run_state.get("timesteps", model.num_timesteps) != model.num_timesteps:
            raise ValueError(f"{resume}: its run state ({run_state['timesteps']} steps) does not match its model")
        reseed_segment(model, config.seed)
    else:
        # SB3's load reseeds every generator and the env with the *source's* seed: load the source first, so that
        # building the model seeds this run with its own.
        source = MACDPPO.load(init_from, env=env, device="cpu", trusted=trusted) if init_from is not None else None
        model = build_model(config, env, run_dir, device=device, verbose=verbose)
        if source is not None:
            warm_start(model, source)
    return PreparedRun(config, run_dir, sizes, stage, model, run_state)


def run_stage(
    run: PreparedRun,
    index: int,
    segments: runs.Segments,
    stop: StopRequest,
    progress: bool,
    on_evaluation: Any = None,
) -> str | None:
    """Train curriculum stage ``index`` to the end of the budget, its success threshold or a stop; return what
    ended it: None (the steps ran out), ``"threshold"``, ``"max_minutes"``, ``"no_threshold"`` (an earlier
    stage's budget ran out before its threshold) or ``"nothing_left"``. A stop request saves
    ``checkpoints/interrupted_<timesteps>.zip`` and raises :class:`TrainingInterrupted`."""
    config, model = run.config, run.model
    if index > run.stage:
        previous = model.get_vec_normalize_env()
        model.set_env(run.stage_env(index, previous.ret_rms if previous is not None else None))
    kwargs = config.stage_kwargs(run.sizes[index])
    model.scenario_config = {"env": config.env, "env_kwargs": kwargs, "method": config.method, "stage": index}
    remaining = config.total_timesteps - model.num_timesteps
    if remaining <= 0:
        return "nothing_left"
    last_stage = index == len(run.sizes) - 1
    callbacks = stage_callbacks(
        run.run_dir, config, kwargs, config.scenario.team_size(kwargs), index, segments, stop,
        stop_at_success=config.stop_success if last_stage else config.curriculum_threshold,
        progress=progress, on_evaluation=on_evaluation, stop_at_steps=config.stop_steps if last_stage else None,
    )  # fmt: skip
    model.learn(remaining, callback=callbacks.as_list(), reset_num_timesteps=False, tb_log_name="run")
    segments.update(model.num_timesteps)
    if stop:
        state = {"stage": index, "wall_time_min": round(segments.productive_minutes(), 2)}
        path = save_checkpoint(model, RunDir(run.run_dir).checkpoints_dir / f"interrupted_{model.num_timesteps}.zip", state)
        segments.update(model.num_timesteps)
        runs.log_event(run.run_dir, f"interrupted by {stop.reason} at {model.num_timesteps} timesteps; {resume_line(path)}")
        print(f"\ninterrupted at {model.num_timesteps} timesteps; checkpoint saved to {path}")
        raise TrainingInterrupted(path)
    if callbacks.clock.out_of_time:
        print(f"\nmax_minutes {config.max_minutes} reached at {model.num_timesteps} timesteps")
        return "max_minutes"
    if callbacks.evaluation.reached_threshold:
        if last_stage:
            steps = f" with at most {config.stop_steps} steps" if config.stop_steps is not None else ""
            print(f"\nstop_success {config.stop_success}{steps} reached at {model.num_timesteps} timesteps")
        return "threshold"
    if not last_stage:
        print(f"team size {run.sizes[index]} did not reach success {config.curriculum_threshold}; curriculum stops here")
        return "no_threshold"
    return None


def train(
    config: TrainConfig | dict[str, Any],
    run_dir: str | os.PathLike,
    resume: str | os.PathLike | None = None,
    init_from: str | os.PathLike | None = None,
    progress: bool = True,
    device: str = "cpu",
    verbose: int = 0,
    trusted: bool = False,
    overwrite: bool = False,
    on_evaluation: Any = None,
    config_changes: dict[str, Any] | None = None,
) -> pathlib.Path:
    """Train as ``config`` says (a :class:`TrainConfig`, or a mapping of its settings) into ``run_dir``; return
    the path of the final model.

    With a curriculum, each stage trains at its team size until evaluation success reaches
    ``curriculum_threshold``, then the next stage starts from the same weights; the last stage runs to
    ``total_timesteps``. SIGINT or SIGTERM saves ``checkpoints/interrupted_<timesteps>.zip`` and raises
    :class:`TrainingInterrupted`. Every input is checked, and the first model built, before anything is
    written; see :mod:`sb3_macd.runs` for what the run folder guarantees.

    :param resume: a checkpoint to continue: weights, timestep count, optimizer state, normaliser, curriculum
        stage; the hyperparameters are the config's (:func:`~sb3_macd.training.models.resume_model`)
    :param init_from: a model (any team size, same observation width) whose weights start this run
    :param device: torch device
    :param verbose: SB3 verbosity
    :param trusted: load ``resume`` / ``init_from`` with SB3's unpickling (files you trust only)
    :param overwrite: replace a run already in ``run_dir`` (otherwise that is a ``ValueError``)
    :param on_evaluation: called with each evaluation's summary (timesteps, success, steps, reward, team_size)
    :param config_changes: ``{setting: [old, new]}`` a resume makes to the run's config, recorded with its segment
    """
    run_dir = pathlib.Path(run_dir)
    run = prepare_run(config, run_dir, resume, init_from, device, verbose, trusted, overwrite)
    config, model = run.config, run.model
    lock = runs.lock_run_dir(run_dir)  # one process per run folder: a second one is refused here
    try:
        runs.claim_run_dir(run_dir, resume, overwrite)
        atomic_write(RunDir(run_dir).config_file, config.to_yaml().encode())
        if resume is not None:
            runs.truncate_evaluations(run_dir, model.num_timesteps)
        segments = runs.Segments(run_dir, model.num_timesteps, base_minutes=float(run.run_state.get("wall_time_min", 0.0)))
        if config_changes:
            segments.segment["config_changes"] = config_changes
            segments.update(model.num_timesteps)
        stop = StopRequest()
        with stop.installed():
            stopped_by = run_stages(run, segments, stop, progress, on_evaluation)
            assert model.scenario_config is not None
            state = {"stage": model.scenario_config["stage"], "wall_time_min": round(segments.productive_minutes(), 2)}
            final = save_checkpoint(model, RunDir(run_dir).model_file, state)
            segments.update(model.num_timesteps)
            incomplete = run.sizes[-1] is not None and model.scenario_config["stage"] < len(run.sizes) - 1
            finish_run(run_dir, config, model, incomplete=incomplete, stopped_by=stopped_by)
        return final
    finally:
        lock.close()


def run_stages(run: PreparedRun, segments: runs.Segments, stop: StopRequest, progress: bool, on_evaluation: Any) -> str | None:
    """The curriculum's stages from the run's own, each until it moves on; what stopped the run early
    (``"max_minutes"``, ``"stop_success"``) or None."""
    for index in range(run.stage, len(run.sizes)):
        ended = run_stage(run, index, segments, stop, progress, on_evaluation)
        last_stage = index == len(run.sizes) - 1
        if ended == "max_minutes":
            return "max_minutes"
        if ended == "threshold" and last_stage:
            return "stop_success"
        if ended in ("no_threshold", "nothing_left") or last_stage:
            return None
    return None


def finish_run(
    run_dir: pathlib.Path, config: TrainConfig, model: MACDPPO, incomplete: bool, stopped_by: str | None = None
) -> None:
    """Evaluate the final model on the validation seeds, record it in training.json, and write the model card."""
    kwargs = model.scenario_config["env_kwargs"]
    result = run_episodes(model, config.env, kwargs, config.eval_episodes, seed=VALIDATION_SEED, name="model")
    summary = result.summary()
    path = RunDir(run_dir).training_file
    record = json.loads(path.read_text())
    record.update(
        team_size=config.scenario.team_size(kwargs),
        curriculum_incomplete=bool(incomplete),
        stopped_by=stopped_by,  # "max_minutes", "stop_success" or None (the timesteps ran out)
        curriculum_threshold=config.curriculum_threshold,
        final_evaluation={
            "episodes": int(summary["episodes"]),
            "success": summary["success_mean"] / 100,
            "steps": summary["steps_mean"],
            "reward": summary["reward_mean"],
            "messages": summary["messages_mean"],
            "kept_fraction": summary["kept_fraction"],
        },
    )
    atomic_write(path, json.dumps(record, indent=1).encode())
    write_model_card(run_dir, config, model, record, results_table([result]))


def write_model_card(run_dir: pathlib.Path, config: TrainConfig, model: MACDPPO, record: dict, table: str) -> None:
    """``README.md`` in the run folder: what was trained, how, how well, and how to load it."""
    kwargs = model.scenario_config["env_kwargs"]
    lines = [
        f"# {run_dir.name}",
        "",
        f"**{method_label(config.method)}** on **{config.env}** ({', '.join(f'{k}={v}' for k, v in kwargs.items())}),"
        f" trained by `train.py` (sb3-macd) for {record['timesteps']:,} steps in {record['wall_time_min']:.1f} min"
        f" ({record['machine']}).",
        "",
    ]
    if record["curriculum_incomplete"]:
        lines += [
            f"The curriculum {config.curriculum} stopped at team size {record['team_size']}: this model is trained "
            "for that size.",
            "",
        ]
    lines += [
        f"## Evaluation ({record['final_evaluation']['episodes']} validation episodes, deterministic)",
        "",
        table,
        "",
        "`python evaluate.py model.zip` gives the paper's table on the evaluation seeds (100 episodes).",
        "",
        "## Load it",
        "",
        "```python",
        "from sb3_macd import MACDPPO, make_vec_env",
        "",
        f'env = make_vec_env("{config.env}", 4, {", ".join(f"{k}={v!r}" for k, v in kwargs.items())})',
        f'model = MACDPPO.load("{run_dir.name}/model.zip", env=env)  # PPO.load works too, for acting',
        "actions, _ = model.predict(env.reset(), deterministic=True)",
        "```",
        "",
        "## Recipe (`config.yaml`)",
        "",
        "```yaml",
        config.to_yaml().strip(),
        "```",
    ]
    (run_dir / "README.md").write_text("\n".join(lines) + "\n")


def resume_line(checkpoint: pathlib.Path) -> str:
    return f"resume with: python train.py --resume {shlex.quote(str(checkpoint))}"


class TrainingInterrupted(Exception):
    """Raised by :func:`train` after a Ctrl-C, once the checkpoint is safely on disk."""

    def __init__(self, checkpoint: pathlib.Path) -> None:
        super().__init__(f"training interrupted; checkpoint at {checkpoint}")
        self.checkpoint = checkpoint
