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
    """Navigation: after every step, ``bonus`` to each agent whose landmark in the optimal matching is covered
    (within 0.1): to its own reward (``info["agent_reward"]``, what MACDPPO's per-agent credit reads), so the
    team's reward (what SB3 sees, their mean) gains ``bonus`` times the fraction of landmarks covered."""

    def __init__(self, venv: Any, bonus: float) -> None:
        super().__init__(venv)
        self.bonus = float(bonus)

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        covered = self.bonus * self.venv.unwrapped.scenario.covered
        for info, own in zip(infos, covered):
            if "agent_reward" in info:
                info["agent_reward"] = info["agent_reward"] + own
        return obs, rewards + covered.mean(axis=1).astype(rewards.dtype), dones, infos


def shaped(venv: Any, success_bonus: float, coverage_bonus: float) -> Any:
    """``venv`` with the config's shaping terms (each wrapper only when its bonus is set)."""
    if coverage_bonus:
        venv = CoverageBonus(venv, coverage_bonus)
    if success_bonus:
        venv = SuccessBonus(venv, success_bonus)
    return venv
