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


class CoverageShaping(VecEnvWrapper):
    """Navigation, after every step, per agent by whether its landmark in the optimal matching is covered (within
    0.1): ``bonus`` if it is, minus ``penalty`` if it is not. Each agent's term goes to its own reward
    (``info["agent_reward"]``, what MACDPPO's per-agent credit reads), so the team's reward (what SB3 sees, their
    mean) gains ``bonus`` times the covered fraction minus ``penalty`` times the uncovered one.

    The bonus pays for every step an agent stays covered, so it also pays to keep an episode from ending (an
    ended success stops it; on the shipped N=15 models it taught agents to stop succeeding, RESULTS
    "design_probe", precision_n15); the penalty is a cost of every step not covered, which ending the episode
    stops, so it pays to finish."""

    def __init__(self, venv: Any, bonus: float = 0.0, penalty: float = 0.0) -> None:
        super().__init__(venv)
        self.bonus, self.penalty = float(bonus), float(penalty)

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        covered = self.venv.unwrapped.scenario.covered
        terms = np.where(covered, self.bonus, -self.penalty)
        for info, own in zip(infos, terms):
            if "agent_reward" in info:
                info["agent_reward"] = info["agent_reward"] + own
        return obs, rewards + terms.mean(axis=1).astype(rewards.dtype), dones, infos


def shaped(venv: Any, success_bonus: float, coverage_bonus: float, uncovered_penalty: float = 0.0) -> Any:
    """``venv`` with the config's shaping terms (each wrapper only when its terms are set)."""
    if coverage_bonus or uncovered_penalty:
        venv = CoverageShaping(venv, coverage_bonus, uncovered_penalty)
    if success_bonus:
        venv = SuccessBonus(venv, success_bonus)
    return venv
