"""Training runs: configs, run folders, evaluation during training, checkpoints, resume, warm start, curriculum.

A run folder holds::

    config.yaml          the resolved configuration (what produced this run)
    model.zip            the final model
    best_model.zip       the model with the best evaluation success so far (ties: fewer steps)
    checkpoints/         periodic checkpoints ckpt_<timesteps>.zip (and interrupted_<timesteps>.zip on Ctrl-C)
    evaluations.jsonl    one line per evaluation during training
    tb/                  TensorBoard logs
"""

from __future__ import annotations

import contextlib
import copy
import inspect
import json
import os
import pathlib
import time
from collections import deque
from collections.abc import Iterator
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor, VecNormalize

from sb3_macd.envs import SCENARIOS, scenario_class
from sb3_macd.envs.vec import make_vec_env
from sb3_macd.evaluation import run_episodes
from sb3_macd.ppo import MACDPPO
from sb3_macd.runs import RunDir
from sb3_macd.seeds import VALIDATION_SEED, check_selection_seed, check_training_seed
from sb3_macd.serialization import normalizer_from_state

CONFIG_DIR = pathlib.Path(__file__).parent / "configs"
METHODS = {"macd": "cdn", "transfer": "range", "full": "full", "none": "none"}
#: The team-size argument of each scenario (what --n-agents, --curriculum and cross-N loading change).
TEAM_SIZE_KEY = {name: cls.team_key for name, cls in SCENARIOS.items()}
DEFAULTS: dict[str, Any] = {
    "env": "navigation",
    "env_kwargs": {},
    "method": "macd",
    "seed": 0,
    "n_envs": 32,
    "total_timesteps": 1_000_000,
    "policy_kwargs": {},
    "algo_kwargs": {},
    "eval_freq": 100_000,
    "eval_episodes": 50,
    "checkpoint_freq": 250_000,
    "curriculum": None,
    "curriculum_threshold": 0.9,
    # End the run early (SB3's StopTrainingOnRewardThreshold, on success): once evaluation success at the last
    # stage reaches this, and once this many minutes of wall-clock produced the model (recipe studies).
    "stop_success": None,
    "max_minutes": None,
    # Train on rewards divided by a running std of the discounted return (SB3's VecNormalize, no obs
    # normalisation). The value targets then stay O(1), so the value loss does not swamp the shared
    # network's gradient under max_grad_norm. Evaluation always reports raw rewards.
    "normalize_reward": True,
    # Training-only bonus added to the team reward when an episode succeeds (0: the scenario's reward as is).
    # Evaluation never sees it: tables always report the scenario's own reward.
    "success_bonus": 0.0,
    # Training-only, navigation: this times the fraction of landmarks covered (< 0.1) added every step.
    "coverage_bonus": 0.0,
    "torch_threads": 2,
}


def default_config_path(env: str, method: str) -> pathlib.Path:
    return CONFIG_DIR / f"{env}_{method}.yaml"


def load_config(path: str | os.PathLike | None = None, env: str = "navigation", method: str = "macd") -> dict[str, Any]:
    """Read a YAML config (the shipped ``configs/<env>_<method>.yaml`` when ``path`` is None) over the defaults."""
    path = pathlib.Path(path) if path is not None else default_config_path(env, method)
    if not path.is_file():
        raise FileNotFoundError(f"config file {path} not found")
    try:
        loaded = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as error:
        where = getattr(error, "problem_mark", None)
        at = f" (line {where.line + 1})" if where is not None else ""
        raise ValueError(f"{path}: not valid YAML{at}: {getattr(error, 'problem', error)}") from None
    if not isinstance(loaded, dict):
        raise ValueError(f"{path}: expected a mapping of settings, got {type(loaded).__name__}")
    unknown = sorted(set(loaded) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"{path}: unknown settings {unknown}; known: {sorted(DEFAULTS)}")
    config = copy.deepcopy(DEFAULTS)
    config.update(loaded)
    return validate_config(config)


def validate_config(config: dict[str, Any]) -> dict[str, Any]:
    """Check names early, with errors that say what is expected."""
    scenario_class(config["env"])  # raises for an unknown scenario
    for key in ("env_kwargs", "policy_kwargs", "algo_kwargs"):
        if not isinstance(config[key], dict):
            raise ValueError(f"{key} must be a mapping of names to values, got {config[key]!r}")
    if config["method"] not in METHODS:
        raise ValueError(f"unknown method {config['method']!r}; expected one of {sorted(METHODS)}")
    for key in ("n_envs", "total_timesteps", "eval_freq", "eval_episodes", "checkpoint_freq"):
        if int(config[key]) < 1:
            raise ValueError(f"{key} must be >= 1, got {config[key]}")
    if config["stop_success"] is not None and not 0 < float(config["stop_success"]) <= 1:
        raise ValueError(f"stop_success must be a success rate in (0, 1], got {config['stop_success']}")
    if config["max_minutes"] is not None and not float(config["max_minutes"]) > 0:
        raise ValueError(f"max_minutes must be > 0, got {config['max_minutes']}")
    check_training_seed(config["seed"], config["n_envs"])
    if config["coverage_bonus"] and config["env"] != "navigation":
        raise ValueError("coverage_bonus applies to navigation only")
    if config["curriculum"] is not None:
        sizes = [int(n) for n in config["curriculum"]]
        if not sizes or min(sizes) < 1:
            raise ValueError(f"curriculum must list team sizes >= 1, got {config['curriculum']}")
        config["curriculum"] = sizes
    return config


def parse_schedule(value: Any) -> Any:
    """rl-zoo3 style ``"lin_3e-4"``: linear decay from 3e-4 to 0 over training; numbers pass through."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    return value


def _default_kwarg(env: str, key: str) -> Any:
    return scenario_class(env).default(key)


def team_size(config: dict[str, Any]) -> int:
    return scenario_class(config["env"]).team_size(config["env_kwargs"])


def run_name(config: dict[str, Any]) -> str:
    kw = config["env_kwargs"]
    if config["env"] == "predator_prey":
        team = f"{kw.get('n_predators', _default_kwarg('predator_prey', 'n_predators'))}v"
        team += str(kw.get("n_preys", _default_kwarg("predator_prey", "n_preys")))
    else:
        team = f"n{team_size(config)}"
    return f"{config['env']}_{team}_{config['method']}_s{config['seed']}"


def load_vec_normalize(path: str | os.PathLike, venv: Any) -> VecNormalize:
    """An SB3 ``VecNormalize`` (reward normalisation only, as in training) over ``venv``, from a model zip saved
    by train.py (the normaliser travels inside it) or a ``.normalizer.json`` file."""
    import zipfile

    from sb3_macd.runs import NORMALIZER
    from sb3_macd.serialization import read_extra

    state = read_extra(path, NORMALIZER) if zipfile.is_zipfile(path) else json.loads(pathlib.Path(path).read_text())
    if state is None:
        raise ValueError(f"{path} carries no reward normaliser")
    env = VecNormalize(
        venv,
        norm_obs=False,
        norm_reward=True,
        gamma=state["gamma"],
        epsilon=state["epsilon"],
        clip_reward=state["clip_reward"],
    )
    env.ret_rms = normalizer_from_state(state, str(path))
    return env


def atomic_save(model: MACDPPO, path: pathlib.Path, run_state: dict[str, Any] | None = None) -> pathlib.Path:
    """Save ``model`` with its reward normaliser and run state as one zip, renamed into place (see runs.py)."""
    from sb3_macd.runs import save_checkpoint

    return save_checkpoint(model, pathlib.Path(path), run_state or {})


class SuccessBonus(VecEnvWrapper):
    """Training-time shaping: ``bonus`` on every step that ends an episode with ``info["success"]``, and
    ``coverage_bonus`` times the fraction of landmarks covered after each step (navigation).

    The scenario's own reward prizes getting close, but barely separates 0.12 from 0.08 from a landmark,
    while success needs every agent below 0.1; these terms make that threshold visible to the learner.
    """

    def __init__(self, venv: Any, bonus: float, coverage_bonus: float = 0.0) -> None:
        super().__init__(venv)
        self.bonus = float(bonus)
        self.coverage_bonus = float(coverage_bonus)

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        if self.coverage_bonus:
            rewards = rewards + self.coverage_bonus * self.venv.unwrapped.scenario.coverage.astype(rewards.dtype)
        for b in np.flatnonzero(dones):
            if infos[b].get("success"):
                rewards[b] += self.bonus
        return obs, rewards, dones, infos


class TrainingMonitor(BaseCallback):
    """Evaluation, best model, checkpoints, progress bar with the live success rate, and curriculum stop.

    :param run_dir: the run folder
    :param config: resolved config (scenario and evaluation settings)
    :param env_kwargs: scenario kwargs of the current stage
    :param stop_at_success: end ``learn()`` once evaluation success reaches this (curriculum), or None
    :param progress: show a progress bar
    """

    def __init__(
        self,
        run_dir: pathlib.Path,
        config: dict[str, Any],
        env_kwargs: dict[str, Any],
        stop_at_success: float | None = None,
        progress: bool = True,
        stop: Any = None,
        segments: Any = None,
        stage: int = 0,
        on_evaluation: Any = None,
    ) -> None:
        super().__init__()
        self.on_evaluation = on_evaluation
        self.stop = stop
        self.segments = segments
        self.stage = stage
        self.run_dir = run_dir
        self.config = config
        self.env_kwargs = env_kwargs
        self.stop_at_success = stop_at_success
        self.progress = progress
        self.recent_success: deque[float] = deque(maxlen=200)
        self.recent_steps: deque[float] = deque(maxlen=200)
        self.best = _read_best(run_dir)
        self.last_eval: dict[str, float] | None = None
        self.reached_threshold = False
        self.out_of_time = False
        self._next_eval = self._next_ckpt = 0
        self._bar = None
        self._t0 = self._last_heartbeat = time.time()

    def _on_training_start(self) -> None:
        n = self.model.num_timesteps
        self._next_eval = (n // self.config["eval_freq"] + 1) * self.config["eval_freq"]
        self._next_ckpt = (n // self.config["checkpoint_freq"] + 1) * self.config["checkpoint_freq"]
        if self.progress:
            from tqdm.auto import tqdm

            total = self.locals.get("total_timesteps", self.config["total_timesteps"])
            self._bar = tqdm(total=total, initial=n, unit="step", dynamic_ncols=True, mininterval=1.0)

    def run_state(self) -> dict[str, Any]:
        """What a checkpoint records beside the model: the curriculum stage and the wall-clock that produced it."""
        minutes = self.segments.productive_minutes() if self.segments is not None else 0.0
        return {"stage": self.stage, "wall_time_min": round(minutes, 2)}

    def _checkpoint(self, path: pathlib.Path) -> None:
        atomic_save(self.model, path, self.run_state())
        if self.segments is not None:
            self.segments.update(self.model.num_timesteps)

    def _on_step(self) -> bool:
        if self.stop:  # SIGINT / SIGTERM: train() saves a checkpoint once learn() has returned
            return False
        budget = self.config["max_minutes"]
        if budget is not None and self.segments is not None and self.segments.productive_minutes() >= budget:
            self.out_of_time = True
            return False
        if self.segments is not None and time.time() - self._last_heartbeat > 30:
            # training.json keeps this segment's time even if the process is killed before the next checkpoint
            self._last_heartbeat = time.time()
            self.segments.update(self.model.num_timesteps)
        for info in self.locals["infos"]:
            if "success" in info:
                self.recent_success.append(float(info["success"]))
                self.recent_steps.append(float(info["steps"]))
        n = self.model.num_timesteps
        if self._bar is not None:
            self._bar.update(n - self._bar.n)
            postfix = {"succ": f"{np.mean(self.recent_success):.2f}" if self.recent_success else "-"}
            if self.recent_steps:
                postfix["steps"] = f"{np.mean(self.recent_steps):.1f}"
            if self.last_eval:
                postfix["eval"] = f"{self.last_eval['success']:.2f}"
            self._bar.set_postfix(postfix, refresh=False)
        if n >= self._next_ckpt:
            self._next_ckpt += self.config["checkpoint_freq"]
            self._checkpoint(self.run_dir / "checkpoints" / f"ckpt_{n}.zip")
        if n >= self._next_eval:
            self._next_eval += self.config["eval_freq"]
            return self.evaluate()
        return True

    def evaluate(self) -> bool:
        result = run_episodes(
            self.model, self.config["env"], self.env_kwargs, self.config["eval_episodes"], seed=VALIDATION_SEED
        )
        summary = {
            "timesteps": int(self.model.num_timesteps),
            "wall_time": round(time.time() - self._t0, 1),
            # minutes of wall-clock that produced this model, across curriculum stages and resumed segments
            "wall_time_min": round(self.segments.productive_minutes(), 2) if self.segments is not None else None,
            "team_size": int(self.env_kwargs.get(TEAM_SIZE_KEY[self.config["env"]], 0)),
            "success": float(result.success.mean()),
            "steps": float(result.steps.mean()),
            "reward": float(result.reward.mean()),
            "train_success": float(np.mean(self.recent_success)) if self.recent_success else None,
        }
        self.last_eval = summary
        for key in ("success", "steps", "reward"):
            self.logger.record(f"eval/{key}", summary[key])
        with open(RunDir(self.run_dir).evaluations_file, "a") as f:
            f.write(json.dumps(summary) + "\n")
        key = (summary["team_size"], summary["success"], -summary["steps"])
        if self.best is None or key >= tuple(self.best["key"]):
            self.best = {"key": list(key), **summary}
            atomic_save(self.model, self.run_dir / "best_model.zip", self.run_state())
            (self.run_dir / "best_model.json").write_text(json.dumps(self.best, indent=1))
        if self.on_evaluation is not None:
            self.on_evaluation(summary)
        if self.stop_at_success is not None and summary["success"] >= self.stop_at_success:
            self.reached_threshold = True
            return False
        return True

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _read_best(run_dir: pathlib.Path) -> dict[str, Any] | None:
    path = run_dir / "best_model.json"
    return json.loads(path.read_text()) if path.is_file() else None


def build_model(config: dict[str, Any], env: Any, run_dir: pathlib.Path, device: str = "cpu", verbose: int = 0) -> MACDPPO:
    algo_kwargs, policy_kwargs = _config_kwargs(config)
    with _kwargs_errors():
        return _build(config, env, run_dir, device, verbose, algo_kwargs, policy_kwargs)


def _config_kwargs(config: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The config's MACDPPO and policy kwargs (schedules parsed, the method's comm mode), names checked."""
    algo_kwargs = {k: parse_schedule(v) for k, v in config["algo_kwargs"].items()}
    policy_kwargs = {"comm": METHODS[config["method"]], **config["policy_kwargs"]}
    _check_kwargs(algo_kwargs, policy_kwargs)
    return algo_kwargs, policy_kwargs


@contextlib.contextmanager
def _kwargs_errors() -> Iterator[None]:
    """A bad value in algo_kwargs / policy_kwargs as one ``ValueError`` line."""
    try:
        yield
    except (TypeError, AssertionError, ValueError) as error:
        raise ValueError(f"algo_kwargs / policy_kwargs: {str(error).splitlines()[0] or type(error).__name__}") from None


def resume_model(
    config: dict[str, Any], resume: Any, env: Any, run_dir: pathlib.Path, device: str, verbose: int, trusted: bool
) -> MACDPPO:
    """Load ``resume`` to continue with the config's hyperparameters, not the checkpoint's (as rl-zoo3 does).

    PPO's and MACDPPO's settings (``n_epochs``, ``batch_size``, ``cd_kl_weight``, the budget, ...), the schedules
    and the policy kwargs all come from the config, so that a resumed run trains as its ``config.yaml`` says; the
    weights, optimizer state, timestep count and Lagrange multiplier come from the checkpoint. Policy kwargs that
    change the network's shape are refused with a ``ValueError``.
    """
    from sb3_macd.serialization import read_data

    algo_kwargs, policy_kwargs = _config_kwargs(config)
    with _kwargs_errors():  # the checks a new model makes, without building one
        probe = MACDPPO("MACDPolicy", env, policy_kwargs=policy_kwargs, _init_setup_model=False, **algo_kwargs)
    # Every hyperparameter as a new model from this config would have it (defaults for what the config leaves out);
    # the schedules are set by apply_schedules, the rollout buffer's class is the checkpoint's.
    settings = {name: getattr(probe, name) for name in _hyperparameter_names() if hasattr(probe, name)}
    saved = read_data(resume).get("policy_kwargs")
    saved = dict(saved) if isinstance(saved, dict) else {}
    changed = {**saved, **policy_kwargs}  # what the config leaves out stays as saved
    objects = {"policy_kwargs": changed} if changed != saved else {}
    try:
        model = MACDPPO.load(
            resume,
            env=env,
            device=device,
            trusted=trusted,
            custom_objects=objects,
            tensorboard_log=str(run_dir / "tb"),
            verbose=verbose,
            **settings,
        )
    except RuntimeError as error:  # the saved weights do not fit the network these policy kwargs build
        first = str(error).splitlines()[0]
        raise ValueError(f"{resume}: its weights do not fit the config's policy_kwargs ({first})") from None
    apply_schedules(model, config)
    return model


def _algo_kwarg_names() -> set[str]:
    """What a config's ``algo_kwargs`` may hold: MACDPPO's and PPO's arguments."""
    from stable_baselines3 import PPO

    names = set(inspect.signature(MACDPPO.__init__).parameters) | set(inspect.signature(PPO.__init__).parameters)
    return names - {"self", "policy", "env", "kwargs", "policy_kwargs", "seed", "tensorboard_log", "verbose", "device"}


def _hyperparameter_names() -> set[str]:
    """The algo kwargs a resume sets on the loaded model (the schedules are set by ``apply_schedules``)."""
    schedules = {"learning_rate", "clip_range", "clip_range_vf"}
    return _algo_kwarg_names() - schedules - {"rollout_buffer_class", "rollout_buffer_kwargs", "_init_setup_model"}


def _check_kwargs(algo_kwargs: dict[str, Any], policy_kwargs: dict[str, Any]) -> None:
    """Unknown algo_kwargs / policy_kwargs names, with the accepted ones."""
    from sb3_macd.policies import MACDFeaturesExtractor, MACDPolicy

    algo_names = _algo_kwarg_names()
    unknown = sorted(set(algo_kwargs) - algo_names)
    if unknown:
        raise ValueError(f"unknown algo_kwargs {unknown}; accepted: {sorted(algo_names)}")
    policy_names = set(inspect.signature(MACDPolicy.__init__).parameters) | set(
        inspect.signature(MACDFeaturesExtractor.__init__).parameters
    )
    policy_names |= {"ortho_init", "optimizer_class", "optimizer_kwargs", "normalize_images", "log_std_init"}
    policy_names -= {"self", "observation_space", "action_space", "lr_schedule", "kwargs"}
    unknown = sorted(set(policy_kwargs) - policy_names)
    if unknown:
        raise ValueError(f"unknown policy_kwargs {unknown}; accepted: {sorted(policy_names)}")


def _build(config, env, run_dir, device, verbose, algo_kwargs, policy_kwargs) -> MACDPPO:
    return MACDPPO(
        "MACDPolicy",
        env,
        policy_kwargs=policy_kwargs,
        seed=config["seed"],
        tensorboard_log=str(run_dir / "tb"),
        verbose=verbose,
        device=device,
        **algo_kwargs,
    )


def apply_schedules(model: MACDPPO, config: dict[str, Any]) -> None:
    """Set the learning-rate and clip-range schedules from the config (a safely loaded model has constants)."""
    from stable_baselines3.common.utils import FloatSchedule

    algo = config["algo_kwargs"]
    model.learning_rate = parse_schedule(algo.get("learning_rate", 3e-4))
    model._setup_lr_schedule()
    model.clip_range = FloatSchedule(parse_schedule(algo.get("clip_range", 0.2)))
    vf = algo.get("clip_range_vf")
    model.clip_range_vf = None if vf is None else FloatSchedule(parse_schedule(vf))


def stage_kwargs(config: dict[str, Any], size: int | None) -> dict[str, Any]:
    kwargs = dict(config["env_kwargs"])
    if size is not None:
        kwargs[TEAM_SIZE_KEY[config["env"]]] = size
    return kwargs


def train(
    config: dict[str, Any],
    run_dir: str | os.PathLike,
    resume: str | os.PathLike | None = None,
    init_from: str | os.PathLike | None = None,
    progress: bool = True,
    device: str = "cpu",
    verbose: int = 0,
    trusted: bool = False,
    overwrite: bool = False,
    on_evaluation: Any = None,
) -> pathlib.Path:
    """Train as ``config`` says into ``run_dir``; return the path of the final model.

    With a curriculum, each stage trains at its team size until evaluation success reaches
    ``curriculum_threshold``, then the next stage starts from the same weights; the last stage runs to
    ``total_timesteps``. SIGINT or SIGTERM saves ``checkpoints/interrupted_<timesteps>.zip`` and raises
    :class:`TrainingInterrupted`. Every input is checked, and the first model built, before anything is
    written; see :mod:`sb3_macd.runs` for what the run folder guarantees.

    :param resume: a checkpoint to continue: weights, timestep count, optimizer state, normaliser, curriculum
        stage; the hyperparameters are the config's (:func:`resume_model`)
    :param init_from: a model (any team size, same observation width) whose weights start this run
    :param device: torch device
    :param verbose: SB3 verbosity
    :param trusted: load ``resume`` / ``init_from`` with SB3's unpickling (files you trust only)
    :param overwrite: replace a run already in ``run_dir`` (otherwise that is a ``ValueError``)
    :param on_evaluation: called with each evaluation's summary (timesteps, success, steps, reward, team_size)
    """
    import torch as th

    from sb3_macd import runs

    config = validate_config(copy.deepcopy(config))
    if resume is not None and init_from is not None:
        raise ValueError("--resume continues a run and --init-from starts a new one: pass only one of them")
    th.set_num_threads(int(config["torch_threads"]))
    run_dir = pathlib.Path(run_dir)
    runs.check_run_dir(run_dir, resume, overwrite)

    sizes: list[int | None] = list(config["curriculum"]) if config["curriculum"] else [None]
    stage, run_state, reward_stats = 0, {}, None
    if resume is not None:
        run_state = runs.read_run_state(resume) or {}
        stage = int((load_scenario_config(resume) or {}).get("stage", run_state.get("stage", 0)))
        stage = min(stage, len(sizes) - 1)
        if config["normalize_reward"]:
            reward_stats = runs.read_checkpoint_normalizer(resume)
            if reward_stats is None:
                legacy = pathlib.Path(resume).with_name(pathlib.Path(resume).stem + ".vecnormalize.pkl")
                hint = f" ({legacy.name} is an old pickle, not read: pickles can run code)" if legacy.is_file() else ""
                raise ValueError(f"{resume} carries no reward normaliser{hint}: resuming would restart it")

    def stage_env(index: int, stats: Any = None):
        env = make_vec_env(config["env"], config["n_envs"], seed=config["seed"], **stage_kwargs(config, sizes[index]))
        # The scenario's own episode returns and lengths (before shaping) in rollout/ep_rew_mean and ep_len_mean,
        # and the success rate from info["is_success"] in rollout/success_rate.
        env = VecMonitor(env, info_keywords=("is_success",))
        if config["success_bonus"] or config["coverage_bonus"]:
            env = SuccessBonus(env, config["success_bonus"], config["coverage_bonus"])
        if not config["normalize_reward"]:
            return env
        gamma = float(config["algo_kwargs"].get("gamma", 0.99))
        env = VecNormalize(env, norm_obs=False, norm_reward=True, gamma=gamma)
        if stats is not None:
            env.ret_rms = stats
        return env

    # Everything that can fail on bad input happens here, in memory, before the folder is touched.
    largest = max((n for n in sizes if n is not None), default=team_size(config))
    env = stage_env(stage, reward_stats)
    runs.check_memory({**config, "env_kwargs": stage_kwargs(config, largest)}, env.observation_space["obs"].shape[-1])
    if resume is not None:
        model = resume_model(config, resume, env, run_dir, device=device, verbose=verbose, trusted=trusted)
        model.tensorboard_purge_step = model.num_timesteps  # the killed segment's later events are dropped
        if run_state.get("timesteps", model.num_timesteps) != model.num_timesteps:
            raise ValueError(f"{resume}: its run state ({run_state['timesteps']} steps) does not match its model")
    else:
        model = build_model(config, env, run_dir, device=device, verbose=verbose)
        if init_from is not None:
            warm_start(model, MACDPPO.load(init_from, env=env, device="cpu", trusted=trusted))

    lock = runs.lock_run_dir(run_dir)  # one process per run folder: a second one is refused here
    try:
        runs.claim_run_dir(run_dir, resume, overwrite)
        runs.atomic_write(run_dir / "config.yaml", yaml.safe_dump(config, sort_keys=False).encode())
        if resume is not None:
            runs.truncate_evaluations(run_dir, model.num_timesteps)
        segments = runs.Segments(run_dir, model.num_timesteps, base_minutes=float(run_state.get("wall_time_min", 0.0)))
        stop = runs.StopRequest()
        stopped_by = None
        with stop.installed():
            for index in range(stage, len(sizes)):
                if index > stage:
                    previous = model.get_vec_normalize_env()
                    model.set_env(stage_env(index, previous.ret_rms if previous is not None else None))
                kwargs = stage_kwargs(config, sizes[index])
                model.scenario_config = {
                    "env": config["env"],
                    "env_kwargs": kwargs,
                    "method": config["method"],
                    "stage": index,
                }
                remaining = int(config["total_timesteps"]) - model.num_timesteps
                if remaining <= 0:
                    break
                last_stage = index == len(sizes) - 1
                monitor = TrainingMonitor(
                    run_dir,
                    config,
                    kwargs,
                    stop_at_success=config["stop_success"] if last_stage else config["curriculum_threshold"],
                    progress=progress,
                    stop=stop,
                    segments=segments,
                    stage=index,
                    on_evaluation=on_evaluation,
                )
                model.learn(remaining, callback=monitor, reset_num_timesteps=False, tb_log_name="run")
                segments.update(model.num_timesteps)
                if stop:
                    path = atomic_save(
                        model, run_dir / "checkpoints" / f"interrupted_{model.num_timesteps}.zip", monitor.run_state()
                    )
                    segments.update(model.num_timesteps)
                    print(f"\ninterrupted at {model.num_timesteps} timesteps; checkpoint saved to {path}")
                    raise TrainingInterrupted(path)
                if monitor.out_of_time:
                    stopped_by = "max_minutes"
                    print(f"\nmax_minutes {config['max_minutes']} reached at {model.num_timesteps} timesteps")
                    break
                if last_stage and monitor.reached_threshold:
                    stopped_by = "stop_success"
                    print(f"\nstop_success {config['stop_success']} reached at {model.num_timesteps} timesteps")
                if not last_stage and not monitor.reached_threshold:
                    print(
                        f"team size {sizes[index]} did not reach success {config['curriculum_threshold']}; "
                        "curriculum stops here"
                    )
                    break
            assert model.scenario_config is not None
            state = {"stage": model.scenario_config["stage"], "wall_time_min": round(segments.productive_minutes(), 2)}
            final = atomic_save(model, run_dir / "model.zip", state)
            segments.update(model.num_timesteps)
            incomplete = sizes[-1] is not None and model.scenario_config["stage"] < len(sizes) - 1
            finish_run(run_dir, config, model, incomplete=incomplete, stopped_by=stopped_by)
        return final
    finally:
        lock.close()


def finish_run(
    run_dir: pathlib.Path, config: dict[str, Any], model: MACDPPO, incomplete: bool, stopped_by: str | None = None
) -> None:
    """Evaluate the final model on the validation seeds, record it in training.json, and write the model card."""
    from sb3_macd.evaluation import results_table

    kwargs = model.scenario_config["env_kwargs"]
    result = run_episodes(model, config["env"], kwargs, config["eval_episodes"], seed=VALIDATION_SEED, name="model")
    summary = result.summary()
    path = RunDir(run_dir).training_file
    record = json.loads(path.read_text())
    record.update(
        team_size=scenario_class(config["env"]).team_size(kwargs),
        curriculum_incomplete=bool(incomplete),
        stopped_by=stopped_by,  # "max_minutes", "stop_success" or None (the timesteps ran out)
        curriculum_threshold=config["curriculum_threshold"],
        final_evaluation={
            "episodes": int(summary["episodes"]),
            "success": summary["success_mean"] / 100,
            "steps": summary["steps_mean"],
            "reward": summary["reward_mean"],
            "messages": summary["messages_mean"],
            "kept_fraction": summary["kept_fraction"],
        },
    )
    from sb3_macd.runs import atomic_write

    atomic_write(path, json.dumps(record, indent=1).encode())
    write_model_card(run_dir, config, model, record, results_table([result]))


def write_model_card(run_dir: pathlib.Path, config: dict[str, Any], model: MACDPPO, record: dict, table: str) -> None:
    """``README.md`` in the run folder: what was trained, how, how well, and how to load it."""
    method = {"macd": "MACD-RL", "transfer": "TRANSFER", "full": "attention over all agents", "none": "no communication"}
    kwargs = model.scenario_config["env_kwargs"]
    lines = [
        f"# {run_dir.name}",
        "",
        f"**{method[config['method']]}** on **{config['env']}** ({', '.join(f'{k}={v}' for k, v in kwargs.items())}),"
        f" trained by `train.py` (sb3-macd) for {record['timesteps']:,} steps in {record['wall_time_min']:.1f} min"
        f" ({record['machine']}).",
        "",
    ]
    if record["curriculum_incomplete"]:
        lines += [
            f"The curriculum {config['curriculum']} stopped at team size {record['team_size']}: this model is trained "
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
        f'env = make_vec_env("{config["env"]}", 4, {", ".join(f"{k}={v!r}" for k, v in kwargs.items())})',
        f'model = MACDPPO.load("{run_dir.name}/model.zip", env=env)  # PPO.load works too, for acting',
        "actions, _ = model.predict(env.reset(), deterministic=True)",
        "```",
        "",
        "## Recipe (`config.yaml`)",
        "",
        "```yaml",
        yaml.safe_dump(config, sort_keys=False).strip(),
        "```",
    ]
    (run_dir / "README.md").write_text("\n".join(lines) + "\n")


#: Parameters a warm start may leave at their fresh initialisation: the CDN's map f, whose
#: parametrisation ("monotone" or "mlp") the new run may change, and the KL scale that goes with it.
_WARM_START_OPTIONAL = ("features_extractor.cdn.edge_fn.", "features_extractor.cdn.kl_scale")


def warm_start(model: MACDPPO, source: MACDPPO) -> list[str]:
    """Copy ``source``'s policy weights into ``model``; return the names left at their initialisation.

    Only the CDN's edge map f (and its KL scale) may differ, so that a model trained with one f warm-starts
    a run with another; any other difference is a ``ValueError``.
    """
    result = model.policy.load_state_dict(source.policy.state_dict(), strict=False)
    names = list(result.missing_keys) + list(result.unexpected_keys)
    # SB3 also lists the shared extractor under pi_/vf_features_extractor: the same tensors.
    wrong = [name for name in names if not name.removeprefix("pi_").removeprefix("vf_").startswith(_WARM_START_OPTIONAL)]
    if wrong:
        raise ValueError(f"the warm-start model's network does not match this run's (differs in {wrong[:4]})")
    fresh = [name for name in result.missing_keys if name.startswith("features_extractor.")]
    if fresh:
        print(f"warm start: {', '.join(fresh)} start fresh (edge map f differs from the source model's)")
    return fresh


def load_scenario_config(path: str | os.PathLike) -> dict[str, Any] | None:
    """The scenario a saved model was trained on (``{"env", "env_kwargs", "method", "stage"}``), if recorded."""
    from sb3_macd.serialization import read_data

    scenario = read_data(path).get("scenario_config")  # plain JSON: nothing is unpickled
    return scenario if isinstance(scenario, dict) else None


class TrainingInterrupted(Exception):
    """Raised by :func:`train` after a Ctrl-C, once the checkpoint is safely on disk."""

    def __init__(self, checkpoint: pathlib.Path) -> None:
        super().__init__(f"training interrupted; checkpoint at {checkpoint}")
        self.checkpoint = checkpoint


def model_candidates(run_dir: pathlib.Path) -> list[pathlib.Path]:
    """What the checkpoint rule chooses among: ``best_model.zip``, the last four checkpoints, ``model.zip``."""
    from sb3_macd.runs import read_run_state

    checkpoints = sorted(run_dir.glob("checkpoints/ckpt_*.zip"), key=lambda p: read_run_state(p)["timesteps"])
    found = [run_dir / "best_model.zip", *checkpoints[-4:], run_dir / "model.zip"]
    return [p for p in found if p.is_file()]


def evaluate_saved_model(
    path: str | os.PathLike, episodes: int, seed: int, name: str = "model", **env_overrides: Any
) -> tuple[Any, MACDPPO]:
    """Load a model zip and run ``episodes`` episodes on seeds ``seed + k`` of the scenario it was trained on
    (``env_overrides`` change its scenario arguments); return the ``EpisodeResults`` and the model."""
    scenario = load_scenario_config(path)
    env_kwargs = {**scenario["env_kwargs"], **env_overrides}
    model = MACDPPO.load(path, env=make_vec_env(scenario["env"], 1, **env_kwargs), device="cpu")
    return run_episodes(model, scenario["env"], env_kwargs, episodes, seed=seed, name=name), model


def choose_model(
    run_dir: str | os.PathLike, episodes: int = 300, seed: int = VALIDATION_SEED
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The checkpoint rule, the same for every method: among :func:`model_candidates`, the highest success on
    ``episodes`` validation episodes (seeds ``VALIDATION_SEED + k``, apart from training and from the tables'
    evaluation seeds), then the fewest steps. Returns the chosen candidate's scores and everyone's."""
    check_selection_seed(seed, episodes)
    run_dir = pathlib.Path(run_dir)
    scores = []
    for path in model_candidates(run_dir):
        result, model = evaluate_saved_model(path, episodes, seed)
        s = result.summary()
        scores.append(
            {
                "file": str(path.relative_to(run_dir)),
                "timesteps": int(model.num_timesteps),
                "success": s["success_mean"] / 100,
                "steps": round(s["steps_mean"], 3),
                "kept_fraction": round(s["kept_fraction"], 3),
            }
        )
    if not scores:
        raise ValueError(f"{run_dir} holds no model to choose from")
    return max(scores, key=lambda r: (r["success"], -r["steps"])), scores
