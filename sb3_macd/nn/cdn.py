"""Cognition difference network (paper III-A, eqs. 6-11)."""

from __future__ import annotations

import math
from typing import NamedTuple

import torch as th
import torch.nn.functional as F
from torch import nn

from sb3_macd.nn.entities import EntitySetEncoder, masked_reconstruction_loss
from sb3_macd.nn.layers import mlp

#: The map f from a cognition difference to the keep-minus-drop logit margin (eq. 11).
EDGE_FNS = ("monotone", "mlp")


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


def in_range_candidates(comm: th.Tensor) -> th.Tensor:
    """The candidate edges: agents within communication range of each other, self excluded, ``(..., N, N)``."""
    n = comm.shape[-1]
    return comm * (1.0 - th.eye(n, dtype=comm.dtype, device=comm.device))


def logistic_noise(like: th.Tensor) -> th.Tensor:
    """``g_keep - g_drop`` for two independent standard Gumbels: a standard logistic sample ``log u - log(1 - u)``."""
    u = th.rand_like(like).clamp_(1e-6, 1.0 - 1e-6)
    return th.log(u) - th.log1p(-u)


def gumbel_keep(margin: th.Tensor, tau: float, hard: bool = True, noise: th.Tensor | None = None) -> th.Tensor:
    """Straight-through Gumbel-Softmax over (keep, drop), returning the "keep" component (eq. 11).

    With two classes, ``softmax((l + g) / tau)[keep] = sigmoid((l_keep - l_drop + g_keep - g_drop) / tau)``
    and the difference of two standard Gumbels is a standard logistic ``log u - log(1 - u)``. Sampling that
    one variable gives exactly ``F.gumbel_softmax``'s distribution at a sixth of its cost. The hard sample
    keeps with probability ``sigmoid(margin)`` whatever ``tau``: the temperature only shapes the gradient.

    :param margin: keep-minus-drop logits ``l_keep - l_drop``, any shape
    :param tau: temperature
    :param hard: 0/1 forward pass with the soft sample's gradient (straight-through)
    :param noise: the logistic noise to use (:func:`logistic_noise`); drawn afresh when None
    """
    if noise is None:
        noise = logistic_noise(margin)
    soft = th.sigmoid((margin + noise) / tau)
    if not hard:
        return soft
    return (soft > 0.5).to(soft.dtype) - soft.detach() + soft


class CDNNoise(NamedTuple):
    """The random draws of one sampling CDN pass, which a rollout keeps so that the update can replay them."""

    edges: th.Tensor  #: logistic noise of the edge samples, (B, N, N)
    cognition: th.Tensor | None = None  #: reparameterisation noise of the cognitions, (B, N, C); None: drawn afresh

    def rows(self, index: th.Tensor | slice) -> CDNNoise:
        """The draws of the samples ``index`` (a minibatch)."""
        return CDNNoise(self.edges[index], None if self.cognition is None else self.cognition[index])


class CDNOutput(NamedTuple):
    """What the CDN hands to the rest of the policy."""

    hidden: th.Tensor  #: encoder features, (B, N, H)
    cognition: th.Tensor  #: sampled cognition C_i (its mean when deterministic), (B, N, C)
    mu: th.Tensor  #: (B, N, C)
    logvar: th.Tensor  #: (B, N, C)
    kl: th.Tensor  #: cognition difference KL(q_i || q_j), (B, N, N)
    keep_margin: th.Tensor  #: f(KL) = l_keep - l_drop, (B, N, N)
    edge_x: th.Tensor  #: f's input x: log(1 + KL), normalised when kl_norm, (B, N, N)
    edges: th.Tensor  #: kept edges (straight-through 0/1), limited to comm, self kept, (B, N, N)
    recon_loss: th.Tensor  #: L2 reconstruction, summed over features, mean over agents, scalar
    prior_kl: th.Tensor  #: KL(q || N(0, I)), summed over C, mean over agents, scalar


class MonotoneEdgeGate(nn.Module):
    """``f(x) = softplus(a) * (b - x)``: keep-minus-drop margin, non-increasing in the cognition difference x.

    The paper's reasoning (III-A) made a constraint: a larger cognition difference never raises the keep
    probability. ``b`` is a learned threshold (edges with ``x < b`` are kept when acting deterministically)
    and ``softplus(a) > 0`` a learned slope.

    :param threshold: initial ``b``
    :param slope: initial ``softplus(a)``
    """

    def __init__(self, threshold: float = 1.0, slope: float = 4.0) -> None:
        super().__init__()
        if slope <= 0:
            raise ValueError(f"edge slope must be > 0, got {slope}")
        self.threshold = nn.Parameter(th.tensor(float(threshold)))
        self.raw_slope = nn.Parameter(th.tensor(math.log(math.expm1(slope))))  # softplus^-1

    @property
    def slope(self) -> th.Tensor:
        return F.softplus(self.raw_slope)

    def forward(self, x: th.Tensor) -> th.Tensor:
        return self.slope * (self.threshold - x)


class MLPEdgeMap(nn.Sequential):
    """The unconstrained ``f``: an MLP from ``x`` to (keep, drop) logits. It learns to keep every edge (see
    benchmarks/RESULTS.md, "Why the filter kept every edge"); kept for comparison and for older models."""

    def __init__(self, hidden: int = 8) -> None:
        super().__init__(*mlp([1, hidden, 2]))

    def forward(self, x: th.Tensor) -> th.Tensor:
        logits = super().forward(x.unsqueeze(-1))
        return logits[..., 0] - logits[..., 1]


class CognitionDifferenceNetwork(nn.Module):
    """VAE cognition ``q(C_i | o_i)``, pairwise cognition difference and Gumbel edge selection.

    All weights are shared across agents, so the module runs at any team size.

    :param obs_dim: width ``D`` of one agent's observation
    :param obs_layout: the observation's entity layout (:class:`~sb3_macd.nn.entities.EntitySetEncoder`): the
        encoder attends over the observed entities and the reconstruction covers the visible ones only; None: a
        plain MLP over the flat vector (the first design, and envs with no layout)
    :param hidden_dim: encoder/decoder width
    :param cognition_dim: size ``C`` of the cognition vector
    :param edge_hidden: width of the map ``f`` (``edge_fn="mlp"`` only)
    :param tau: Gumbel-Softmax temperature (changed during training by ``MACDPPO(tau_final=...)``)
    :param logvar_range: clamp of the posterior log-variance, for numerical safety
    :param edge_fn: ``"monotone"`` (:class:`MonotoneEdgeGate`, the default) or ``"mlp"`` (:class:`MLPEdgeMap`)
    :param edge_threshold: initial threshold of the monotone gate, in units of the KL scale
    :param kl_norm: divide ``log(1 + KL)`` by a running mean of its in-range values before ``f``, so that the
        threshold keeps its meaning while the VAE's KL scale drifts (updated in training mode only)
    :param kl_norm_momentum: momentum of that running mean, per training forward pass
    :param detach_kl: the cognition difference that f reads is computed from detached posteriors, so the
        policy's gradient through the edges moves f only and never the cognitions (which then learn from the VAE
        loss and the node features). Without it PPO can keep edges by making every posterior alike, and the
        cognitions collapse onto the prior (benchmarks/RESULTS.md, "The recipe")
    """

    def __init__(
        self,
        obs_dim: int,
        hidden_dim: int = 64,
        cognition_dim: int = 16,
        edge_hidden: int = 8,
        tau: float = 1.0,
        logvar_range: tuple[float, float] = (-6.0, 4.0),
        edge_fn: str = "monotone",
        edge_threshold: float = 1.0,
        kl_norm: bool = True,
        kl_norm_momentum: float = 0.01,
        detach_kl: bool = False,
        obs_layout: dict | None = None,
    ) -> None:
        super().__init__()
        if tau <= 0:
            raise ValueError(f"tau must be > 0, got {tau}")
        if edge_fn not in EDGE_FNS:
            raise ValueError(f"edge_fn must be one of {EDGE_FNS}, got {edge_fn!r}")
        if not 0.0 < kl_norm_momentum <= 1.0:
            raise ValueError(f"kl_norm_momentum must be in (0, 1], got {kl_norm_momentum}")
        self.tau = float(tau)
        #: edges when acting deterministically: "argmax" (keep iff f(x) > 0) or "sample" (Gumbel samples, as in
        #: training; the cognition is still the posterior mean). Set by the evaluation, not saved with the model.
        self.deterministic_edges = "argmax"
        #: the draws of the last sampling pass that drew its own (read by MACDPPO's rollout buffer)
        self.last_noise: CDNNoise | None = None
        self.kl_norm = bool(kl_norm)
        self.kl_norm_momentum = float(kl_norm_momentum)
        self.detach_kl = bool(detach_kl)
        if self.kl_norm:
            #: running mean of log(1 + KL) over in-range pairs: the unit of f's input
            self.register_buffer("kl_scale", th.ones(()))
        self.logvar_range = logvar_range
        self.obs_layout = obs_layout
        if obs_layout is None:
            self.encoder: nn.Module = mlp([obs_dim, hidden_dim, hidden_dim], last_activation=True)
        else:
            self.encoder = EntitySetEncoder(obs_layout, hidden_dim)
        self.posterior = nn.Linear(hidden_dim, 2 * cognition_dim)
        self.decoder = mlp([cognition_dim, hidden_dim, obs_dim])
        self.edge_fn = MonotoneEdgeGate(edge_threshold) if edge_fn == "monotone" else MLPEdgeMap(edge_hidden)

    def edge_input(self, kl: th.Tensor, comm: th.Tensor) -> th.Tensor:
        """``x = log(1 + KL)``, in units of its running in-range mean when ``kl_norm`` (updated in training)."""
        x = th.log1p(kl)
        if not self.kl_norm:
            return x
        if self.training:
            with th.no_grad():
                candidates = in_range_candidates(comm)
                count = candidates.sum()
                if count > 0:
                    batch_mean = (x * candidates).sum() / count
                    self.kl_scale.lerp_(batch_mean.clamp_min(1e-6), self.kl_norm_momentum)
        return x / self.kl_scale

    def forward(
        self, obs: th.Tensor, comm: th.Tensor, deterministic: bool = False, noise: CDNNoise | None = None
    ) -> CDNOutput:
        """
        :param obs: per-agent observations, shape ``(B, N, D)``
        :param comm: communication adjacency (1 = in range, diagonal ignored), shape ``(B, N, N)``
        :param deterministic: use the posterior mean and the argmax edges instead of samples
        :param noise: the draws of the edge samples and the cognitions: MACDPPO passes the rollout's, so that the
            update evaluates the rollout's actions under the edges and cognitions they were taken with. Drawn
            afresh (and kept in ``last_noise``) when None; a ``cognition`` of None draws the cognitions afresh.
        """
        hidden = self.encoder(obs)
        mu, logvar = self.posterior(hidden).chunk(2, dim=-1)
        logvar = logvar.clamp(*self.logvar_range)
        eps = None
        if deterministic:
            cognition = mu
        else:
            eps = th.randn_like(mu) if noise is None or noise.cognition is None else noise.cognition
            cognition = mu + (0.5 * logvar).exp() * eps
        recon = self.decoder(cognition)
        if self.obs_layout is None:
            recon_loss = (recon - obs).pow(2).sum(-1).mean()
        else:
            recon_loss = masked_reconstruction_loss(recon, obs, self.obs_layout)
        prior_kl = 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar).sum(-1).mean()

        kl = pairwise_gaussian_kl(mu.detach(), logvar.detach()) if self.detach_kl else pairwise_gaussian_kl(mu, logvar)
        x = self.edge_input(kl, comm)
        margin = self.edge_fn(x)
        if deterministic and self.deterministic_edges == "argmax":
            keep = (margin > 0).to(obs.dtype)
        elif deterministic:  # sampled edges with fresh noise, for acting
            keep = gumbel_keep(margin, self.tau)
        elif noise is None:
            edge_noise = logistic_noise(margin)
            self.last_noise = CDNNoise(edge_noise.detach(), eps)
            keep = gumbel_keep(margin, self.tau, noise=edge_noise)
        else:
            keep = gumbel_keep(margin, self.tau, noise=noise.edges)
        n = obs.shape[1]
        eye = th.eye(n, dtype=obs.dtype, device=obs.device)
        edges = keep * comm * (1.0 - eye) + eye
        return CDNOutput(hidden, cognition, mu, logvar, kl, margin, x, edges, recon_loss, prior_kl)

    def keep_probability(self, out: CDNOutput, through_kl: bool = False) -> th.Tensor:
        """P(keep) = sigmoid(f(x)) of every edge of ``out``: the expected edge under the Gumbel noise, what a price
        on kept edges (MACDPPO's ``comm_coef`` / ``target_kept_fraction``) acts on. By default it is differentiable
        in f only: a price should move the gate, not the cognitions (through the KL it pushes every posterior
        apart and wrecks the encoder); ``through_kl=True`` is that ablation."""
        if through_kl:
            return th.sigmoid(out.keep_margin)
        return th.sigmoid(self.edge_fn(out.edge_x.detach()))
