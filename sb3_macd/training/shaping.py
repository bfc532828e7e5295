"""Training-time reward shaping as VecEnv wrappers; evaluation never sees them (tables report the scenario's reward).

The scenario's reward prizes getting close, but barely separates 0.12 from 0.08 from a landmark, while success
needs every agent below 0.1; these terms make that threshold visible to the learner.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper


class SuccessBonus(VecEnvWrapper):
    """Adds ``bonus`` to the reward of every step that ends an episode with ``info["success"]``."""

    def __init__(self, venv: Any, bonus: float) -> None:
        super().__init__(venv)
        self.bonus = float(bonus)

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        for b in np.flatnonzero(dones):
            if infos[b].get("success"):
                rewards[b] += self.bonus
        return obs, rewards, dones, infos


class CoverageBonus(VecEnvWrapper):
    """Navigation: adds ``bonus`` times the fraction of landmarks covered (within 0.1) after every step."""

    def __init__(self, venv: Any, bonus: float) -> None:
        super().__init__(venv)
        self.bonus = float(bonus)

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        coverage = self.venv.unwrapped.scenario.coverage
        return obs, rewards + self.bonus * coverage.astype(rewards.dtype), dones, infos


def shaped(venv: Any, success_bonus: float, coverage_bonus: float) -> Any:
    """``venv`` with the config's shaping terms (each wrapper only when its bonus is set)."""
    if coverage_bonus:
        venv = CoverageBonus(venv, coverage_bonus)
    if success_bonus:
        venv = SuccessBonus(venv, success_bonus)
    return venv
