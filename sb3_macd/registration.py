"""Gymnasium registration: ``gymnasium.make("sb3_macd/Navigation-v0", n_agents=6)`` after ``import sb3_macd``.

Each registered env is one team as a single Gymnasium env (``joint_agents_v0`` over the PettingZoo env), the
interface rl-zoo3 and SB3's ``make_vec_env`` expect. For training, ``sb3_macd.make_vec_env`` steps many teams
in one numpy call and is much faster; both give the same observations for the same seed.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

#: Gymnasium id -> scenario name
ENV_IDS = {"sb3_macd/Navigation-v0": "navigation", "sb3_macd/PredatorPrey-v0": "predator_prey"}


def make_joint_env(scenario: str, render_mode: str | None = None, **kwargs: Any) -> gym.Env:
    """One team of ``scenario`` as a Gymnasium env with the joint ``Dict(obs, comm)`` observation."""
    from sb3_macd.envs.parallel import parallel_env
    from sb3_macd.wrappers import joint_agents_v0

    return joint_agents_v0(parallel_env(scenario, render_mode=render_mode, **kwargs))


def register_envs() -> None:
    """Register every scenario with Gymnasium (idempotent)."""
    for env_id, scenario in ENV_IDS.items():
        if env_id not in gym.registry:
            # The scenarios end episodes themselves and report the time limit as truncation.
            gym.register(env_id, entry_point=make_joint_env, kwargs={"scenario": scenario}, disable_env_checker=False)
