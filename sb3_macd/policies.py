"""``MACDPolicy``: an SB3 ``ActorCriticPolicy`` over the joint observation, with CDN + SCN inside.

Data flow, batched over ``(batch, agents)`` with weights shared by all agents::

    obs (B, N, D) --CDN--> hidden, cognition C, kept edges      (comm="cdn")
                  --MLP--> hidden, fixed edges                  (comm="range" | "full" | "none")
    node features (B, N, H) --SCN, K hops over kept edges--> agent states (B, N, H)
    agent states --actor head (per agent)--> logits (B, N, 5)
    agent states + mean/max pool --critic (per agent)--> values (B, N)   (critic="agent", the default)
    agent states --mean+max pool--> critic --> value (B, 1)               (critic="team", the first design)

With an observation layout (``obs_layout``, what ``make_vec_env``'s scenarios give), each agent's encoder attends
over every entity it observes (:class:`~sb3_macd.nn.entities.EntitySetEncoder`) instead of reading a flat vector.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sb3_macd.envs.vec import joint_spaces
from sb3_macd.nn.cdn import CDNNoise
from sb3_macd.nn.extractor import COMM_MODES, CommOutput, MACDFeaturesExtractor, check_joint_space
from sb3_macd.nn.heads import CRITICS, AgentHeads, SharedCategoricalDistribution, ValueNorm


class EvaluatedActions(NamedTuple):
    """``MACDPolicy.evaluate_actions_detailed`` output: everything ``MACDPPO.train`` needs from one pass."""

    values: th.Tensor  #: (B,) team values, or (B, N) normalised agent values (critic="agent")
    agent_log_prob: th.Tensor  #: (B, N)
    agent_entropy: th.Tensor  #: (B, N)
    comm: CommOutput


#: ActorCriticPolicy arguments this policy fixes itself, with the only value it accepts (SB3's default).
_FIXED_KWARGS: dict[str, Any] = {
    "net_arch": None,
    "activation_fn": nn.Tanh,
    "features_extractor_class": None,
    "features_extractor_kwargs": None,
    "share_features_extractor": True,
    "use_sde": False,
    "squash_output": False,
}


def check_policy_kwargs(kwargs: dict[str, Any]) -> None:
    """Refuse ActorCriticPolicy arguments that MACDPolicy would otherwise silently ignore; drop their defaults."""
    for key, accepted in _FIXED_KWARGS.items():
        if key in kwargs:
            value = kwargs.pop(key)
            if value is not accepted and value != accepted:
                raise ValueError(
                    f"MACDPolicy does not take {key}={value!r}: its networks are fixed by the paper "
                    "(size them with hidden_dim, cognition_dim, n_heads, n_hops)"
                )


class MACDPolicy(ActorCriticPolicy):
    """MACD-RL actor-critic (and its baselines) for the joint multi-agent observation.

    Every network is shared across agents, so a model trained at one team size acts at any other.
    Acting deterministically (``predict(..., deterministic=True)``) also uses the posterior mean cognition
    and the argmax edges; otherwise edges are Gumbel samples.

    :param comm: ``"cdn"`` (MACD-RL), ``"range"`` (TRANSFER), ``"full"``, ``"none"``
    :param hidden_dim: agent state width
    :param cognition_dim: VAE cognition size
    :param n_heads: attention heads
    :param n_hops: communication hops
    :param tau: Gumbel-Softmax temperature
    :param edge_fn: the CDN's map f from cognition difference to keep logit: ``"monotone"`` (non-increasing,
        learned threshold and slope; the default) or ``"mlp"`` (unconstrained; the first shipped models)
    :param edge_threshold: initial threshold of the monotone f, in units of the running in-range KL scale
    :param kl_norm: normalise ``log(1 + KL)`` by its running in-range mean before f
    :param detach_kl: the policy's gradient through the edges moves f only, never the cognitions
    :param obs_layout: the observation's entity layout (``scenario.obs_layout.to_json()``): the encoders attend
        over every observed entity; None reads the flat vector with an MLP (the first design's models)
    :param critic: ``"agent"``, a value per agent (its state after the hops plus the pooled team states) learning
        normalised returns (:class:`ValueNorm`), for per-agent GAE and ratios in ``MACDPPO``; ``"team"``, one
        pooled value per team (the first design's models). ``MACDPPO`` makes new models with ``"agent"`` and the
        env's layout; these defaults are the first design's, so that its zips load in plain SB3 as they are
    :param kwargs: the rest of ``ActorCriticPolicy``'s arguments (``ortho_init``, ``optimizer_kwargs``, ...)
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.MultiDiscrete,
        lr_schedule: Schedule,
        comm: str = "cdn",
        hidden_dim: int = 64,
        cognition_dim: int = 16,
        n_heads: int = 4,
        n_hops: int = 2,
        tau: float = 1.0,
        edge_fn: str = "monotone",
        edge_threshold: float = 1.0,
        kl_norm: bool = True,
        detach_kl: bool = False,
        obs_layout: dict[str, Any] | None = None,
        critic: str = "team",
        **kwargs: Any,
    ) -> None:
        check_joint_space(observation_space)
        if critic not in CRITICS:
            raise ValueError(f"critic must be one of {CRITICS}, got {critic!r}")
        self.critic = critic
        n_agents = observation_space["obs"].shape[0]
        if not isinstance(action_space, spaces.MultiDiscrete) or len(set(action_space.nvec.tolist())) != 1:
            raise ValueError(f"MACDPolicy needs MultiDiscrete([n] * N) actions, got {action_space}")
        if len(action_space.nvec) != n_agents:
            raise ValueError(f"{n_agents} agents observed but {len(action_space.nvec)} actions in {action_space}")
        check_policy_kwargs(kwargs)
        kwargs["features_extractor_kwargs"] = dict(
            comm=comm,
            hidden_dim=hidden_dim,
            cognition_dim=cognition_dim,
            n_heads=n_heads,
            n_hops=n_hops,
            tau=tau,
            edge_fn=edge_fn,
            edge_threshold=edge_threshold,
            kl_norm=kl_norm,
            detach_kl=detach_kl,
            obs_layout=obs_layout,
        )
        super().__init__(
            observation_space, action_space, lr_schedule, features_extractor_class=MACDFeaturesExtractor, **kwargs
        )

    def _build(self, lr_schedule: Schedule) -> None:
        self.action_dist = SharedCategoricalDistribution(self.action_space.nvec.tolist())
        hidden = self.features_dim
        self.mlp_extractor = AgentHeads(hidden, self.critic)
        self.action_net = nn.Linear(hidden, int(self.action_space.nvec[0]))  # per agent, any N
        self.value_net = nn.Linear(hidden, 1)
        if self.critic == "agent":
            self.value_norm = ValueNorm()
        if self.ortho_init:
            for module, gain in (
                (self.features_extractor, np.sqrt(2)),
                (self.mlp_extractor, np.sqrt(2)),
                (self.action_net, 0.01),
                (self.value_net, 1.0),
            ):
                module.apply(lambda m, g=gain: self.init_weights(m, gain=g))
        optimizer_kwargs = dict(self.optimizer_kwargs)
        if self.optimizer_class is th.optim.Adam and "foreach" not in optimizer_kwargs:
            # One fused kernel over all the small parameter tensors instead of a Python loop (5x faster step).
            optimizer_kwargs.setdefault("fused", True)
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **optimizer_kwargs)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.pop("features_extractor_class")
        data.pop("net_arch")
        data.update(data.pop("features_extractor_kwargs"))  # comm, hidden_dim, ... as our own arguments
        data["critic"] = self.critic
        return data

    @property
    def comm_mode(self) -> str:
        return self.features_extractor.comm

    # -- one pass through everything ---------------------------------------------------------------
    def _run(
        self, obs: PyTorchObs, deterministic: bool, noise: CDNNoise | None = None
    ) -> tuple[SharedCategoricalDistribution, th.Tensor, CommOutput]:
        """Distribution, raw values (team: ``(B, 1)``; agent: normalised ``(B, N)``) and the communication."""
        preprocessed = {key: value.float() for key, value in obs.items()}
        out = self.features_extractor.communicate(preprocessed, deterministic=deterministic, noise=noise)
        latent_pi, latent_vf = self.mlp_extractor(out.states)
        distribution = self.action_dist.proba_distribution(self.action_net(latent_pi))
        values = self.value_net(latent_vf)
        return distribution, values.squeeze(-1) if self.critic == "agent" else values, out

    def agent_values(self, raw: th.Tensor) -> th.Tensor:
        """De-normalised per-agent values ``(B, N)`` from ``_run``'s raw agent values."""
        return self.value_norm.denormalize(raw)

    def team_values(self, raw: th.Tensor) -> th.Tensor:
        """What SB3 sees as the value, ``(B, 1)``: the team's value (agent critic: the mean of the agents')."""
        if self.critic == "agent":
            return self.agent_values(raw).mean(-1, keepdim=True)
        return raw

    def act(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """For per-agent rollouts: sampled actions ``(B, N)``, de-normalised agent values and log-probs ``(B, N)``
        (agent critic only)."""
        distribution, values, out = self._run(obs, deterministic=False)
        self.rollout_noise = None if out.cdn is None else self.features_extractor.cdn.last_noise
        actions = distribution.get_actions()
        return actions, self.agent_values(values), distribution.agent_log_prob(actions)

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        distribution, values, out = self._run(obs, deterministic)
        values = self.team_values(values)
        # The draws of the edges and cognitions these actions were taken with, for the rollout buffer (other
        # passes, such as SB3's value bootstrap at a time limit, draw their own and must not replace them).
        self.rollout_noise = None if out.cdn is None or deterministic else self.features_extractor.cdn.last_noise
        actions = distribution.get_actions(deterministic=deterministic)
        return actions, values, distribution.log_prob(actions)

    def evaluate_actions(self, obs: PyTorchObs, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        if self.training:
            # Only a foreign train() gets here (MACDPPO.train calls evaluate_actions_detailed).
            raise RuntimeError(
                "this MACDPolicy is being trained by plain PPO.train, which drops the VAE loss and the filter's "
                "terms: load the model with sb3_macd.MACDPPO.load to train it (PPO.load is fine for acting)"
            )
        distribution, values, _ = self._run(obs, deterministic=False)
        return self.team_values(values), distribution.log_prob(actions), distribution.entropy()

    def evaluate_actions_detailed(
        self, obs: PyTorchObs, actions: th.Tensor, noise: CDNNoise | None = None
    ) -> EvaluatedActions:
        """Values, per-agent log-probabilities and entropies, and the communication internals, in one pass.

        :param noise: the rollout's draws (``"cdn"``): the edges (and, when stored, the cognitions) are those the
            actions were taken with
        """
        distribution, values, out = self._run(obs, deterministic=False, noise=noise)
        values = values if self.critic == "agent" else values.flatten()
        return EvaluatedActions(values, distribution.agent_log_prob(actions), distribution.agent_entropy(), out)

    @contextlib.contextmanager
    def at_team_size(self, n_agents: int) -> Iterator[None]:
        """Within this context the policy's spaces are those of a team of ``n_agents`` (the weights do not depend
        on N), so that SB3's observation checks and reshapes accept that team size."""
        trained = self.observation_space, self.action_space
        if n_agents != trained[0]["obs"].shape[0]:
            obs_dim, n_actions = trained[0]["obs"].shape[1], int(trained[1].nvec[0])
            self.observation_space, self.action_space = joint_spaces(n_agents, obs_dim, n_actions)
        try:
            yield
        finally:
            self.observation_space, self.action_space = trained

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's ``predict``, at whatever team size N the observation has (same per-agent width D)."""
        shape = np.shape(observation["obs"]) if isinstance(observation, dict) and "obs" in observation else None
        if shape is None or len(shape) < 2:
            return super().predict(observation, state, episode_start, deterministic)
        with self.at_team_size(shape[-2]):
            return super().predict(observation, state, episode_start, deterministic)

    def get_distribution(self, obs: PyTorchObs) -> SharedCategoricalDistribution:
        return self._run(obs, deterministic=False)[0]

    def predict_values(self, obs: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        """The team's values ``(B, 1)``; ``deterministic`` also uses the posterior mean cognition and the argmax edges."""
        return self.team_values(self._run(obs, deterministic=deterministic)[1])

    def predict_agent_values(self, obs: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        """Per-agent values ``(B, N)`` (agent critic), de-normalised."""
        return self.agent_values(self._run(obs, deterministic=deterministic)[1])

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self._run(observation, deterministic)[0].get_actions(deterministic=deterministic)

    def distribution_and_communication(
        self, obs: PyTorchObs, deterministic: bool = False
    ) -> tuple[SharedCategoricalDistribution, CommOutput]:
        """One pass over tensor observations: the action distribution and what the communication did (the kept
        edges, the attention, the CDN's internals), for evaluation and pictures."""
        distribution, _, comm = self._run(obs, deterministic)
        return distribution, comm

    @th.no_grad()
    def communication(self, obs: PyTorchObs, deterministic: bool = True) -> CommOutput:
        """Kept edges and attention for a batch of joint observations (for plots and logs)."""
        obs_tensor, _ = self.obs_to_tensor(obs) if not isinstance(obs.get("obs"), th.Tensor) else (obs, True)
        return self._run(obs_tensor, deterministic)[2]


__all__ = [
    "COMM_MODES", "CRITICS", "AgentHeads", "CommOutput", "EvaluatedActions", "MACDFeaturesExtractor", "MACDPolicy",
    "SharedCategoricalDistribution", "ValueNorm", "check_joint_space", "check_policy_kwargs",
]  # fmt: skip
