"""``MACDPPO``: SB3's PPO with the cognition-difference (VAE) loss of eq. 20 and multi-agent ratio clipping."""

from __future__ import annotations

import io
import pathlib
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.logger import TensorBoardOutputFormat
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.utils import obs_as_tensor
from torch.utils.tensorboard import SummaryWriter

from sb3_macd.buffers import AgentRolloutBuffer, EdgeNoiseRolloutBuffer, per_agent_rewards, reward_scale
from sb3_macd.envs.vec import check_normalisation, check_same_observation_width, env_obs_layout
from sb3_macd.nn.cdn import CDNNoise
from sb3_macd.policies import MACDPolicy
from sb3_macd.serialization import read_data, safe_custom_objects
from sb3_macd.update import MACDUpdate

RATIO_MODES = ("agent", "joint")


class MACDPPO(MACDUpdate, PPO):
    """PPO for MACD-RL: minimises ``vf_coef * L_V + L_pi - ent_coef * H + cd_coef * L_cd`` (paper eq. 20).

    ``L_cd`` is the CDN's VAE loss, reconstruction L2 + KL(q || N(0, I)) averaged over agents (eq. 19).
    Everything else is SB3's ``PPO.train``: clipping, value clipping, ``target_kl`` early stop, advantage
    normalisation, gradient clipping, and its logging keys, plus ``train/cd_loss``, ``train/cd_recon``,
    ``train/cd_kl``, ``comm/kept_edge_fraction`` and ``comm/mean_degree``.

    **Credit.** New models get a value per agent (``MACDPolicy(critic="agent")``): the rollout keeps each agent's
    own reward (the env's ``info["agent_reward"]``; any team-level change a wrapper made to the reward, such as a
    success bonus, is added to every agent), the returns are GAE per agent, the critic learns them normalised
    (MAPPO's ValueNorm), and each agent's probability ratio is clipped against its own advantage (Algorithm 1's
    r = (r_1, ..., r_N); MAPPO's and TRANSFER's reference PPO). Models of the first design have one pooled team
    value (``critic="team"``), trained as before. New models also read the env's observation layout
    (``obs_layout``) so that each agent attends over every entity it observes.

    :param ratio_mode: with the team critic: ``"agent"`` clips each agent's probability ratio separately against
        the shared team advantage; ``"joint"`` (its default) clips the ratio of the joint action's probability
        (SB3's behaviour for MultiDiscrete). With the agent critic only ``"agent"`` applies (its default).
        In every mode the entropy bonus is the mean per-agent entropy, so ``ent_coef`` does not scale with N.
    :param cd_coef: weight ``beta4`` of the VAE loss
    :param cd_kl_weight: weight of the prior term inside the VAE loss, ``L_cd = recon + cd_kl_weight * KL(q || p)``
        (1: the paper's eq. 19; below 1, a beta-VAE, keeps the cognitions from collapsing onto the prior:
        benchmarks/RESULTS.md, "The recipe")
    :param comm_coef: communication cost: this times the expected fraction of in-range candidate edges that
        the CDN keeps (the mean of the soft keep probabilities ``sigmoid(f)``), added to the loss, as IC3Net,
        ATOC and I2C price their gates. 0 disables it.
    :param target_kept_fraction: a Lagrange multiplier ``lambda >= 0`` on the same expected kept fraction holds
        it near this target: after each update
        ``lambda += lagrange_lr * (kept - target)``, clipped at 0, and the loss gains ``lambda * kept``. None
        (the default, as in the paper; chosen on validation episodes at N=15, benchmarks/RESULTS.md "The filter's
        trade-off on validation episodes") disables it. Only MACD-RL (``comm="cdn"``) has a filter; the other
        methods ignore these terms.
    :param target_messages: a budget in messages instead of a fraction: the same multiplier holds the expected
        number of kept neighbours per agent per step at most at this many (``lambda += lagrange_lr * (messages -
        target) / target``, the loss gains ``lambda * messages / target``). Below the budget the multiplier decays
        to 0, so a small team with few agents in range keeps them all, and a large one keeps a smaller share.
        Needs ``target_kept_fraction=None``.
    :param lagrange_lr: step size of that multiplier per update
    :param lagrange_kp: proportional gain of the multiplier: ``lambda = max(0, integral + lagrange_kp * violation)``
        with the integral moving by ``lagrange_lr * violation`` (a PI controller; 0, the default: the integral alone,
        as before). Without it the multiplier winds up while the budget is exceeded and keeps pushing long after:
        Table I's nav29 cell, held at 0.5, kept 0.35 of its edges at 600k steps (benchmarks/RESULTS.md "filter_drift")
    :param cost_through_kl: let the communication cost's gradient reach the cognitions through the KL, not only
        the map f (an ablation; off by default, benchmarks/RESULTS.md says why)
    :param store_edge_noise: keep the Gumbel noise of the rollout's edges and reuse it in the update, so that
        PPO's ratio compares the actions under the edges they were taken with (:class:`EdgeNoiseRolloutBuffer`).
        False resamples the edges in every pass, as before; kept for that ablation.
    :param store_cognition_noise: keep the reparameterisation noise of the rollout's cognitions too and reuse it
        in the update. The SCN reads the sampled cognitions (eq. 12), so without it the update's policy sees
        other cognitions than the rollout's and PPO's ratio is off 1 at unchanged weights (a mean per-agent
        ``|log-ratio|`` of 0.017 for the 7v2 model, benchmarks/RESULTS.md "ratio_at_rest"). Off by default: the
        shipped navigation models were trained without it; ``predator_prey_macd.yaml`` sets it.
    :param separate_gate_clip: clip the gradient of the CDN's map f (two scalars in the monotone f) to
        ``max_grad_norm`` on its own, and the rest of the network's as SB3 clips a whole policy. f's threshold is
        shared by every edge of the batch, so its straight-through gradient sums over them all: in the first 7v2
        updates its norm averaged 792 against 0.87 for TRANSFER's whole network, and one global clip scaled every
        other gradient by about 1/1,000, which with Adam gave updates 50 to 100 times TRANSFER's approx_kl
        (benchmarks/RESULTS.md "update_drift"). With it, the network's gradient is clipped as TRANSFER's is. Off by
        default, as ``store_cognition_noise`` (and set with it in ``predator_prey_macd.yaml``).
    :param agent_objective: with per-agent ratios, the clipped objectives of a sample's agents are averaged
        (``"mean"``, MAPPO's) or added up (``"sum"``: the policy term then weighs as much against the value and
        entropy terms of the shared network as the joint ratio's does, whatever N)
    :param tau_final: if set, the Gumbel temperature anneals linearly from the policy's ``tau`` to this over
        the training run (a hard straight-through sample keeps with ``sigmoid(f)`` at every temperature, so
        this changes the filter's gradient only)
    :param kwargs: everything ``stable_baselines3.PPO`` takes
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {**PPO.policy_aliases, "MACDPolicy": MACDPolicy}

    def __init__(
        self,
        policy: str | type[BasePolicy],
        env: Any,
        cd_coef: float = 0.05,
        cd_kl_weight: float = 1.0,
        ratio_mode: str | None = None,
        comm_coef: float = 0.0,
        target_kept_fraction: float | None = None,
        lagrange_lr: float = 0.5,
        lagrange_kp: float = 0.0,
        target_messages: float | None = None,
        tau_final: float | None = None,
        cost_through_kl: bool = False,
        store_edge_noise: bool = True,
        store_cognition_noise: bool = False,
        separate_gate_clip: bool = False,
        agent_objective: str = "mean",
        **kwargs: Any,
    ) -> None:
        _check_settings(ratio_mode, cd_coef, cd_kl_weight, comm_coef, lagrange_lr, tau_final, agent_objective)
        _check_budget(target_kept_fraction, target_messages, lagrange_kp, store_edge_noise, store_cognition_noise)
        self.cd_coef = float(cd_coef)
        self.cd_kl_weight = float(cd_kl_weight)
        self.comm_coef = float(comm_coef)
        self.target_kept_fraction = None if target_kept_fraction is None else float(target_kept_fraction)
        self.lagrange_lr = float(lagrange_lr)
        self.lagrange_kp = float(lagrange_kp)
        self.target_messages = None if target_messages is None else float(target_messages)
        self.tau_final = None if tau_final is None else float(tau_final)
        self.cost_through_kl = bool(cost_through_kl)
        self.store_edge_noise = bool(store_edge_noise)
        self.store_cognition_noise = bool(store_cognition_noise)
        self.separate_gate_clip = bool(separate_gate_clip)
        self.agent_objective = agent_objective
        #: the Lagrange multiplier of the budget, target_kept_fraction or target_messages (saved with the model)
        self.lagrange_multiplier = 0.0
        #: its integral term (saved with the model; None: the multiplier, as in models saved before lagrange_kp)
        self.lagrange_integral: float | None = None
        self._tau_initial: float | None = None
        #: what the model was trained on ({"env", "env_kwargs", "method", "stage"}), saved with it; set by train.py
        self.scenario_config: dict[str, Any] | None = None
        policy_kwargs = _current_design(policy, env, dict(kwargs.pop("policy_kwargs", None) or {}))
        critic = policy_kwargs.get("critic", "team") if _is_macd_policy(policy) else "team"
        if ratio_mode is None:
            ratio_mode = "agent" if critic == "agent" else "joint"
        if critic == "agent" and ratio_mode != "agent":
            raise ValueError("with per-agent values (critic='agent') each agent's ratio is clipped: ratio_mode='agent'")
        self.ratio_mode = ratio_mode  # the rollout buffer follows the critic (_setup_model)
        super().__init__(policy, env, policy_kwargs=policy_kwargs, **kwargs)

    def _setup_model(self) -> None:
        ours = (None, EdgeNoiseRolloutBuffer, AgentRolloutBuffer)
        dict_obs = isinstance(self.observation_space, spaces.Dict)
        if _is_macd_policy(self.policy_class) and dict_obs and self.rollout_buffer_class in ours:
            # The buffer follows the critic (a loaded model's recorded buffer class may be the other one).
            agent = (self.policy_kwargs or {}).get("critic", "team") == "agent"
            self.rollout_buffer_class = AgentRolloutBuffer if agent else EdgeNoiseRolloutBuffer
            self.ratio_mode = "agent" if agent else (self.ratio_mode or "joint")
        super()._setup_model()
        self._attach_noise_source()

    #: set by train.py on resume: TensorBoard drops the events a killed segment wrote after this step
    tensorboard_purge_step: int | None = None

    def _setup_learn(self, *args: Any, **kwargs: Any) -> Any:
        result = super()._setup_learn(*args, **kwargs)
        if self.tensorboard_purge_step is not None:
            for output in self._logger.output_formats:
                if isinstance(output, TensorBoardOutputFormat):
                    folder = output.writer.log_dir
                    output.writer.close()
                    output.writer = SummaryWriter(log_dir=folder, purge_step=self.tensorboard_purge_step)
            self.tensorboard_purge_step = None
        return result

    def _attach_noise_source(self) -> None:
        if isinstance(self.rollout_buffer, EdgeNoiseRolloutBuffer):
            self.rollout_buffer.noise_source = self._rollout_noise if self.store_edge_noise else None

    def _rollout_noise(self) -> CDNNoise | None:
        """The draws of the edges (and, with ``store_cognition_noise``, the cognitions) the policy sampled for the
        current rollout step, as arrays (None without a CDN)."""
        if not isinstance(self.policy, MACDPolicy) or self.policy.comm_mode != "cdn":
            return None
        noise = getattr(self.policy, "rollout_noise", None)
        if noise is None:
            return None
        keep = self.store_cognition_noise and noise.cognition is not None
        return CDNNoise(noise.edges.cpu().numpy(), noise.cognition.cpu().numpy() if keep else None)

    @staticmethod
    def _wrap_env(env: Any, verbose: int = 0, monitor_wrapper: bool = True) -> Any:
        env = PPO._wrap_env(env, verbose, monitor_wrapper)
        check_normalisation(env)
        return env

    def set_env(self, env: Any, force_reset: bool = True) -> None:
        """SB3's ``set_env``, also accepting another team size N or number of envs (same observation width D)."""
        env = self._wrap_env(env, self.verbose)
        if env.observation_space != self.observation_space or env.num_envs != self.n_envs:
            check_same_observation_width(self.observation_space, env.observation_space)
            self.observation_space, self.action_space = env.observation_space, env.action_space
            self.policy.observation_space, self.policy.action_space = env.observation_space, env.action_space
            self.n_envs = env.num_envs
            self.rollout_buffer = self.rollout_buffer_class(
                self.n_steps,
                self.observation_space,
                self.action_space,
                device=self.device,
                gamma=self.gamma,
                gae_lambda=self.gae_lambda,
                n_envs=self.n_envs,
                **self.rollout_buffer_kwargs,
            )
            self._attach_noise_source()
        super().set_env(env, force_reset)

    def collect_rollouts(self, env: Any, callback: Any, rollout_buffer: Any, n_rollout_steps: int) -> bool:
        """SB3's ``collect_rollouts``; with per-agent values (:class:`AgentRolloutBuffer`) it keeps every agent's
        reward, value and log-probability, bootstraps each agent at a time limit, and computes per-agent GAE."""
        if not isinstance(rollout_buffer, AgentRolloutBuffer):
            return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)
        assert self._last_obs is not None, "No previous observation was provided"
        policy = self.policy
        policy.set_training_mode(False)
        rollout_buffer.reset()
        callback.on_rollout_start()
        n_steps = 0
        while n_steps < n_rollout_steps:
            with th.no_grad():
                actions, values, log_probs = policy.act(obs_as_tensor(self._last_obs, self.device))
            actions_np = actions.cpu().numpy()
            new_obs, rewards, dones, infos = env.step(actions_np)
            self.num_timesteps += env.num_envs
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            n_steps += 1
            agent_rewards = per_agent_rewards(rewards, infos, values.shape[-1], reward_scale(env))
            # Bootstrap the time-limit truncations (as SB3 does), one batched value call for all of them.
            cut = [
                i
                for i in np.flatnonzero(dones)
                if infos[i].get("terminal_observation") is not None and infos[i].get("TimeLimit.truncated", False)
            ]
            if cut:
                terminal = {key: np.stack([infos[i]["terminal_observation"][key] for i in cut]) for key in new_obs}
                with th.no_grad():
                    terminal_values = policy.predict_agent_values(obs_as_tensor(terminal, self.device)).cpu().numpy()
                agent_rewards[cut] += self.gamma * terminal_values
            rollout_buffer.add_agents(self._last_obs, actions_np, agent_rewards, self._last_episode_starts, values, log_probs)
            self._last_obs = new_obs
            self._last_episode_starts = dones
        with th.no_grad():
            last_values = policy.predict_agent_values(obs_as_tensor(new_obs, self.device))
        rollout_buffer.compute_agent_returns(last_values, dones)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    def _anneal_tau(self) -> float:
        """Set the CDN's Gumbel temperature for this update (linear from the initial tau to ``tau_final``)."""
        if self.policy.comm_mode != "cdn":
            return float("nan")
        cdn = self.policy.features_extractor.cdn
        if self.tau_final is None:
            return cdn.tau
        if self._tau_initial is None:
            self._tau_initial = float(self.policy_kwargs.get("tau", 1.0))
        progress = 1.0 - self._current_progress_remaining
        cdn.tau = self._tau_initial + (self.tau_final - self._tau_initial) * progress
        return cdn.tau

    @classmethod
    def load(  # type: ignore[override]
        cls,
        path: str | pathlib.Path | io.BufferedIOBase,
        env: Any = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        trusted: bool = False,
        **kwargs: Any,
    ) -> MACDPPO:
        """SB3's ``load`` without running code from the file, and at any team size.

        By default nothing in the zip is unpickled (:mod:`sb3_macd.serialization`): the weights load with
        ``weights_only=True``, the spaces are rebuilt from the recorded scenario (or ``env``), schedules are
        constants (``train.py --resume`` sets them again from the run's config). ``trusted=True`` is SB3's own
        loading, which unpickles the file's objects: only for files you trust.

        With ``env`` of another team size N the model is set to the env's spaces. The policy's weights do not
        depend on N, only on the per-agent observation width D; a model whose D differs from the env's raises a
        ``ValueError`` that says so.
        """

        data = read_data(path)
        objects: dict[str, Any] = {} if trusted else safe_custom_objects(path, env, data)
        objects.update(custom_objects or {})
        policy_kwargs = data.get("policy_kwargs") if isinstance(data.get("policy_kwargs"), dict) else {}
        module = data.get("policy_class", {}).get("__module__") if isinstance(data.get("policy_class"), dict) else None
        if module == "sb3_macd.policies" and policy_kwargs.get("comm", "cdn") == "cdn" and "edge_fn" not in policy_kwargs:
            # Saved before the monotone filter existed: the unconstrained f, no KL normalisation.
            objects["policy_kwargs"] = {**policy_kwargs, "edge_fn": "mlp", "kl_norm": False}
        if env is not None:
            trained_on = (
                (data.get("scenario_config") or {}).get("env") if isinstance(data.get("scenario_config"), dict) else None
            )
            given = getattr(getattr(env, "unwrapped", env), "scenario", None)
            if trained_on is not None and given is not None and getattr(given, "name", trained_on) != trained_on:
                raise ValueError(f"{path} was trained on {trained_on}, but the env is {given.name}")
            saved = objects.get("observation_space")
            if saved is None:
                saved_data, _, _ = load_from_zip_file(path, device="cpu", load_data=True, custom_objects=objects)
                saved = (saved_data or {}).get("observation_space")
            if saved is not None and saved != env.observation_space:
                check_same_observation_width(saved, env.observation_space)
            objects["observation_space"], objects["action_space"] = env.observation_space, env.action_space
        if isinstance(path, io.BufferedIOBase):
            path.seek(0)
        return super().load(path, env=env, device=device, custom_objects=objects, **kwargs)


def _current_design(policy: Any, env: Any, policy_kwargs: dict[str, Any]) -> dict[str, Any]:
    """A new MACDPolicy's kwargs with the current design recorded explicitly (MACDPolicy's own defaults are the
    first design's), so that ``load`` can tell these models from older ones: the monotone f on the normalised KL,
    a value per agent, and the env's observation layout."""
    if not _is_macd_policy(policy):
        return policy_kwargs
    if policy_kwargs.get("comm", "cdn") == "cdn":
        policy_kwargs.setdefault("edge_fn", "monotone")
        policy_kwargs.setdefault("kl_norm", True)
    policy_kwargs.setdefault("critic", "agent")
    if "obs_layout" not in policy_kwargs:
        policy_kwargs["obs_layout"] = env_obs_layout(env)
    return policy_kwargs


def _check_budget(
    target_kept_fraction: float | None,
    target_messages: float | None,
    lagrange_kp: float,
    store_edge_noise: bool,
    store_cognition_noise: bool,
) -> None:
    """The communication budget's settings and the stored noises, refused with a one-line ``ValueError``."""
    if target_kept_fraction is not None and not 0.0 <= target_kept_fraction <= 1.0:
        raise ValueError(f"target_kept_fraction must be in [0, 1] or None, got {target_kept_fraction}")
    if target_messages is not None and not target_messages > 0:
        raise ValueError(f"target_messages must be > 0 or None, got {target_messages}")
    if target_messages is not None and target_kept_fraction is not None:
        raise ValueError("target_messages and target_kept_fraction are two budgets: set target_kept_fraction=None")
    if not lagrange_kp >= 0:
        raise ValueError(f"lagrange_kp must be >= 0, got {lagrange_kp}")
    if store_cognition_noise and not store_edge_noise:
        raise ValueError("store_cognition_noise=True needs store_edge_noise=True (the buffer keeps both or the edges)")


def _check_settings(
    ratio_mode: str | None,
    cd_coef: float,
    cd_kl_weight: float,
    comm_coef: float,
    lagrange_lr: float,
    tau_final: float | None,
    agent_objective: str,
) -> None:
    """MACDPPO's own settings, each refused with a one-line ``ValueError`` before anything is built."""
    if ratio_mode is not None and ratio_mode not in RATIO_MODES:
        raise ValueError(f"ratio_mode must be one of {RATIO_MODES} or None, got {ratio_mode!r}")
    for name, value in (("cd_coef", cd_coef), ("cd_kl_weight", cd_kl_weight), ("comm_coef", comm_coef),
                        ("lagrange_lr", lagrange_lr)):  # fmt: skip
        if not value >= 0:
            raise ValueError(f"{name} must be >= 0, got {value}")
    if tau_final is not None and not tau_final > 0:
        raise ValueError(f"tau_final must be > 0 or None, got {tau_final}")
    if agent_objective not in ("mean", "sum"):
        raise ValueError(f"agent_objective must be 'mean' or 'sum', got {agent_objective!r}")


def _is_macd_policy(policy: Any) -> bool:
    return policy == "MACDPolicy" or (isinstance(policy, type) and issubclass(policy, MACDPolicy))
