"""Batched particle-world scenarios and the ways in: PettingZoo ParallelEnv and SB3 VecEnv."""

from __future__ import annotations

import inspect
from typing import Any

from sb3_macd.envs.base import Scenario
from sb3_macd.envs.navigation import Navigation
from sb3_macd.envs.predator_prey import PredatorPrey

SCENARIOS: dict[str, type[Scenario]] = {cls.name: cls for cls in (Navigation, PredatorPrey)}


def scenario_class(name: str) -> type[Scenario]:
    """The scenario registered under ``name``; a ``ValueError`` lists the known names otherwise."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; expected one of {sorted(SCENARIOS)}") from None


def _arguments(cls: type[Scenario]) -> list[str]:
    """What a scenario's constructor takes besides ``n_envs`` and ``seed``: the task's settings."""
    return [key for key in inspect.signature(cls.__init__).parameters if key not in ("self", "n_envs", "seed")]


def make_scenario(name: str, n_envs: int = 1, seed: int | None = None, **kwargs: Any) -> Scenario:
    """Build scenario ``name`` with ``n_envs`` batched envs; unknown kwargs raise a ``ValueError``."""
    cls = scenario_class(name)
    accepted = set(_arguments(cls))
    unknown = sorted(set(kwargs) - accepted)
    if unknown:
        raise ValueError(f"{name} takes no argument(s) {unknown}; accepted: {sorted(accepted)}")
    return cls(n_envs=n_envs, seed=seed, **kwargs)


def task_settings(name: str, kwargs: dict[str, Any]) -> dict[str, Any]:
    """The task ``make_scenario(name, **kwargs)`` sets, every constructor default filled in, without what only shapes
    the observation (the first design's slot counts, ``legacy_slots``): two models trained on equal settings were
    trained on the same task, whatever their design."""
    cls = scenario_class(name)
    defaults = {key: value for key in _arguments(cls) if (value := cls.default(key)) is not inspect.Parameter.empty}
    return {k: v for k, v in {**defaults, **kwargs}.items() if k not in cls.legacy_slots}


__all__ = ["SCENARIOS", "Navigation", "PredatorPrey", "Scenario", "make_scenario", "scenario_class", "task_settings"]
