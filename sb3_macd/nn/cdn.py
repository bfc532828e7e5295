"""Cognition difference network (paper III-A, eqs. 6-11)."""

from __future__ import annotations

from typing import NamedTuple

import torch as th
from torch import nn


def mlp(sizes: list[int], activation: type[nn.Module] = nn.ReLU, last_activation: bool = False) -> nn.Sequential:
    """Fully connected layers ``sizes[0] -> ... -> sizes[-1]`` with ``activation`` between them."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or last_activation:
            # In place when it can be: a Linear's backward does not need its output (20% faster per layer).
            layers.append(activation(inplace=True) if activation is nn.ReLU else activation())
    return nn.Sequential(*layers)


def pairwise_gaussian_kl(mu: th.Tensor, logvar: th.Tensor) -> th.Tensor:
    """``KL(q_i || q_j)`` for every pair of diagonal Gaussians, in closed form (eq. 10).

    ``KL = 0.5 * sum_k [logvar_j - logvar_i + (var_i + (mu_i - mu_j)^2) / var_j - 1]``, expanded so that the
    ``(B, N, N)`` result comes from batched matrix products instead of a ``(B, N, N, C)`` intermediate.

    :param mu: means, shape ``(B, N, C)``
    :param logvar: log-variances, shape ``(B, N, C)``
    :return: ``kl[b, i, j] = KL(q_i || q_j)``, shape ``(B, N, N)``
    """
    var = logvar.exp()
    inv_var = (-logvar).exp()
    # sum_k (var_i + mu_i^2) / var_j  -  2 mu_i mu_j / var_j  +  mu_j^2 / var_j
    quad = th.bmm(var + mu * mu, inv_var.transpose(1, 2)) - 2.0 * th.bmm(mu, (mu * inv_var).transpose(1, 2))
    quad = quad + (mu * mu * inv_var).sum(-1).unsqueeze(1)
    logdet = logvar.sum(-1)
    kl = 0.5 * (quad + logdet.unsqueeze(1) - logdet.unsqueeze(2) - mu.shape[-1])
    return kl.clamp_min(0.0)  # rounding can dip a hair below zero on the diagonal


def gumbel_keep(logits: th.Tensor, tau: float, hard: bool = True) -> th.Tensor:
    """Straight-through Gumbel-Softmax over (keep, drop) logits, returning the "keep" component (eq. 11).

    With two classes, ``softmax((l + g) / tau)[keep] = sigmoid((l_keep - l_drop + g_keep - g_drop) / tau)``
    and the difference of two standard Gumbels is a standard logistic ``log u - log(1 - u)``. Sampling that
    one variable gives exactly ``F.gumbel_softmax``'s distribution at a sixth of its cost.

    :param logits: shape ``(..., 2)``, index 0 = keep
    :param tau: temperature
    :param hard: 0/1 forward pass with the soft sample's gradient (straight-through)
    """
    u = th.rand_like(logits[..., 0]).clamp_(1e-6, 1.0 - 1e-6)
    soft = th.sigmoid((logits[..., 0] - logits[..., 1] + th.log(u) - th.log1p(-u)) / tau)
    if not hard:
        return soft
    return (soft > 0.5).to(soft.dtype) - soft.detach() + soft


class CDNOutput(NamedTuple):
    """What the CDN hands to the rest of the policy."""

    hidden: th.Tensor  #: encoder features, (B, N, H)
    cognition: th.Tensor  #: sampled cognition C_i (its mean when deterministic), (B, N, C)
    mu: th.Tensor  #: (B, N, C)
    logvar: th.Tensor  #: (B, N, C)
    kl: th.Tensor  #: cognition difference KL(q_i || q_j), (B, N, N)
    keep_logits: th.Tensor  #: f(KL), (B, N, N, 2)
    edges: th.Tensor  #: kept edges (straight-through 0/1), limited to comm, self kept, (B, N, N)
    recon_loss: th.Tensor  #: L2 reconstruction, summed over features, mean over agents, scalar
    prior_kl: th.Tensor  #: KL(q || N(0, I)), summed over C, mean over agents, scalar


class CognitionDifferenceNetwork(nn.Module):
    """VAE cognition ``q(C_i | o_i)``, pairwise cognition difference and Gumbel edge selection.

    All weights are shared across agents, so the module runs at any team size.

    :param obs_dim: width ``D`` of one agent's observation
    :param hidden_dim: encoder/decoder width
    :param cognition_dim: size ``C`` of the cognition vector
    :param edge_hidden: width of the map ``f`` from a cognition difference to keep/drop logits
    :param tau: Gumbel-Softmax temperature
    :param logvar_range: clamp of the posterior log-variance, for numerical safety
    """

    def __init__(
        self,
        obs_dim: int,
        hidden_dim: int = 64,
        cognition_dim: int = 16,
        edge_hidden: int = 8,
        tau: float = 1.0,
        logvar_range: tuple[float, float] = (-6.0, 4.0),
    ) -> None:
        super().__init__()
        if tau <= 0:
            raise ValueError(f"tau must be > 0, got {tau}")
        self.tau = float(tau)
        self.logvar_range = logvar_range
        self.encoder = mlp([obs_dim, hidden_dim, hidden_dim], last_activation=True)
        self.posterior = nn.Linear(hidden_dim, 2 * cognition_dim)
        self.decoder = mlp([cognition_dim, hidden_dim, obs_dim])
        self.edge_fn = mlp([1, edge_hidden, 2])

    def forward(self, obs: th.Tensor, comm: th.Tensor, deterministic: bool = False) -> CDNOutput:
        """
        :param obs: per-agent observations, shape ``(B, N, D)``
        :param comm: communication adjacency (1 = in range, diagonal ignored), shape ``(B, N, N)``
        :param deterministic: use the posterior mean and the argmax edges instead of samples
        """
        hidden = self.encoder(obs)
        mu, logvar = self.posterior(hidden).chunk(2, dim=-1)
        logvar = logvar.clamp(*self.logvar_range)
        if deterministic:
            cognition = mu
        else:
            cognition = mu + (0.5 * logvar).exp() * th.randn_like(mu)
        recon = self.decoder(cognition)
        recon_loss = (recon - obs).pow(2).sum(-1).mean()
        prior_kl = 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar).sum(-1).mean()

        kl = pairwise_gaussian_kl(mu, logvar)
        keep_logits = self.edge_fn(th.log1p(kl).unsqueeze(-1))
        if deterministic:
            keep = (keep_logits[..., 0] > keep_logits[..., 1]).to(obs.dtype)
        else:
            keep = gumbel_keep(keep_logits, self.tau)
        n = obs.shape[1]
        eye = th.eye(n, dtype=obs.dtype, device=obs.device)
        edges = keep * comm * (1.0 - eye) + eye
        return CDNOutput(hidden, cognition, mu, logvar, kl, keep_logits, edges, recon_loss, prior_kl)
