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

#: row buckets per kind (EntitySetEncoder.summarise), each of at least BUCKET_ROWS rows (fewer: one piece)
BUCKETS = 8
BUCKET_ROWS = 256


class EntitySetEncoder(nn.Module):
    """``(B, N, D)`` observations laid out as ``layout`` says -> per-agent features ``(B, N, hidden_dim)``.

    Per kind, each slot's features (its flag excluded) are embedded by one shared layer (``entity_dim`` wide);
    ``n_heads`` queries from the agent's own embedding score them (scaled dot product), each head's softmax runs
    over the visible slots only, and the heads' weighted sums are that kind's summary (zeros when none is
    visible). Own embedding and the summaries go through a final MLP. Slots beyond the last one visible anywhere
    in the batch are cut before any work. The per-slot work is one narrow layer: at N = 15
    an agent has up to about 30 entities in range, and a wide per-slot MLP made the update several times slower.

    Each entity's features gain its distance (the norm of its first two, the relative position), so that
    "nearest" is one linear score away. With ``nearest > 0`` the ``nearest`` closest entities of each kind are
    also read in detail, as the first design's fixed slots were (flat, closest first, flags included): the set
    summary adds everything else in range to that.

    :param layout: ``{"own": int, "kinds": [[name, width, slots], ...]}`` (:class:`sb3_macd.envs.base.ObsLayout`)
    :param hidden_dim: output width, and the width of the agent's own embedding
    :param entity_dim: width of an entity's embedding (default ``hidden_dim // 2``)
    :param n_heads: attention heads per kind
    :param nearest: closest entities per kind also read in detail (0: the set summary alone)
    """

    def __init__(
        self, layout: dict[str, Any], hidden_dim: int, entity_dim: int | None = None, n_heads: int = 4, nearest: int = 4
    ) -> None:
        super().__init__()
        self.own_dim = int(layout["own"])
        self.kinds = [(str(name), int(width), int(slots)) for name, width, slots in layout["kinds"]]
        self.obs_dim = self.own_dim + sum(width * slots for _, width, slots in self.kinds)
        self.entity_dim = int(entity_dim or max(1, hidden_dim // 2))
        self.n_heads = int(n_heads)
        self.nearest = [min(int(nearest), slots) for _, _, slots in self.kinds]
        detail = self.own_dim + sum(k * width for k, (_, width, _) in zip(self.nearest, self.kinds))
        self.own = mlp([detail, hidden_dim], last_activation=True)
        self.entity = nn.ModuleList(mlp([width, self.entity_dim], last_activation=True) for _, width, _ in self.kinds)
        self.query = nn.ModuleList(nn.Linear(hidden_dim, self.n_heads * self.entity_dim) for _ in self.kinds)
        summary = self.n_heads * self.entity_dim
        self.out = mlp([hidden_dim + summary * len(self.kinds), hidden_dim, hidden_dim], last_activation=True)

    def split(self, obs: th.Tensor) -> tuple[th.Tensor, list[tuple[th.Tensor, th.Tensor]]]:
        """The detail (own features and the nearest slots, flat) ``(B, N, detail)`` and, per kind, slot features
        with the distance appended ``(B, N, k, width)`` and flags ``(B, N, k)``, with ``k`` cut at the last slot
        visible anywhere in the batch."""
        own, rest = obs[..., : self.own_dim], obs[..., self.own_dim :]
        detail, kinds = [own], []
        for (_, width, slots), nearest in zip(self.kinds, self.nearest):
            block, rest = rest[..., : width * slots], rest[..., width * slots :]
            detail.append(block[..., : width * nearest])
            block = block.unflatten(-1, (slots, width))
            flags = block[..., -1]
            # Up to the last slot visible anywhere in the batch (the scenarios put padding last; any order works).
            position = th.arange(1, slots + 1, device=obs.device, dtype=obs.dtype)
            used = int(((flags > 0) * position).amax()) if flags.numel() else 0
            features = block[..., :used, :-1]
            distance = features[..., :2].norm(dim=-1, keepdim=True)
            kinds.append((th.cat([features, distance], dim=-1), flags[..., :used]))
        return th.cat(detail, dim=-1), kinds

    def forward(self, obs: th.Tensor) -> th.Tensor:
        if obs.shape[-1] != self.obs_dim:
            raise ValueError(f"this encoder expects per-agent observations of width {self.obs_dim}, got {obs.shape[-1]}")
        own, kinds = self.split(obs)
        me = self.own(own)  # (B, N, H)
        parts = [me]
        for (features, flags), entity, query in zip(kinds, self.entity, self.query):
            rows = me.shape[:-1]
            summary = self.summarise(me.flatten(0, -2), features.flatten(0, -3), flags.flatten(0, -2), entity, query)
            parts.append(summary.view(*rows, -1))
        return self.out(th.cat(parts, dim=-1))

    def summarise(
        self, me: th.Tensor, features: th.Tensor, flags: th.Tensor, entity: nn.Module, query: nn.Module
    ) -> th.Tensor:
        """One kind's summary ``(R, heads * E)`` of ``R`` agents' slots ``(R, k, width)``, computed in buckets.

        Rows are sorted by their last visible slot and cut into ``BUCKETS`` groups, each cut at its own last
        visible slot: an agent sees far fewer entities than the most crowded agent of the batch, and the padding
        cost as much as the entities (the same result, summed in another order)."""
        if BUCKETS < 2 or me.shape[0] < BUCKETS * BUCKET_ROWS or flags.shape[-1] == 0:
            return self.attend(me, features, flags, entity, query)
        last = ((flags > 0) * th.arange(1, flags.shape[-1] + 1, device=flags.device, dtype=flags.dtype)).amax(-1)
        last, order = th.sort(last)
        bounds = [0] + [int(i * len(order) / BUCKETS) for i in range(1, BUCKETS)] + [len(order)]
        out = []
        for start, end in zip(bounds[:-1], bounds[1:]):
            rows, used = order[start:end], int(last[end - 1])
            out.append(self.attend(me[rows], features[rows, :used], flags[rows, :used], entity, query))
        return th.cat(out).index_select(0, th.argsort(order))

    def attend(self, me: th.Tensor, features: th.Tensor, flags: th.Tensor, entity: nn.Module, query: nn.Module) -> th.Tensor:
        """``n_heads`` queries from ``me`` ``(R, H)`` over the visible slots of ``features`` ``(R, k, width)``."""
        if features.shape[-2] == 0:
            return me.new_zeros(me.shape[0], self.n_heads * self.entity_dim)
        values = entity(features)  # (R, k, E)
        queries = query(me).unflatten(-1, (self.n_heads, self.entity_dim))  # (R, heads, E)
        scores = (queries @ values.transpose(-1, -2)) * (1.0 / math.sqrt(self.entity_dim))  # (R, heads, k)
        scores = scores.masked_fill((flags <= 0).unsqueeze(-2), -th.inf)
        weights = th.softmax(scores, dim=-1).nan_to_num(0.0)  # an agent that sees none of this kind: zeros
        return (weights @ values).flatten(-2)  # (R, heads * E)


def masked_reconstruction_loss(recon: th.Tensor, obs: th.Tensor, layout: dict[str, Any]) -> th.Tensor:
    """The VAE's L2 reconstruction of an entity-set observation: own features, plus per kind the mean over the
    visible slots of each slot's squared error (flag included), so the loss does not grow with how many entities
    are in range. Summed over features, averaged over agents; the padding is never a target.

    Computed as one weighted sum over the whole observation (weights from the flags, no gradient): slicing
    ``recon`` per kind made each slice's backward fill and copy a tensor of the full observation's size."""
    return ((recon - obs).pow(2) * reconstruction_weights(obs, layout)).sum(-1).mean()


def reconstruction_weights(obs: th.Tensor, layout: dict[str, Any]) -> th.Tensor:
    """Per feature of ``obs`` ``(..., D)``: 1 for the agent's own, ``visible / n_visible`` of its kind for a slot's."""
    with th.no_grad():
        own = int(layout["own"])
        parts = [obs.new_ones(*obs.shape[:-1], own)]
        offset = own
        for _, width, slots in layout["kinds"]:
            flags = obs[..., offset + width - 1 : offset + width * slots : width]  # (..., slots)
            visible = (flags > 0).to(obs.dtype)
            share = visible / visible.sum(-1, keepdim=True).clamp_min(1.0)
            parts.append(share.unsqueeze(-1).expand(*share.shape, width).flatten(-2))
            offset += width * slots
        return th.cat(parts, dim=-1)
