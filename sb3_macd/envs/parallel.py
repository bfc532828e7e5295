"""PettingZoo ``ParallelEnv`` over one scenario instance (the batched core with B = 1)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from sb3_macd.envs import make_scenario
from sb3_macd.envs.base import Scenario
from sb3_macd.envs.render import render_frame
from sb3_macd.envs.world import N_ACTIONS


class MultiAgentParallelEnv(ParallelEnv):
    """One team of a batched scenario as a PettingZoo ``ParallelEnv``.

    Agents are named ``agent_i`` (navigation) or ``predator_i`` (predator-prey; the preys are scripted).
    Each agent observes ``Box(D,)`` and acts in ``Discrete(5)``. Which agents can talk to each other is
    ``communication_matrix()`` (N x N, in ``possible_agents`` order), also given as ``infos[agent]["comm"]``
    (that agent's row). All agents finish together: on success (termination) or at the time limit
    (truncation); the final infos hold ``success``, ``steps``, ``mean_reward`` and scenario extras.
    """

    metadata = {"render_modes": ["rgb_array"], "name": "sb3_macd", "is_parallelizable": True}

    def __init__(self, scenario: Scenario, render_mode: str | None = None) -> None:
        if scenario.n_envs != 1:
            raise ValueError(f"a ParallelEnv holds one team; got a scenario with n_envs={scenario.n_envs}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.scenario = scenario
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "name": scenario.name}
        self.possible_agents = scenario.agent_names
        self.agents: list[str] = []
        self._observation_space = spaces.Box(-np.inf, np.inf, (scenario.obs_dim,), dtype=np.float32)
        self._action_space = spaces.Discrete(N_ACTIONS)
        self._comm = np.zeros((scenario.n_agents, scenario.n_agents), dtype=np.float32)

    def observation_space(self, agent: str) -> spaces.Space:
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Space:
        return self._action_space

    def communication_matrix(self) -> np.ndarray:
        """``comm[i, j] = 1`` iff agents i != j are within communication range, shape ``(N, N)``."""
        return self._comm.copy()

    def _pack(self, obs: np.ndarray, comm: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        self._comm = comm[0]
        observations = {a: obs[0, i] for i, a in enumerate(self.possible_agents)}
        infos = {a: {"comm": self._comm[i].copy()} for i, a in enumerate(self.possible_agents)}
        return observations, infos

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        if seed is not None:
            self.scenario.seed(seed)
        obs = self.scenario.reset()
        self.agents = list(self.possible_agents)
        return self._pack(obs, self.scenario.communication())

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        missing = sorted(set(self.agents) - set(actions))
        extra = sorted(set(actions) - set(self.agents))
        if missing or extra:
            raise ValueError(f"expected one action for each of {self.agents}; missing {missing}, unexpected {extra}")
        joint = np.array([[actions[a] for a in self.possible_agents]])
        result = self.scenario.step(joint)
        observations, infos = self._pack(result.obs, result.comm)
        rewards = {a: float(result.rewards[0, i]) for i, a in enumerate(self.possible_agents)}
        terminations = {a: bool(result.terminated[0]) for a in self.possible_agents}
        truncations = {a: bool(result.truncated[0]) for a in self.possible_agents}
        if result.terminated[0] or result.truncated[0]:
            for a in self.possible_agents:
                infos[a].update(result.infos[0])
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None

        return render_frame(self.scenario, 0)

    def close(self) -> None:
        pass


def parallel_env(name: str, render_mode: str | None = None, **kwargs: Any) -> MultiAgentParallelEnv:
    """A PettingZoo ``ParallelEnv`` of scenario ``name``; kwargs as for ``make_vec_env``.

    ``seed`` goes to ``reset(seed=...)``, as in PettingZoo.
    """
    if "seed" in kwargs or "n_envs" in kwargs:
        raise ValueError("parallel_env takes no seed or n_envs: it is one team; seed it with reset(seed=...)")
    return MultiAgentParallelEnv(make_scenario(name, n_envs=1, **kwargs), render_mode=render_mode)
