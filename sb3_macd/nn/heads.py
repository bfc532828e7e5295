"""Per-agent heads: one categorical distribution per agent with shared weights, the actor and critic heads, and
the critic's value normalisation (MAPPO's ValueNorm)."""

from __future__ import annotations

import torch as th
from stable_baselines3.common.distributions import MultiCategoricalDistribution
from torch import nn
from torch.distributions import Categorical

from sb3_macd.nn.layers import mlp

CRITICS = ("agent", "team")


class SharedCategoricalDistribution(MultiCategoricalDistribution):
    """``MultiDiscrete([n] * N)`` as one batched ``Categorical`` over ``(B, N, n)`` logits.

    SB3's ``MultiCategoricalDistribution`` loops over the N sub-actions in Python; every sub-action here
    has the same ``n``, so one ``Categorical`` covers them all. The joint log-probability and entropy are
    sums over agents, exactly as SB3's; ``agent_log_prob``/``agent_entropy`` give the per-agent terms.
    """

    def __init__(self, action_dims: list[int]) -> None:
        super().__init__(action_dims)
        self.n_actions = int(action_dims[0])

    def proba_distribution(self, action_logits: th.Tensor) -> SharedCategoricalDistribution:
        logits = action_logits.reshape(action_logits.shape[0], -1, self.n_actions)
        self.distribution = Categorical(logits=logits, validate_args=False)  # validation costs as much as the rest
        return self

    def agent_log_prob(self, actions: th.Tensor) -> th.Tensor:
        return self.distribution.log_prob(actions.reshape(actions.shape[0], -1).long())

    def agent_entropy(self) -> th.Tensor:
        return self.distribution.entropy()

    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        return self.agent_log_prob(actions).sum(-1)

    def entropy(self) -> th.Tensor:
        return self.agent_entropy().sum(-1)

    def sample(self) -> th.Tensor:
        return self.distribution.sample()

    def mode(self) -> th.Tensor:
        return self.distribution.logits.argmax(-1)


class AgentHeads(nn.Module):
    """The policy's "mlp_extractor": a per-agent actor latent, and a critic latent that is per agent (its own state
    after the hops and the team's mean and max pooled states; ``critic="agent"``) or the team's (the pooled states
    alone, one value per team; ``critic="team"``)."""

    def __init__(self, hidden_dim: int, critic: str = "agent") -> None:
        super().__init__()
        if critic not in CRITICS:
            raise ValueError(f"critic must be one of {CRITICS}, got {critic!r}")
        self.critic_mode = critic
        self.latent_dim_pi = self.latent_dim_vf = hidden_dim
        self.actor = mlp([hidden_dim, hidden_dim], nn.Tanh, last_activation=True)
        width = 3 * hidden_dim if critic == "agent" else 2 * hidden_dim
        self.critic = mlp([width, hidden_dim, hidden_dim], nn.Tanh, last_activation=True)

    def forward(self, states: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(states), self.forward_critic(states)

    def forward_actor(self, states: th.Tensor) -> th.Tensor:
        return self.actor(states)

    def forward_critic(self, states: th.Tensor) -> th.Tensor:
        # Mean and max over agents: invariant to their order and defined at any N (eq. 15's centralised Q).
        team = th.cat([states.mean(dim=1), states.amax(dim=1)], dim=-1)
        if self.critic_mode == "team":
            return self.critic(team)  # (B, H)
        return self.critic(th.cat([states, team.unsqueeze(1).expand(-1, states.shape[1], -1)], dim=-1))  # (B, N, H)


class ValueNorm(nn.Module):
    """Running mean and variance of the critic's targets, as MAPPO's ValueNorm: the per-agent critic learns
    normalised returns, and values are de-normalised for GAE and for SB3. Debiased exponential averages, updated
    once per rollout; saved with the weights.

    :param beta: weight of the past per update
    """

    def __init__(self, beta: float = 0.99, epsilon: float = 1e-5) -> None:
        super().__init__()
        self.beta, self.epsilon = beta, epsilon
        self.register_buffer("running_mean", th.zeros(()))
        self.register_buffer("running_mean_sq", th.zeros(()))
        self.register_buffer("debias", th.zeros(()))

    def mean_std(self) -> tuple[th.Tensor, th.Tensor]:
        debias = self.debias.clamp_min(self.epsilon)
        mean, mean_sq = self.running_mean / debias, self.running_mean_sq / debias
        return mean, (mean_sq - mean * mean).clamp_min(1e-2).sqrt()

    @th.no_grad()
    def update(self, targets: th.Tensor) -> None:
        targets = targets.detach().to(self.running_mean.dtype)
        self.running_mean.mul_(self.beta).add_((1 - self.beta) * targets.mean())
        self.running_mean_sq.mul_(self.beta).add_((1 - self.beta) * (targets * targets).mean())
        self.debias.mul_(self.beta).add_(1 - self.beta)

    def normalize(self, x: th.Tensor) -> th.Tensor:
        if self.debias <= 0:
            return x
        mean, std = self.mean_std()
        return (x - mean) / std

    def denormalize(self, x: th.Tensor) -> th.Tensor:
        if self.debias <= 0:
            return x
        mean, std = self.mean_std()
        return x * std + mean
