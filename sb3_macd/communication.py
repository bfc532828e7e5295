"""Communication in the loss and the logs: the budget (a fixed cost and a Lagrange multiplier on the filter) and the
statistics of the kept edges it reads."""

from __future__ import annotations

from dataclasses import dataclass

import torch as th

from sb3_macd.nn.cdn import in_range_candidates


@dataclass
class CommBudget:
    """What keeping edges costs in the loss, and the budget's multiplier update after each PPO update.

    The loss gains ``(comm_coef + lambda) * kept`` with a budget on the kept fraction of in-range edges
    (``target_kept_fraction``), or ``comm_coef * kept + lambda * messages / target_messages`` with a budget in
    messages per agent per step. After an update an integral moves by ``lagrange_lr`` times the violation, in
    the budget's own units, clipped at 0, and ``lambda = max(0, integral + lagrange_kp * violation)``: with
    ``lagrange_kp`` 0 (the default) ``lambda`` is the integral, a plain Lagrange multiplier; above 0 it is a PI
    controller, whose proportional term lets ``lambda`` fall as soon as the budget is undershot instead of after the
    integral has unwound (Stooke et al. 2020, PID Lagrangian methods). :class:`sb3_macd.MACDPPO` documents them.

    :param multiplier: the current ``lambda`` (``MACDPPO.lagrange_multiplier``, saved with the model)
    :param integral: the integral term (``MACDPPO.lagrange_integral``); None: ``multiplier`` (a model saved before
        the PI term, or ``lagrange_kp`` 0, where they are the same)
    """

    comm_coef: float = 0.0
    target_kept_fraction: float | None = None
    target_messages: float | None = None
    lagrange_lr: float = 0.5
    multiplier: float = 0.0
    lagrange_kp: float = 0.0
    integral: float | None = None

    @property
    def kept_cost(self) -> float:
        return self.comm_coef + (self.multiplier if self.target_kept_fraction is not None else 0.0)

    @property
    def message_cost(self) -> float:
        return self.multiplier / self.target_messages if self.target_messages is not None else 0.0

    def penalty(self, expected_kept: th.Tensor | None, messages: th.Tensor) -> th.Tensor | float:
        """The loss term of one minibatch from its expected kept fraction (None: no candidate edge) and its
        expected messages per agent per step, both differentiable."""
        out: th.Tensor | float = 0.0
        if self.kept_cost > 0 and expected_kept is not None:
            out = out + self.kept_cost * expected_kept
        if self.message_cost > 0:
            out = out + self.message_cost * messages
        return out

    def update(self, expected_kept: float, messages: float) -> float | None:
        """Move the multiplier by the update's mean violation of the budget; the new multiplier, None without one."""
        if self.target_kept_fraction is not None:
            violation = expected_kept - self.target_kept_fraction
        elif self.target_messages is not None:
            violation = (messages - self.target_messages) / self.target_messages
        else:
            return None
        integral = self.multiplier if self.integral is None else self.integral
        self.integral = max(0.0, integral + self.lagrange_lr * violation)
        self.multiplier = max(0.0, self.integral + self.lagrange_kp * violation)
        return self.multiplier


def in_range_statistics(keep_prob: th.Tensor, kl: th.Tensor, comm: th.Tensor) -> tuple[th.Tensor | None, float, float]:
    """Over in-range candidate edges (self excluded): the mean soft keep probability (differentiable; the
    expected kept fraction), and the mean and median cognition difference KL. None and NaNs with no candidate."""
    candidates = in_range_candidates(comm)
    count = candidates.sum()
    if count == 0:
        return None, float("nan"), float("nan")
    expected_kept = (keep_prob * candidates).sum() / count
    in_range = kl.detach()[candidates > 0]
    return expected_kept, in_range.mean().item(), in_range.median().item()


def expected_messages(keep_prob: th.Tensor, comm: th.Tensor) -> th.Tensor:
    """The expected number of kept neighbours per agent per step (self excluded; differentiable)."""
    return (keep_prob * in_range_candidates(comm)).sum() / (comm.shape[0] * comm.shape[-1])


def edge_statistics(edges: th.Tensor, comm: th.Tensor) -> tuple[float, float]:
    """Fraction of in-range candidate edges that are kept, and mean kept neighbours per agent (self excluded)."""
    n = edges.shape[-1]
    off_diagonal = 1.0 - th.eye(n, dtype=edges.dtype, device=edges.device)
    kept = edges.detach() * off_diagonal
    candidates = in_range_candidates(comm).sum()
    fraction = ((kept * comm).sum() / candidates).item() if candidates > 0 else float("nan")
    return fraction, (kept.sum() / (edges.shape[0] * n)).item()
