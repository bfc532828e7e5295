"""The policy's trunk: each agent's encoder (the CDN, or a plain one) and the SCN's K hops of communication, batched
over (batch, agents); ``features_dim`` is the per-agent width."""

from __future__ import annotations

from typing import Any, NamedTuple

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from sb3_macd.methods import COMM_MODES
from sb3_macd.nn.cdn import CDNNoise, CDNOutput, CognitionDifferenceNetwork
from sb3_macd.nn.entities import EntitySetEncoder
from sb3_macd.nn.layers import mlp
from sb3_macd.nn.scn import SoftCommunicationNetwork


class CommOutput(NamedTuple):
    """Per-agent states and what the communication did, for losses, logging and plots."""

    states: th.Tensor  #: (B, N, H)
    edges: th.Tensor  #: kept edges, diagonal 1, (B, N, N)
    attention: list[th.Tensor]  #: one (B, heads, N, N) per hop
    cdn: CDNOutput | None  #: CDN internals (comm="cdn" only)


class MACDFeaturesExtractor(BaseFeaturesExtractor):
    """CDN (or a plain shared encoder) followed by the SCN; outputs per-agent states ``(B, N, H)``.

    ``features_dim`` is the per-agent width ``H``. The team size N is read from the input, so the same
    weights run at any N.

    :param observation_space: the joint ``Dict(obs=Box(N, D), comm=Box(N, N))`` space
    :param comm: ``"cdn"`` MACD-RL; ``"range"`` TRANSFER-style attention over every agent in range;
        ``"full"`` attention over all agents; ``"none"`` no communication
    :param hidden_dim: width ``H`` of agent states
    :param cognition_dim: size of the VAE cognition (``"cdn"``)
    :param n_heads: attention heads
    :param n_hops: communication hops K
    :param tau: Gumbel-Softmax temperature (``"cdn"``)
    :param edge_fn: the CDN's map f, ``"monotone"`` or ``"mlp"`` (``"cdn"``; see :class:`CognitionDifferenceNetwork`)
    :param edge_threshold: initial threshold of the monotone f (``"cdn"``)
    :param kl_norm: normalise the cognition difference by its running in-range mean before f (``"cdn"``)
    :param detach_kl: the policy's gradient through the edges stops at the cognition difference (``"cdn"``)
    :param obs_layout: the per-agent observation's entity layout (``scenario.obs_layout.to_json()``), read as a
        set of entities; None: a flat vector through an MLP
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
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
    ) -> None:
        check_joint_space(observation_space)
        super().__init__(observation_space, features_dim=hidden_dim)
        if comm not in COMM_MODES:
            raise ValueError(f"unknown comm mode {comm!r}; expected one of {COMM_MODES}")
        self.comm = comm
        obs_dim = observation_space["obs"].shape[1]
        self.obs_dim = obs_dim
        if obs_layout is not None and EntitySetEncoder(obs_layout, 4).obs_dim != obs_dim:
            raise ValueError(f"obs_layout {obs_layout} describes observations of another width than {obs_dim}")
        if comm == "cdn":
            self.cdn = CognitionDifferenceNetwork(
                obs_dim,
                hidden_dim,
                cognition_dim,
                tau=tau,
                edge_fn=edge_fn,
                edge_threshold=edge_threshold,
                kl_norm=kl_norm,
                detach_kl=detach_kl,
                obs_layout=obs_layout,
            )
            self.node = mlp([hidden_dim + cognition_dim, hidden_dim], last_activation=True)
        elif obs_layout is None:
            self.encoder = mlp([obs_dim, hidden_dim, hidden_dim], last_activation=True)
        else:
            self.encoder = EntitySetEncoder(obs_layout, hidden_dim)
        self.scn = SoftCommunicationNetwork(hidden_dim, n_heads, n_hops)

    def communicate(
        self, observations: dict[str, th.Tensor], deterministic: bool = False, noise: CDNNoise | None = None
    ) -> CommOutput:
        obs, comm = observations["obs"], observations["comm"]
        if obs.shape[-1] != self.obs_dim:
            raise ValueError(f"this policy expects per-agent observations of width {self.obs_dim}, got {obs.shape[-1]}")
        n = obs.shape[1]
        eye = th.eye(n, dtype=obs.dtype, device=obs.device)
        cdn_out = None
        if self.comm == "cdn":
            cdn_out = self.cdn(obs, comm, deterministic=deterministic, noise=noise)
            nodes = self.node(th.cat([cdn_out.hidden, cdn_out.cognition], dim=-1))
            edges = cdn_out.edges
        else:
            nodes = self.encoder(obs)
            if self.comm == "range":
                edges = comm * (1.0 - eye) + eye
            elif self.comm == "full":
                edges = th.ones_like(comm)
            else:
                edges = eye.expand_as(comm)
        states, attention = self.scn(nodes, None if self.comm == "none" else edges)
        return CommOutput(states, edges, attention, cdn_out)

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        return self.communicate(observations).states


def check_joint_space(observation_space: spaces.Space) -> None:
    """Raise a ``ValueError`` unless ``observation_space`` is the joint ``Dict(obs=(N, D), comm=(N, N))``."""
    ok = (
        isinstance(observation_space, spaces.Dict)
        and set(observation_space.spaces) == {"obs", "comm"}
        and len(observation_space["obs"].shape) == 2
        and observation_space["comm"].shape == (observation_space["obs"].shape[0],) * 2
    )
    if not ok:
        raise ValueError(
            "MACDPolicy needs the joint observation Dict(obs=Box(N, D), comm=Box(0, 1, (N, N))) of "
            f"sb3_macd.make_vec_env or joint_agents_v0, got {observation_space}"
        )
