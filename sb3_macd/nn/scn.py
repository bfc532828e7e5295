"""Soft communication network (paper III-B, eqs. 12-14): masked multi-head graph attention, K hops."""

from __future__ import annotations

import torch as th
import torch.nn.functional as F
from torch import nn


def aggregate(attention: th.Tensor, z: th.Tensor) -> th.Tensor:
    """``out[b, i, h] = sum_j attention[b, i, j, h] * z[b, j, h]``, heads concatenated: ``(B, N, heads * d)``.

    One batched matmul over ``B * heads`` graphs. Inside a full hop (forward and backward, one thread) this beat
    a broadcast product and a head-pairs matmul at both N = 6 and N = 29.
    """
    bsz, n, heads, head_dim = z.shape
    a = attention.permute(0, 3, 1, 2).reshape(bsz * heads, n, n)
    values = z.permute(0, 2, 1, 3).reshape(bsz * heads, n, head_dim)
    return th.bmm(a, values).view(bsz, heads, n, head_dim).transpose(1, 2).reshape(bsz, n, heads * head_dim)


class GraphAttentionHop(nn.Module):
    """One hop of multi-head graph attention restricted to the kept edges.

    ``e_ij = LeakyReLU(a_dst . W h_i + a_src . W h_j)`` (the single-layer feed-forward score of eq. 12,
    split into its receiver and sender halves), ``alpha_ij`` = softmax of ``e_ij`` over the kept neighbours
    ``j`` of ``i`` only (eq. 13), messages ``sum_j alpha_ij W h_j`` per head, heads concatenated and passed
    through ELU (eq. 14); a residual connection and LayerNorm keep deep stacks stable.

    The edge mask enters the softmax multiplicatively, ``alpha_ij = m_ij exp(e_ij) / sum_k m_ik exp(e_ik)``,
    so a straight-through Gumbel mask passes gradients back to the edge selector (dropped edges included).
    The diagonal must be 1: an agent with no kept neighbour attends to itself only.

    :param dim: node feature width (divisible by ``n_heads``)
    :param n_heads: attention heads
    """

    def __init__(self, dim: int, n_heads: int = 4, negative_slope: float = 0.2) -> None:
        super().__init__()
        if dim % n_heads:
            raise ValueError(f"hidden size {dim} must be divisible by the number of heads {n_heads}")
        self.n_heads, self.head_dim = n_heads, dim // n_heads
        self.negative_slope = negative_slope
        self.proj = nn.Linear(dim, dim, bias=False)
        self.att_dst = nn.Parameter(th.empty(n_heads, self.head_dim))
        self.att_src = nn.Parameter(th.empty(n_heads, self.head_dim))
        nn.init.xavier_uniform_(self.att_dst)
        nn.init.xavier_uniform_(self.att_src)
        self.norm = nn.LayerNorm(dim)

    def forward(self, h: th.Tensor, mask: th.Tensor | None) -> tuple[th.Tensor, th.Tensor]:
        """
        :param h: node features, shape ``(B, N, dim)``
        :param mask: kept edges ``mask[b, i, j]`` (i receives from j), diagonal 1, shape ``(B, N, N)``;
            ``None`` for self-loops only (no communication)
        :return: new features ``(B, N, dim)`` and attention ``(B, heads, N, N)``
        """
        bsz, n, dim = h.shape
        if mask is None:
            # A softmax over the agent itself alone is 1, so the message is its own W h: same result, no scores.
            eye = th.eye(n, dtype=h.dtype, device=h.device)
            return self.norm(h + F.elu(self.proj(h), inplace=True)), eye.expand(bsz, self.n_heads, n, n)
        z = self.proj(h).view(bsz, n, self.n_heads, self.head_dim)
        # a . (W h) = (a W) h: both halves of every head's score from one narrow product with h.
        scores = F.linear(h, self.score_weight())
        score_dst, score_src = scores[..., : self.n_heads], scores[..., self.n_heads :]  # (B, N, heads): i, j
        # Scores laid out (B, i, j, heads): receiver i, sender j.
        e = F.leaky_relu(score_dst.unsqueeze(2) + score_src.unsqueeze(1), self.negative_slope)
        # softmax over every j, then keep only the kept edges and renormalise: exactly the softmax over kept
        # neighbours (eq. 13), with gradients reaching the mask (and through it the edge selector).
        weights = th.softmax(e, dim=2) * mask.unsqueeze(-1)
        attention = weights / weights.sum(2, keepdim=True).clamp_min(1e-30)
        out = self.norm(h + F.elu(aggregate(attention, z), inplace=True))
        return out, attention.permute(0, 3, 1, 2)

    def score_weight(self) -> th.Tensor:
        """``(2 heads, dim)``: rows ``a_dst[m] W_m`` then ``a_src[m] W_m``, with ``W_m`` head m's rows of W."""
        w = self.proj.weight.view(self.n_heads, self.head_dim, -1)
        return th.cat([th.einsum("md,mdk->mk", self.att_dst, w), th.einsum("md,mdk->mk", self.att_src, w)])


class SoftCommunicationNetwork(nn.Module):
    """``n_hops`` hops of :class:`GraphAttentionHop` over the same kept-edge mask (K-hop communication).

    :param dim: node feature width
    :param n_heads: attention heads per hop
    :param n_hops: number of hops K
    """

    def __init__(self, dim: int, n_heads: int = 4, n_hops: int = 2) -> None:
        super().__init__()
        if n_hops < 0:
            raise ValueError(f"n_hops must be >= 0, got {n_hops}")
        self.hops = nn.ModuleList(GraphAttentionHop(dim, n_heads) for _ in range(n_hops))

    def forward(self, h: th.Tensor, mask: th.Tensor | None) -> tuple[th.Tensor, list[th.Tensor]]:
        """Return the final node features and every hop's attention ``(B, heads, N, N)``.

        ``mask`` is the kept-edge mask of :meth:`GraphAttentionHop.forward`, ``None`` for self-loops only.
        """
        attentions = []
        for hop in self.hops:
            h, attention = hop(h, mask)
            attentions.append(attention)
        return h, attentions
