"""MACD-RL's PPO update: SB3's ``PPO.train`` with per-agent ratios and values, the VAE loss (eq. 20) and the
communication budget, as a mixin of :class:`sb3_macd.MACDPPO` (which holds the settings it reads)."""

from __future__ import annotations

import collections
from typing import Any, NamedTuple

import numpy as np
import torch as th
import torch.nn.functional as F
from stable_baselines3.common.utils import explained_variance

from sb3_macd.buffers import AgentRolloutBuffer, EdgeNoiseRolloutBuffer
from sb3_macd.communication import CommBudget, edge_statistics, expected_messages, in_range_statistics
from sb3_macd.nn.cdn import CDNNoise
from sb3_macd.policies import MACDPolicy


class UpdateInputs(NamedTuple):
    """The rollout as one update reads it: team arrays, or per-agent ones (``agent_credit``), ``(n_samples, ...)``."""

    data: Any  #: SB3's ``DictRolloutBufferSamples`` of the whole rollout
    actions: th.Tensor  #: (n, N) long
    noise: CDNNoise | None  #: the rollout's draws of the edges (and the cognitions), when stored
    agent_credit: bool  #: per-agent values, advantages and ratios
    targets: th.Tensor  #: the critic's targets: team returns (n,) or normalised agent returns (n, N)
    old_values: th.Tensor  #: the rollout's values, in the targets' units
    advantages: th.Tensor  #: (n,) team or (n, N) per agent
    old_agent_log_prob: th.Tensor | None  #: (n, N) per-agent old log-probabilities; None: the joint ratio

    @property
    def size(self) -> int:
        return len(self.actions)


class MACDUpdate:
    """``train()`` of :class:`sb3_macd.MACDPPO`: prepare the rollout's arrays (:meth:`_update_inputs`), run
    ``n_epochs`` passes of minibatches (:meth:`_minibatch_loss`), then log and move the budget (:meth:`_record_update`).
    The attributes it reads (``n_epochs``, ``cd_coef``, ``target_kept_fraction``, ...) are MACDPPO's."""

    def train(self) -> None:
        """One PPO update over the rollout (SB3's ``PPO.train`` plus the MACD-RL terms): prepare the rollout's
        arrays, run ``n_epochs`` passes of minibatches (:meth:`_minibatch_loss`), then log and move the budget."""
        if not isinstance(self.policy, MACDPolicy):
            return super().train()
        policy = self.policy
        policy.set_training_mode(True)
        self._update_learning_rate(policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_range_vf = None if self.clip_range_vf is None else self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
        tau = self._anneal_tau()
        budget = self.comm_budget()
        batch = self._update_inputs()
        logs: dict[str, list[float]] = collections.defaultdict(list)
        approx_kl_divs: list[float] = []
        loss = th.zeros(())
        for epoch in range(self.n_epochs):
            approx_kl_divs = []
            stop = False
            for idx in th.randperm(batch.size).split(self.batch_size):
                loss, log_ratio = self._minibatch_loss(batch, idx, clip_range, clip_range_vf, budget, logs)
                with th.no_grad():
                    approx_kl_div = th.mean((th.exp(log_ratio) - 1) - log_ratio).cpu().numpy()
                    approx_kl_divs.append(approx_kl_div)
                if self.target_kl is not None and approx_kl_div > 1.5 * self.target_kl:
                    stop = True
                    if self.verbose >= 1:
                        print(f"Early stopping at step {epoch} due to reaching max kl: {approx_kl_div:.2f}")
                    break
                policy.optimizer.zero_grad()
                loss.backward()
                norms = self._clip_gradients()
                logs["grad_norm"].append(norms[0])
                if norms[1] is not None:
                    logs["gate_grad_norm"].append(norms[1])
                policy.optimizer.step()
            self._n_updates += 1
            if stop:
                break
        self._record_update(batch, logs, approx_kl_divs, loss, clip_range, clip_range_vf, tau, budget)

    def _clip_gradients(self) -> tuple[float, float | None]:
        """Clip the gradients to ``max_grad_norm``: all at once (SB3's), or, with ``separate_gate_clip``, the CDN's
        map f apart from the rest; return the norms before clipping of the whole policy's gradient and of f's (None
        without a CDN)."""
        policy = self.policy
        gate = list(policy.features_extractor.cdn.edge_fn.parameters()) if policy.comm_mode == "cdn" else []
        gate_grads = [p.grad for p in gate if p.grad is not None]
        gate_norm = th.linalg.vector_norm(th.stack([th.linalg.vector_norm(g) for g in gate_grads])) if gate_grads else None
        if not (self.separate_gate_clip and gate):
            total = th.nn.utils.clip_grad_norm_(policy.parameters(), self.max_grad_norm)
            return total.item(), None if gate_norm is None else gate_norm.item()
        ids = {id(p) for p in gate}
        rest = th.nn.utils.clip_grad_norm_([p for p in policy.parameters() if id(p) not in ids], self.max_grad_norm)
        th.nn.utils.clip_grad_norm_(gate, self.max_grad_norm)
        total = rest if gate_norm is None else th.sqrt(rest**2 + gate_norm**2)
        return total.item(), None if gate_norm is None else gate_norm.item()

    def comm_budget(self) -> CommBudget:
        """The communication cost and budget of this update, from the model's settings and multiplier."""
        return CommBudget(self.comm_coef, self.target_kept_fraction, self.target_messages, self.lagrange_lr,
                          self.lagrange_multiplier, self.lagrange_kp, self.lagrange_integral)  # fmt: skip

    def _update_inputs(self) -> UpdateInputs:
        """The whole rollout once, with what the minibatches need: per-agent clipping needs per-agent old
        log-probabilities, which SB3's buffer does not keep (it stores the joint one)."""
        policy = self.policy
        data = next(self.rollout_buffer.get(batch_size=None))
        actions = data.actions.long()
        noise = None
        if isinstance(self.rollout_buffer, EdgeNoiseRolloutBuffer) and policy.comm_mode == "cdn":
            stored = self.rollout_buffer.noise_of_last_samples()
            if stored is not None:
                cognition = None if stored.cognition is None else th.as_tensor(stored.cognition, device=self.device)
                noise = CDNNoise(th.as_tensor(stored.edges, device=self.device), cognition)
        agent_credit = isinstance(self.rollout_buffer, AgentRolloutBuffer) and policy.critic == "agent"
        if not agent_credit:
            old_agent_log_prob = (
                self._agent_log_probs(data.observations, actions, noise) if self.ratio_mode == "agent" else None
            )
            return UpdateInputs(data, actions, noise, False, data.returns, data.old_values, data.advantages,
                                old_agent_log_prob)  # fmt: skip
        arrays = {
            k: th.as_tensor(v, device=self.device) for k, v in self.rollout_buffer.agent_arrays_of_last_samples().items()
        }
        policy.value_norm.update(arrays["agent_returns"])
        # The critic's targets and old values in the updated normalisation (MAPPO's ValueNorm order).
        targets = policy.value_norm.normalize(arrays["agent_returns"])
        old_values = policy.value_norm.normalize(arrays["agent_values"])
        return UpdateInputs(data, actions, noise, True, targets, old_values, arrays["agent_advantages"],
                            arrays["agent_log_probs"])  # fmt: skip

    def _minibatch_loss(
        self,
        batch: UpdateInputs,
        idx: th.Tensor,
        clip_range: float,
        clip_range_vf: float | None,
        budget: CommBudget,
        logs: dict[str, list[float]],
    ) -> tuple[th.Tensor, th.Tensor]:
        """The loss of the samples ``idx`` (eq. 20, plus the budget's penalty) and their log-ratios; appends the
        minibatch's statistics to ``logs``."""
        policy = self.policy
        obs = {key: value[idx] for key, value in batch.data.observations.items()}
        noise = None if batch.noise is None else batch.noise.rows(idx)
        evaluated = policy.evaluate_actions_detailed(obs, batch.actions[idx], noise=noise)
        advantages = batch.advantages[idx]  # (B,) team, or (B, N) per agent
        if self.normalize_advantage and len(advantages) > 1:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        if batch.old_agent_log_prob is not None:
            log_ratio = evaluated.agent_log_prob - batch.old_agent_log_prob[idx]  # (B, N)
            adv = advantages if batch.agent_credit else advantages.unsqueeze(1)
        else:
            log_ratio = evaluated.agent_log_prob.sum(-1) - batch.data.old_log_prob[idx]  # (B,)
            adv = advantages
        ratio = th.exp(log_ratio)
        clipped = th.min(adv * ratio, adv * th.clamp(ratio, 1 - clip_range, 1 + clip_range))
        if clipped.dim() == 2 and self.agent_objective == "sum":
            clipped = clipped.sum(-1)  # per sample, the agents' terms add up, as the joint ratio's gradient does
        policy_loss = -clipped.mean()
        logs["pg"].append(policy_loss.item())
        logs["clip"].append(th.mean((th.abs(ratio - 1) > clip_range).float()).item())

        values = evaluated.values
        if clip_range_vf is not None:
            old_values = batch.old_values[idx]
            values = old_values + th.clamp(values - old_values, -clip_range_vf, clip_range_vf)
        value_loss = F.mse_loss(batch.targets[idx], values)
        logs["value"].append(value_loss.item())
        entropy_loss = -evaluated.agent_entropy.mean()
        logs["entropy"].append(entropy_loss.item())
        loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss

        cdn = evaluated.comm.cdn
        if cdn is not None:
            loss = loss + self._cdn_terms(cdn, obs["comm"], budget, logs)
        kept, degree = edge_statistics(evaluated.comm.edges, obs["comm"])
        logs["kept"].append(kept)
        logs["degree"].append(degree)
        return loss, log_ratio

    def _cdn_terms(self, cdn: Any, comm: th.Tensor, budget: CommBudget, logs: dict[str, list[float]]) -> th.Tensor | float:
        """The CDN's part of a minibatch's loss: ``cd_coef`` times its VAE loss (MACD-RL only) plus the budget's
        penalty on the expected kept edges; appends their statistics to ``logs``."""
        policy = self.policy
        out: th.Tensor | float = 0.0
        cd_loss = cdn.recon_loss + self.cd_kl_weight * cdn.prior_kl
        logs["cd"].append(cd_loss.item())
        logs["recon"].append(cdn.recon_loss.item())
        logs["prior"].append(cdn.prior_kl.item())
        if policy.comm_mode == "cdn" and self.cd_coef > 0:
            out = out + self.cd_coef * cd_loss
        keep_prob = policy.features_extractor.cdn.keep_probability(cdn, through_kl=self.cost_through_kl)
        expected_kept, kl_mean, kl_median = in_range_statistics(keep_prob, cdn.kl, comm)
        messages = expected_messages(keep_prob, comm)
        out = out + budget.penalty(expected_kept, messages)
        logs["p_messages"].append(messages.item())
        if expected_kept is not None:
            logs["p_keep"].append(expected_kept.item())
            logs["kl"].append(kl_mean)
            logs["kl_med"].append(kl_median)
        return out

    def _record_update(
        self,
        batch: UpdateInputs,
        logs: dict[str, list[float]],
        approx_kl_divs: list[float],
        loss: th.Tensor,
        clip_range: float,
        clip_range_vf: float | None,
        tau: float,
        budget: CommBudget,
    ) -> None:
        """SB3's ``train/*`` keys, the CDN's ``comm/*`` keys; the budget's multiplier moves here, once per update."""
        buffer = self.rollout_buffer
        if batch.agent_credit:
            explained_var = explained_variance(buffer.agent_values.flatten(), buffer.agent_returns.flatten())
        else:
            explained_var = explained_variance(buffer.values.flatten(), buffer.returns.flatten())
        record = self.logger.record
        record("train/entropy_loss", np.mean(logs["entropy"]))
        record("train/policy_gradient_loss", np.mean(logs["pg"]))
        record("train/value_loss", np.mean(logs["value"]))
        record("train/approx_kl", np.mean(approx_kl_divs))
        record("train/clip_fraction", np.mean(logs["clip"]))
        record("train/loss", loss.item())
        record("train/explained_variance", explained_var)
        if logs["grad_norm"]:
            record("train/grad_norm", np.mean(logs["grad_norm"]))  # before clipping
        if logs["gate_grad_norm"]:
            record("comm/gate_grad_norm", np.mean(logs["gate_grad_norm"]))
        if logs["cd"]:
            record("train/cd_loss", np.mean(logs["cd"]))
            record("train/cd_recon", np.mean(logs["recon"]))
            record("train/cd_kl", np.mean(logs["prior"]))
        record("comm/kept_edge_fraction", np.nanmean(logs["kept"]) if np.isfinite(logs["kept"]).any() else 0.0)
        record("comm/mean_degree", np.mean(logs["degree"]))
        if logs["p_keep"]:
            expected_kept = float(np.mean(logs["p_keep"]))
            record("comm/expected_kept_fraction", expected_kept)
            record("comm/kl_in_range_mean", np.mean(logs["kl"]))
            record("comm/kl_in_range_median", np.mean(logs["kl_med"]))
            cdn_module = self.policy.features_extractor.cdn
            if cdn_module.kl_norm:
                record("comm/kl_scale", cdn_module.kl_scale.item())
            record("comm/tau", tau)
            mean_messages = float(np.mean(logs["p_messages"]))
            record("comm/expected_messages", mean_messages)
            if budget.update(expected_kept, mean_messages) is not None:
                self.lagrange_multiplier, self.lagrange_integral = budget.multiplier, budget.integral
                record("comm/lagrange_multiplier", self.lagrange_multiplier)
        record("train/n_updates", self._n_updates, exclude="tensorboard")
        record("train/clip_range", clip_range)
        if clip_range_vf is not None:
            record("train/clip_range_vf", clip_range_vf)

    @th.no_grad()
    def _agent_log_probs(
        self, observations: dict[str, th.Tensor], actions: th.Tensor, noise: CDNNoise | None = None
    ) -> th.Tensor:
        """Per-agent log-probabilities of the rollout's actions under the (not yet updated) policy."""
        chunks = []
        for start in range(0, len(actions), self.batch_size):
            part = slice(start, start + self.batch_size)
            obs = {key: value[part] for key, value in observations.items()}
            rows = None if noise is None else noise.rows(part)
            chunks.append(self.policy.evaluate_actions_detailed(obs, actions[part], noise=rows).agent_log_prob)
        return th.cat(chunks)
