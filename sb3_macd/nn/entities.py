"""Entity-set encoder: an agent's observation read as its own features plus a set of observed entities per kind.

Each agent attends over every entity it sees, of each kind, with its own embedding as the query (as TRANSFER's
reference code does over landmarks, marl_transfer's ``entity_mp``), so the network sees everything in range and
its weights depend neither on the team size nor on the number of slots.
"""

from __future__ import annotations

import math
from typing import Any

import torch as th
from torch import nn

from sb3_macd.nn.layers import mlp


class EntitySetEncoder(nn.Module):
    """``(B, N, D)`` observations laid out as ``layout`` says -> per-agent features ``(B, N, hidden_dim)``.

    Per kind, every slot's features (its flag excluded) go through one shared MLP; the agent's own embedding
    scores them (scaled dot product), the softmax runs over the visible slots only, and the weighted sum is that
    kind's summary (zeros when none is visible). Own embedding and the summaries go through a final MLP.
    Slots beyond the last visible one in the batch are cut before any work (padding comes last).

    :param layout: ``{"own": int, "kinds": [[name, width, slots], ...]}`` (:class:`sb3_macd.envs.base.ObsLayout`)
    :param hidden_dim: output width, and the width of every embedding
    """

    def __init__(self, layout: dict[str, Any], hidden_dim: int) -> None:
        super().__init__()
        self.own_dim = int(layout["own"])
        self.kinds = [(str(name), int(width), int(slots)) for name, width, slots in layout["kinds"]]
        self.obs_dim = self.own_dim + sum(width * slots for _, width, slots in self.kinds)
        self.hidden_dim = hidden_dim
        self.own = mlp([self.own_dim, hidden_dim], last_activation=True)
        self.entity = nn.ModuleList(
            mlp([width - 1, hidden_dim, hidden_dim], last_activation=True) for _, width, _ in self.kinds
        )
        self.query = nn.ModuleList(nn.Linear(hidden_dim, hidden_dim, bias=False) for _ in self.kinds)
        self.out = mlp([hidden_dim * (1 + len(self.kinds)), hidden_dim, hidden_dim], last_activation=True)

    def split(self, obs: th.Tensor) -> tuple[th.Tensor, list[tuple[th.Tensor, th.Tensor]]]:
        """Own features ``(B, N, own)`` and, per kind, slot features ``(B, N, k, width - 1)`` and flags ``(B, N, k)``,
        with ``k`` cut to the most slots visible anywhere in the batch."""
        own, rest = obs[..., : self.own_dim], obs[..., self.own_dim :]
        kinds = []
        for _, width, slots in self.kinds:
            block, rest = rest[..., : width * slots], rest[..., width * slots :]
            block = block.unflatten(-1, (slots, width))
            flags = block[..., -1]
            used = int((flags > 0).sum(-1).amax()) if flags.numel() else 0
            kinds.append((block[..., :used, :-1], flags[..., :used]))
        return own, kinds

    def forward(self, obs: th.Tensor) -> th.Tensor:
        if obs.shape[-1] != self.obs_dim:
            raise ValueError(f"this encoder expects per-agent observations of width {self.obs_dim}, got {obs.shape[-1]}")
        own, kinds = self.split(obs)
        me = self.own(own)  # (B, N, H)
        parts = [me]
        for (features, flags), entity, query in zip(kinds, self.entity, self.query):
            if features.shape[-2] == 0:
                parts.append(th.zeros_like(me))
                continue
            values = entity(features)  # (B, N, k, H)
            scores = (values @ query(me).unsqueeze(-1)).squeeze(-1) / math.sqrt(self.hidden_dim)  # (B, N, k)
            scores = scores.masked_fill(flags <= 0, -th.inf)
            weights = th.softmax(scores, dim=-1).nan_to_num(0.0)  # an agent that sees none of this kind: zeros
            parts.append((weights.unsqueeze(-2) @ values).squeeze(-2))
        return self.out(th.cat(parts, dim=-1))


def masked_reconstruction_loss(recon: th.Tensor, obs: th.Tensor, layout: dict[str, Any]) -> th.Tensor:
    """The VAE's L2 reconstruction of an entity-set observation: own features, plus per kind the mean over the
    visible slots of each slot's squared error (flag included), so the loss does not grow with how many entities
    are in range. Summed over features, averaged over agents; the padding is never a target."""
    own = int(layout["own"])
    loss = (recon[..., :own] - obs[..., :own]).pow(2).sum(-1)
    offset = own
    for _, width, slots in layout["kinds"]:
        end = offset + width * slots
        target = obs[..., offset:end].unflatten(-1, (slots, width))
        error = (recon[..., offset:end].unflatten(-1, (slots, width)) - target).pow(2).sum(-1)  # (B, N, slots)
        visible = (target[..., -1] > 0).to(obs.dtype)
        loss = loss + (error * visible).sum(-1) / visible.sum(-1).clamp_min(1.0)
        offset = end
    return loss.mean()
