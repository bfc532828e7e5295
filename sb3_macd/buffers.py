"""Rollout buffers: ``EdgeNoiseRolloutBuffer`` (SB3's dict buffer plus the CDN's draws of each step: the Gumbel noise
of its sampled edges, and of its cognitions when asked) and ``AgentRolloutBuffer`` (per-agent rewards, values and
GAE), with the per-agent rewards they store."""

from __future__ import annotations

from collections.abc import Callable, Generator
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.buffers import DictRolloutBuffer
from stable_baselines3.common.vec_env import unwrap_vec_normalize

from sb3_macd.nn.cdn import CDNNoise


class EdgeNoiseRolloutBuffer(DictRolloutBuffer):
    """A ``DictRolloutBuffer`` that also stores the logistic noise the CDN drew for each step's edges.

    PPO's ratio compares the probability of the rollout's actions before and after an update. The CDN samples
    its edges, so the update must see the edges the actions were taken with: drawing new edges would change
    the policy's input and make the ratio noise (at N=15, a freshly initialised filter gave approx_kl above 20
    in the first updates). The noise is stored, not the edges: the update recomputes the hard edges
    ``1[f(KL) + noise > 0]`` from the current f, so the straight-through gradient still reaches f. The same holds
    for the cognitions the SCN reads, ``mu + sigma * eps`` (eq. 12 attends over the sampled cognitions): a fresh
    ``eps`` in the update changes the policy's input too, so the buffer also keeps ``eps`` when the source gives it.

    :param noise_source: called once per ``add``: the step's draws, a :class:`~sb3_macd.nn.cdn.CDNNoise` of arrays
        (edges ``(n_envs, N, N)``, cognitions ``(n_envs, N, C)`` or None), or None
    """

    noise_source: Callable[[], CDNNoise | None] | None = None

    def reset(self) -> None:
        super().reset()
        n = self.obs_shape["comm"][-1]
        self.edge_noise = np.zeros((self.buffer_size, self.n_envs, n, n), dtype=np.float32)
        self.cognition_noise: np.ndarray | None = None  # allocated at the first step that gives it (C is the net's)
        self.noise_stored = self.cognition_stored = True
        self.last_indices: np.ndarray | None = None
        self._flat_noise: CDNNoise | None = None

    def add(self, *args: Any, **kwargs: Any) -> None:
        noise = self.noise_source() if self.noise_source is not None else None
        if noise is None or noise.edges.shape != self.edge_noise.shape[1:]:
            self.noise_stored = False  # e.g. a deterministic rollout: the update then draws fresh noise
        else:
            self.edge_noise[self.pos] = noise.edges
        if noise is None or noise.cognition is None:
            self.cognition_stored = False
        else:
            if self.cognition_noise is None:
                self.cognition_noise = np.zeros((self.buffer_size, *noise.cognition.shape), dtype=np.float32)
            self.cognition_noise[self.pos] = noise.cognition
        super().add(*args, **kwargs)

    def get(self, batch_size: int | None = None) -> Generator[Any, None, None]:
        if not self.generator_ready:
            cognition = self.cognition_noise if self.cognition_stored else None
            self._flat_noise = CDNNoise(
                self.swap_and_flatten(self.edge_noise), None if cognition is None else self.swap_and_flatten(cognition)
            )
        yield from super().get(batch_size)

    def _get_samples(self, batch_inds: np.ndarray, env: Any = None) -> Any:
        self.last_indices = batch_inds
        return super()._get_samples(batch_inds, env)

    def noise_of_last_samples(self) -> CDNNoise | None:
        """The stored draws in the order of the last batch ``get`` returned: None if any step lacked its edges'
        noise; the cognitions' None if any step lacked theirs (the update then draws them afresh)."""
        if not self.noise_stored or self._flat_noise is None or self.last_indices is None:
            return None
        return self._flat_noise.rows(self.last_indices)


class AgentRolloutBuffer(EdgeNoiseRolloutBuffer):
    """The rollout with per-agent credit: each agent's reward, value and log-probability, and per-agent GAE.

    SB3's own arrays still hold the team's view (reward and value: the agents' mean; log-probability: the joint
    one), so that SB3's logging and tools read them as usual; ``MACDPPO`` trains on the agents' arrays.
    """

    def reset(self) -> None:
        super().reset()
        shape = (self.buffer_size, self.n_envs, self.obs_shape["comm"][-1])
        self.agent_rewards = np.zeros(shape, dtype=np.float32)
        self.agent_values = np.zeros(shape, dtype=np.float32)
        self.agent_log_probs = np.zeros(shape, dtype=np.float32)
        self.agent_advantages = np.zeros(shape, dtype=np.float32)
        self.agent_returns = np.zeros(shape, dtype=np.float32)
        self._flat_agent: dict[str, np.ndarray] | None = None

    def add_agents(
        self,
        obs: dict[str, np.ndarray],
        action: np.ndarray,
        agent_rewards: np.ndarray,
        episode_start: np.ndarray,
        agent_values: th.Tensor,
        agent_log_probs: th.Tensor,
    ) -> None:
        """One step: rewards, values and log-probabilities of shape ``(n_envs, N)``."""
        pos = self.pos
        self.agent_rewards[pos] = agent_rewards
        self.agent_values[pos] = agent_values.cpu().numpy()
        self.agent_log_probs[pos] = agent_log_probs.cpu().numpy()
        team_reward = agent_rewards.mean(-1)
        self.add(obs, action, team_reward, episode_start, agent_values.mean(-1, keepdim=True), agent_log_probs.sum(-1))

    def compute_agent_returns(self, last_values: th.Tensor, dones: np.ndarray) -> None:
        """GAE(lambda) per agent (SB3's recursion with an agent axis); SB3's team arrays get the agents' means."""
        last_values = last_values.cpu().numpy()
        last_gae = np.zeros_like(last_values)
        for step in reversed(range(self.buffer_size)):
            if step == self.buffer_size - 1:
                next_non_terminal, next_values = 1.0 - dones.astype(np.float32), last_values
            else:
                next_non_terminal, next_values = 1.0 - self.episode_starts[step + 1], self.agent_values[step + 1]
            next_non_terminal = next_non_terminal[:, None]
            delta = self.agent_rewards[step] + self.gamma * next_values * next_non_terminal - self.agent_values[step]
            last_gae = delta + self.gamma * self.gae_lambda * next_non_terminal * last_gae
            self.agent_advantages[step] = last_gae
        self.agent_returns = self.agent_advantages + self.agent_values
        self.advantages = self.agent_advantages.mean(-1)
        self.returns = self.agent_returns.mean(-1)

    def get(self, batch_size: int | None = None) -> Generator[Any, None, None]:
        if not self.generator_ready:
            names = ("agent_values", "agent_log_probs", "agent_advantages", "agent_returns")
            self._flat_agent = {name: self.swap_and_flatten(getattr(self, name)) for name in names}
        yield from super().get(batch_size)

    def agent_arrays_of_last_samples(self) -> dict[str, np.ndarray]:
        """``agent_values``, ``agent_log_probs``, ``agent_advantages``, ``agent_returns``, ``(batch, N)`` each, in
        the order of the last batch ``get`` returned."""
        if self._flat_agent is None or self.last_indices is None:
            raise RuntimeError("call get() first")
        return {name: array[self.last_indices] for name, array in self._flat_agent.items()}


def per_agent_rewards(team_rewards: np.ndarray, infos: list[dict[str, Any]], n_agents: int, scale: float = 1.0) -> np.ndarray:
    """Each agent's reward of a step, ``(n_envs, N)``: the reward the wrappers passed on (the team's) plus the
    agent's own deviation from the team mean (``info["agent_reward"]``), times ``scale``, the factor a reward
    normaliser applied to the team's reward (:func:`reward_scale`). With shared rewards that is the team's
    reward for everyone; a team-level bonus a wrapper added reaches every agent. Envs with no ``agent_reward``
    give every agent the team's reward."""
    out = np.repeat(np.asarray(team_rewards, dtype=np.float32)[:, None], n_agents, axis=1)
    for idx, info in enumerate(infos):
        own = info.get("agent_reward")
        if own is not None:
            own = np.asarray(own, dtype=np.float32)
            out[idx] += scale * (own - own.mean())
    return out


def reward_scale(env: Any) -> float:
    """The factor SB3's ``VecNormalize`` (the one ``unwrap_vec_normalize`` finds) multiplies rewards by at this
    step, ``1 / sqrt(return variance + epsilon)``; 1 without one, or when it leaves rewards alone. Its clipping is
    not applied to the deviations."""
    normalizer = unwrap_vec_normalize(env)
    if normalizer is None or not normalizer.norm_reward:
        return 1.0
    return float(1.0 / np.sqrt(normalizer.ret_rms.var + normalizer.epsilon))
