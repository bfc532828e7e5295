"""Training configs: :class:`TrainConfig`, the typed settings of a run, read from YAML and validated.

One config is shared by ``train.py``, ``--sweep`` cells and ``--tune`` trials: each reads a YAML file over the
defaults (:func:`load_config`), changes it by the one override rule (:meth:`TrainConfig.override`), and every
config that exists has passed :meth:`TrainConfig.validate`. ``to_dict()`` is what ``config.yaml`` holds.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import yaml

from sb3_macd.envs import SCENARIOS, scenario_class
from sb3_macd.methods import COMM_BY_METHOD
from sb3_macd.seeds import check_training_seed

CONFIG_DIR = pathlib.Path(__file__).parents[1] / "configs"
#: method name -> the network's communication mode (:mod:`sb3_macd.methods`, the one home of each method)
METHODS = COMM_BY_METHOD
#: The team-size argument of each scenario (what --n-agents, --curriculum and cross-N loading change).
TEAM_SIZE_KEY = {name: cls.team_key for name, cls in SCENARIOS.items()}
#: settings that are mappings: an override merges into them instead of replacing them
MERGED = ("env_kwargs", "policy_kwargs", "algo_kwargs")
_WHOLE = ("seed", "n_envs", "total_timesteps", "eval_freq", "eval_episodes", "checkpoint_freq", "torch_threads")
_REAL = ("curriculum_threshold", "success_bonus", "coverage_bonus", "uncovered_penalty")
_REAL_OR_NONE = ("stop_success", "stop_steps", "max_minutes")


@dataclass
class TrainConfig:
    """The settings of a training run. Construction validates them; change a config with :meth:`override`."""

    #: the scenario (``navigation``, ``predator_prey``) and its keyword arguments (team size, ranges, prey, ...)
    env: str = "navigation"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    #: ``macd`` (MACD-RL), ``transfer`` (attention over everyone in range), ``full`` or ``none`` (self-loops only)
    method: str = "macd"
    #: training env ``b`` plays seed ``seed + b``; must stay below the validation range
    seed: int = 0
    n_envs: int = 32
    total_timesteps: int = 1_000_000
    #: MACDPolicy's keyword arguments (the method's ``comm`` mode is added) and MACDPPO's (schedules such as
    #: ``"lin_3e-4"`` allowed for ``learning_rate`` and ``clip_range``)
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    #: validation evaluation every ``eval_freq`` steps over ``eval_episodes`` episodes; checkpoints every
    #: ``checkpoint_freq`` steps
    eval_freq: int = 100_000
    eval_episodes: int = 50
    checkpoint_freq: int = 250_000
    #: team sizes trained in turn; each stage moves on once validation success reaches ``curriculum_threshold``
    curriculum: list[int] | None = None
    curriculum_threshold: float = 0.9
    #: end the run early (SB3's StopTrainingOnRewardThreshold, on success) once validation success at the last
    #: stage reaches this, and once this many minutes of wall-clock produced the model (recipe studies)
    stop_success: float | None = None
    #: with ``stop_success``: end only once the same evaluation's mean episode length is also at most this
    stop_steps: float | None = None
    max_minutes: float | None = None
    #: train on rewards divided by a running std of the discounted return (SB3's VecNormalize, no obs
    #: normalisation): the value targets stay O(1). Evaluation always reports raw rewards.
    normalize_reward: bool = True
    #: training-only bonus added to the team reward when an episode succeeds (evaluation never sees it)
    success_bonus: float = 0.0
    #: training-only, navigation, every step: each agent gets ``coverage_bonus`` while its landmark in the optimal
    #: matching is covered (< 0.1), minus ``uncovered_penalty`` while it is not (training.shaping.CoverageShaping;
    #: the bonus also pays for not ending an episode, the penalty for ending it)
    coverage_bonus: float = 0.0
    uncovered_penalty: float = 0.0
    torch_threads: int = 2

    def __post_init__(self) -> None:
        self.validate()

    @classmethod
    def from_dict(cls, settings: Mapping[str, Any], where: str = "config") -> TrainConfig:
        """A config from a mapping of settings over the defaults; an unknown setting is a ``ValueError``."""
        if isinstance(settings, TrainConfig):
            return settings.copy()
        if not isinstance(settings, Mapping):
            raise ValueError(f"{where}: expected a mapping of settings, got {type(settings).__name__}")
        unknown = sorted(set(settings) - set(SETTINGS))
        if unknown:
            raise ValueError(f"{where}: unknown settings {unknown}; known: {sorted(SETTINGS)}")
        return cls(**copy.deepcopy(dict(settings)))

    @classmethod
    def from_yaml(cls, path: str | os.PathLike) -> TrainConfig:
        """Read a YAML file of settings over the defaults."""
        path = pathlib.Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"config file {path} not found")
        try:
            loaded = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError as error:
            mark = getattr(error, "problem_mark", None)
            at = f" (line {mark.line + 1})" if mark is not None else ""
            raise ValueError(f"{path}: not valid YAML{at}: {getattr(error, 'problem', error)}") from None
        if not isinstance(loaded, dict):
            raise ValueError(f"{path}: expected a mapping of settings, got {type(loaded).__name__}")
        try:
            return cls.from_dict(loaded, where=str(path))
        except (TypeError, ValueError) as error:
            message = str(error)
            raise ValueError(message if message.startswith(str(path)) else f"{path}: {message}") from None

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain data (what ``config.yaml`` holds)."""
        return dataclasses.asdict(self)

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False)

    def copy(self) -> TrainConfig:
        return copy.deepcopy(self)

    def override(self, settings: Mapping[str, Any] | None = None, team: Mapping[str, int] | None = None) -> TrainConfig:
        """A new config with overrides, by the one rule that train.py's flags, sweep cells and searches share.

        ``settings`` replace settings (the mappings in :data:`MERGED` are merged key by key; a dotted key such as
        ``algo_kwargs.learning_rate`` sets one entry); ``team`` sets the team-size arguments in ``env_kwargs``, and
        an explicit team size wins over the config's curriculum unless the settings give a ``curriculum`` too.
        Unknown settings are a ``ValueError``.
        """
        data = self.to_dict()
        settings = dict(settings or {})
        for key, value in settings.items():
            head, _, entry = key.partition(".")
            if head not in SETTINGS or (entry and head not in MERGED):
                raise ValueError(f"unknown setting {key!r}; known: {sorted(SETTINGS)} (or <mapping>.<name>: {MERGED})")
            value = value.item() if hasattr(value, "item") else copy.deepcopy(value)  # numpy scalars from searchers
            if entry:
                data[head][entry] = value
            elif head in MERGED:
                if not isinstance(value, Mapping):
                    raise ValueError(f"{head} must be a mapping, got {value!r}")
                data[head] = {**data[head], **value}
            else:
                data[head] = value
        if team:
            data["env_kwargs"] = {**data["env_kwargs"], **team}
            if "curriculum" not in settings:
                data["curriculum"] = None  # an explicit team size wins over the config's curriculum
        return TrainConfig(**data)

    def validate(self) -> None:
        """Check every setting, with errors that say what is expected (whole numbers become ``int``)."""
        scenario_class(self.env)  # raises for an unknown scenario
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; expected one of {sorted(METHODS)}")
        self._validate_numbers()
        self._validate_stops()
        check_training_seed(self.seed, self.n_envs)
        for name in ("coverage_bonus", "uncovered_penalty"):
            if getattr(self, name) and self.env != "navigation":
                raise ValueError(f"{name} applies to navigation only")
        if self.curriculum is not None:
            self.curriculum = _team_sizes(self.curriculum)

    def _validate_numbers(self) -> None:
        for key in MERGED:
            if not isinstance(getattr(self, key), dict):
                raise ValueError(f"{key} must be a mapping of names to values, got {getattr(self, key)!r}")
        for key in _WHOLE:
            setattr(self, key, _whole(key, getattr(self, key)))
        for key in _REAL:
            setattr(self, key, _real(key, getattr(self, key)))
        for key in _REAL_OR_NONE:
            value = getattr(self, key)
            setattr(self, key, None if value is None else _real(key, value))
        for key in ("n_envs", "total_timesteps", "eval_freq", "eval_episodes", "checkpoint_freq", "torch_threads"):
            if getattr(self, key) < 1:
                raise ValueError(f"{key} must be >= 1, got {getattr(self, key)}")
        if not isinstance(self.normalize_reward, bool):
            raise ValueError(f"normalize_reward must be true or false, got {self.normalize_reward!r}")

    def _validate_stops(self) -> None:
        if self.stop_success is not None and not 0 < self.stop_success <= 1:
            raise ValueError(f"stop_success must be a success rate in (0, 1], got {self.stop_success}")
        if self.stop_steps is not None and (self.stop_success is None or not self.stop_steps > 0):
            raise ValueError(f"stop_steps must be > 0 and comes with stop_success, got {self.stop_steps}")
        if self.max_minutes is not None and not self.max_minutes > 0:
            raise ValueError(f"max_minutes must be > 0, got {self.max_minutes}")

    @property
    def scenario(self) -> Any:
        return scenario_class(self.env)

    @property
    def team_size(self) -> int:
        """The team size of the config's own ``env_kwargs`` (the last stage's without a curriculum)."""
        return self.scenario.team_size(self.env_kwargs)

    @property
    def team_label(self) -> str:
        """``15`` or ``5v2``: the team of the last stage (the curriculum's last size, if any)."""
        return self.scenario.team_label(self.stage_kwargs(self.curriculum[-1] if self.curriculum else None))

    @property
    def run_name(self) -> str:
        """``navigation_n6_macd_s0``, ``predator_prey_5v2_transfer_s1``: the default run folder's name."""
        label = self.scenario.team_label(self.env_kwargs)
        team = f"n{label}" if label.isdigit() else label
        return f"{self.env}_{team}_{self.method}_s{self.seed}"

    def stage_kwargs(self, size: int | None) -> dict[str, Any]:
        """The scenario arguments of a curriculum stage of team size ``size`` (None: the config's own)."""
        kwargs = dict(self.env_kwargs)
        if size is not None:
            kwargs[self.scenario.team_key] = size
        return kwargs


#: the names of a config's settings
SETTINGS = tuple(f.name for f in dataclasses.fields(TrainConfig))
#: each setting's plain default: a config written before the package gained a setting reads as this default
DEFAULTS = {f.name: f.default for f in dataclasses.fields(TrainConfig) if f.default is not dataclasses.MISSING}


def _whole(key: str, value: Any) -> int:
    whole = isinstance(value, int) or (isinstance(value, float) and value.is_integer())
    if isinstance(value, bool) or not whole:
        raise ValueError(f"{key} must be a whole number, got {value!r}")
    return int(value)


def _team_sizes(sizes: Any) -> list[int]:
    if not isinstance(sizes, (list, tuple)) or not sizes:
        raise ValueError(f"curriculum must list team sizes >= 1, got {sizes!r}")
    whole = [_whole("curriculum", n) for n in sizes]
    if min(whole) < 1:
        raise ValueError(f"curriculum must list team sizes >= 1, got {whole}")
    return whole


def _real(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{key} must be a number, got {value!r}")
    return float(value)


def default_config_path(env: str, method: str) -> pathlib.Path:
    return CONFIG_DIR / f"{env}_{method}.yaml"


def load_config(path: str | os.PathLike | None = None, env: str = "navigation", method: str = "macd") -> TrainConfig:
    """Read a YAML config (the shipped ``configs/<env>_<method>.yaml`` when ``path`` is None) over the defaults."""
    return TrainConfig.from_yaml(path if path is not None else default_config_path(env, method))


def parse_schedule(value: Any) -> Any:
    """rl-zoo3 style ``"lin_3e-4"``: linear decay from 3e-4 to 0 over training; numbers pass through."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    return value
