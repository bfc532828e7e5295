"""Training configs: the settings of a run (``DEFAULTS``), read from YAML over the defaults and validated."""

from __future__ import annotations

import copy
import os
import pathlib
from typing import Any

import yaml

from sb3_macd.envs import SCENARIOS, scenario_class
from sb3_macd.seeds import check_training_seed

CONFIG_DIR = pathlib.Path(__file__).parents[1] / "configs"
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


#: settings that are mappings: an override merges into them instead of replacing them
MERGED = ("env_kwargs", "policy_kwargs", "algo_kwargs")


def override(
    config: dict[str, Any],
    settings: dict[str, Any] | None = None,
    team: dict[str, int] | None = None,
) -> dict[str, Any]:
    """``config`` with overrides, by the rules train.py's flags and sweep cells share, then validated.

    ``settings`` replace config settings (the mappings in :data:`MERGED` are merged key by key); ``team`` sets the
    team-size arguments in ``env_kwargs``, and an explicit team size wins over the config's curriculum unless the
    settings give a ``curriculum`` too. Unknown settings are a ``ValueError``.
    """
    config = copy.deepcopy(config)
    for key, value in (settings or {}).items():
        if key not in DEFAULTS:
            raise ValueError(f"unknown setting {key!r}; known: {sorted(DEFAULTS)}")
        if key in MERGED:
            if not isinstance(value, dict):
                raise ValueError(f"{key} must be a mapping, got {value!r}")
            config[key] = {**config[key], **value}
        else:
            config[key] = copy.deepcopy(value)
    if team:
        config["env_kwargs"] = {**config["env_kwargs"], **team}
        if "curriculum" not in (settings or {}):
            config["curriculum"] = None  # an explicit team size wins over the config's curriculum
    config["total_timesteps"] = int(config["total_timesteps"])
    return validate_config(config)


def parse_schedule(value: Any) -> Any:
    """rl-zoo3 style ``"lin_3e-4"``: linear decay from 3e-4 to 0 over training; numbers pass through."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    return value


def team_size(config: dict[str, Any]) -> int:
    return scenario_class(config["env"]).team_size(config["env_kwargs"])


def run_name(config: dict[str, Any]) -> str:
    """``navigation_n6_macd_s0``, ``predator_prey_5v2_transfer_s1``: the default run folder's name."""
    label = scenario_class(config["env"]).team_label(config["env_kwargs"])
    team = f"n{label}" if label.isdigit() else label
    return f"{config['env']}_{team}_{config['method']}_s{config['seed']}"


def stage_kwargs(config: dict[str, Any], size: int | None) -> dict[str, Any]:
    """The scenario arguments of a curriculum stage of team size ``size`` (None: the config's own)."""
    kwargs = dict(config["env_kwargs"])
    if size is not None:
        kwargs[TEAM_SIZE_KEY[config["env"]]] = size
    return kwargs
