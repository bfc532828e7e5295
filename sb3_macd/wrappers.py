"""``joint_agents_v0``: a PettingZoo ``ParallelEnv`` team as one Gymnasium env (SuperSuit-style wrapper)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

CommFn = Callable[[ParallelEnv], np.ndarray]
OtherPolicy = Callable[[str, Any], Any]


class JointAgentsEnv(gym.Env):
    """All agents of one team of a ``ParallelEnv`` as a single Gymnasium env.

    Observation ``Dict(obs=Box(N, D), comm=Box(0, 1, (N, N)))``: the team's observations stacked in team
    order, and which agents can communicate (``comm[i, j] = 1`` for i != j). Action ``MultiDiscrete([n] * N)``,
    decoded into one ``Discrete(n)`` action per agent. Reward: the **mean** of the team's rewards. The
    episode ends when no team agent is left; it is reported as truncated when the team's agents were
    truncated (time limit) rather than terminated. Agents that left early observe zeros.

    :param env: a PettingZoo ``ParallelEnv`` whose team agents share one ``Box`` observation space and one
        ``Discrete`` action space
    :param team: the learning agents: a list of names, or a name prefix such as ``"adversary"``;
        default all agents
    :param other_policy: ``f(agent_name, observation) -> action`` for every agent outside the team
    :param comm_fn: ``f(env) -> (N, N)`` communication matrix in team order. Default: the env's own
        ``communication_matrix()`` when it has one (sb3_macd scenarios), otherwise all agents can talk.
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(
        self,
        env: ParallelEnv,
        team: Sequence[str] | str | None = None,
        other_policy: OtherPolicy | None = None,
        comm_fn: CommFn | None = None,
    ) -> None:
        self.env = env
        everyone = list(env.possible_agents)
        if team is None:
            self.team = everyone
        elif isinstance(team, str):
            self.team = [a for a in everyone if a.startswith(team)]
        else:
            self.team = list(team)
        if not self.team:
            raise ValueError(f"team {team!r} selects no agent of {everyone}")
        unknown = sorted(set(self.team) - set(everyone))
        if unknown:
            raise ValueError(f"team agents {unknown} are not in the env's possible_agents {everyone}")
        self.others = [a for a in everyone if a not in self.team]
        if self.others and other_policy is None:
            raise ValueError(f"agents {self.others} are outside the team: pass other_policy=f(agent, obs) -> action")
        self.other_policy = other_policy
        self.comm_fn = comm_fn
        self._team_index = [everyone.index(a) for a in self.team]

        obs_space, act_space = env.observation_space(self.team[0]), env.action_space(self.team[0])
        for a in self.team[1:]:
            if env.observation_space(a) != obs_space or env.action_space(a) != act_space:
                raise ValueError(
                    f"joint_agents_v0 needs identical agents: {a} has {env.observation_space(a)} / "
                    f"{env.action_space(a)}, {self.team[0]} has {obs_space} / {act_space}"
                )
        if not isinstance(obs_space, spaces.Box) or len(obs_space.shape) != 1:
            raise ValueError(f"expected a flat Box observation space per agent, got {obs_space}")
        if not isinstance(act_space, spaces.Discrete):
            raise ValueError(f"expected a Discrete action space per agent, got {act_space}")
        n = len(self.team)
        self.n_agents = n
        self.n_actions = int(act_space.n)
        self.observation_space = spaces.Dict(
            {
                "obs": spaces.Box(
                    np.broadcast_to(obs_space.low, (n, *obs_space.shape)).astype(np.float32),
                    np.broadcast_to(obs_space.high, (n, *obs_space.shape)).astype(np.float32),
                    dtype=np.float32,
                ),
                "comm": spaces.Box(0.0, 1.0, (n, n), dtype=np.float32),
            }
        )
        self.action_space = spaces.MultiDiscrete([self.n_actions] * n)
        self.render_mode = getattr(env, "render_mode", None)
        self._last_obs: dict[str, Any] = {}

    def _communication(self) -> np.ndarray:
        n = self.n_agents
        if self.comm_fn is not None:
            comm = np.asarray(self.comm_fn(self.env), dtype=np.float32)
        elif hasattr(self.env.unwrapped, "communication_matrix"):
            comm = np.asarray(self.env.unwrapped.communication_matrix(), dtype=np.float32)
            if comm.shape == (len(self.env.possible_agents),) * 2:
                comm = comm[np.ix_(self._team_index, self._team_index)]
        else:
            comm = 1.0 - np.eye(n, dtype=np.float32)
        if comm.shape != (n, n):
            raise ValueError(f"communication matrix must have shape ({n}, {n}), got {comm.shape}")
        live = np.array([a in self.env.agents for a in self.team], dtype=np.float32)
        comm = comm * live[:, None] * live[None, :]
        np.fill_diagonal(comm, 0.0)
        return comm

    def _joint_obs(self, observations: dict[str, Any]) -> dict[str, np.ndarray]:
        self._last_obs = observations
        shape = self.observation_space["obs"].shape
        obs = np.zeros(shape, dtype=np.float32)
        for i, a in enumerate(self.team):
            if a in observations:
                obs[i] = observations[a]
        return {"obs": obs, "comm": self._communication()}

    @staticmethod
    def _info(infos: dict[str, dict], agent: str) -> dict[str, Any]:
        info = dict(infos.get(agent, {}))
        info.pop("comm", None)
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        super().reset(seed=seed)
        observations, infos = self.env.reset(seed=seed, options=options)
        return self._joint_obs(observations), self._info(infos, self.team[0])

    def step(self, action: np.ndarray) -> tuple[dict, float, bool, bool, dict]:
        action = np.asarray(action)
        if action.shape != (self.n_agents,):
            raise ValueError(f"expected a joint action of shape ({self.n_agents},), one per team agent, got {action.shape}")
        if action.min() < 0 or action.max() >= self.n_actions:
            raise ValueError(f"actions must be integers in 0..{self.n_actions - 1}, got {action}")
        live = set(self.env.agents)
        actions = {a: int(action[i]) for i, a in enumerate(self.team) if a in live}
        for a in self.others:
            if a in live:
                actions[a] = self.other_policy(a, self._last_obs.get(a))
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        stepped = [a for a in self.team if a in actions]
        reward = float(np.mean([rewards.get(a, 0.0) for a in stepped])) if stepped else 0.0
        team_left = not any(a in self.env.agents for a in self.team)
        truncated = (
            team_left
            and any(truncations.get(a, False) for a in stepped)
            and not any(terminations.get(a, False) for a in stepped)
        )
        terminated = team_left and not truncated
        info = self._info(infos, stepped[0]) if stepped else {}
        info["agent_reward"] = np.array([rewards.get(a, 0.0) for a in self.team], dtype=np.float64)
        return self._joint_obs(observations), reward, terminated, truncated, info

    def render(self) -> Any:
        return self.env.render()

    def close(self) -> None:
        self.env.close()


def joint_agents_v0(
    env: ParallelEnv,
    team: Sequence[str] | str | None = None,
    other_policy: OtherPolicy | None = None,
    comm_fn: CommFn | None = None,
) -> JointAgentsEnv:
    """Wrap a PettingZoo ``ParallelEnv`` team as one Gymnasium env; see :class:`JointAgentsEnv`."""
    return JointAgentsEnv(env, team=team, other_policy=other_policy, comm_fn=comm_fn)
