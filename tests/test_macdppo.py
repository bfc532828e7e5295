"""MACDPolicy and MACDPPO inside SB3: learning, saving, loading, cross-N, SB3 tools."""

import csv

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from sb3_macd import MACDPPO, MACDPolicy, make_vec_env
from sb3_macd.policies import COMM_MODES

SMALL = dict(n_steps=16, batch_size=64, n_epochs=2, policy_kwargs=dict(hidden_dim=16, cognition_dim=4, n_heads=2, n_hops=1))


def small_model(env, seed=0, **kwargs):
    params = {**SMALL, **kwargs}
    params["policy_kwargs"] = {**SMALL["policy_kwargs"], **kwargs.get("policy_kwargs", {})}
    return MACDPPO("MACDPolicy", env, seed=seed, **params)


def nav(n_envs=4, n_agents=4, seed=0, **kwargs):
    return make_vec_env("navigation", n_envs, seed=seed, n_agents=n_agents, **kwargs)


@pytest.mark.parametrize("comm", COMM_MODES)
@pytest.mark.parametrize("critic, ratio_mode", [("agent", "agent"), ("team", "agent"), ("team", "joint")])
def test_every_method_and_learner_runs(comm, critic, ratio_mode):
    model = small_model(nav(), ratio_mode=ratio_mode, policy_kwargs=dict(comm=comm, critic=critic))
    model.learn(128)
    assert model.num_timesteps == 128  # 4 envs x 32 steps: one rollout, then one update
    assert model._n_updates > 0 and model.policy.comm_mode == comm


@pytest.mark.parametrize("comm", ["cdn", "range"])
def test_target_kl_stops_the_update_as_in_sb3(comm):
    # SB3's early stop: once a minibatch's approx_kl passes 1.5 x target_kl, no further minibatch or epoch runs
    # (the guard that holds MACD-RL's VAE-driven steps, benchmarks/RESULTS.md "update_drift").
    epochs = {}
    for target_kl in (None, 1e-9):
        model = small_model(nav(), n_epochs=5, target_kl=target_kl, policy_kwargs=dict(comm=comm))
        model.learn(64)  # one rollout (4 envs x 16 steps), one update of one minibatch per epoch
        epochs[target_kl] = model._n_updates
    # at rest approx_kl may be exactly 0 (TRANSFER), so the first step is taken; the second minibatch stops it
    assert epochs[None] == 5 and 1 <= epochs[1e-9] <= 2


@pytest.mark.parametrize("separate", [False, True])
def test_separate_gate_clip_clips_the_network_as_if_the_gate_were_not_there(separate):
    # f's threshold sums the straight-through gradient of every edge: a global clip would scale the rest by it.
    model = small_model(nav(), max_grad_norm=0.5, separate_gate_clip=separate)
    policy = model.policy
    gate = list(policy.features_extractor.cdn.edge_fn.parameters())
    for p in policy.parameters():
        p.grad = th.full_like(p, 1e-4)
    for p in gate:
        p.grad = th.full_like(p, 300.0)
    rest = [p for p in policy.parameters() if all(p is not g for g in gate)]
    rest_norm = th.linalg.vector_norm(th.cat([p.grad.flatten() for p in rest])).item()
    assert rest_norm < 0.5  # the network alone needs no clipping
    total, gate_norm = model._clip_gradients()
    assert gate_norm == pytest.approx(300.0 * np.sqrt(2), rel=1e-5)
    assert total == pytest.approx(np.hypot(rest_norm, gate_norm), rel=1e-5)
    after = th.linalg.vector_norm(th.cat([p.grad.flatten() for p in rest])).item()
    gate_after = th.linalg.vector_norm(th.cat([p.grad.flatten() for p in gate])).item()
    if separate:
        assert after == pytest.approx(rest_norm, rel=1e-6) and gate_after == pytest.approx(0.5, rel=1e-4)
    else:  # SB3's one clip: everything scaled by 0.5 / total
        assert after == pytest.approx(rest_norm * 0.5 / total, rel=1e-4)


def test_separate_gate_clip_leaves_methods_without_a_filter_unchanged():
    weights = []
    for separate in (False, True):
        model = small_model(nav(), separate_gate_clip=separate, policy_kwargs=dict(comm="range"))
        model.learn(64)
        weights.append(th.nn.utils.parameters_to_vector(model.policy.parameters()).detach())
    assert th.equal(weights[0], weights[1])


@pytest.mark.parametrize("comm", ["cdn", "range"])
def test_macdppo_learns_a_tiny_navigation(comm):
    """Learning, measured: two agents, two landmarks, 20 steps; over 15k steps of training the return of the
    policy's own episodes must rise well above its first rollout's (about -20 for both, about -13 to -15 at the
    end). The training episodes are many and sampled, so the measure does not hang on argmax ties, which flip with
    the machine's floating point: an untrained policy's deterministic return ranged from -27 to -18 across
    machines and thread counts, and one run's gain of 3.7 over it failed a margin that another machine's met."""

    class FirstRollout(BaseCallback):
        def _on_rollout_end(self) -> None:
            if not hasattr(self, "returns"):
                self.returns = [info["r"] for info in self.model.ep_info_buffer]

        def _on_step(self) -> bool:
            return True

    env = VecMonitor(make_vec_env("navigation", 16, seed=0, n_agents=2, max_steps=20, k_agents=2, k_landmarks=2))
    model = MACDPPO(
        "MACDPolicy",
        env,
        n_steps=32,
        batch_size=256,
        n_epochs=4,
        learning_rate=3e-3,
        seed=0,
        policy_kwargs=dict(comm=comm, hidden_dim=32, cognition_dim=4, n_heads=2, n_hops=1),
    )
    first = FirstRollout()
    model.learn(15_000, callback=first)
    before, after = np.mean(first.returns), np.mean([info["r"] for info in model.ep_info_buffer])
    assert len(first.returns) >= 16 and len(model.ep_info_buffer) == 100
    assert after > before + 3.0, (before, after)


def test_training_logs_the_cdn_and_communication_keys(tmp_path):
    model = small_model(nav())
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(128)
    with open(tmp_path / "progress.csv") as f:
        header = next(csv.reader(f))
    for key in (
        "train/cd_loss",
        "train/cd_recon",
        "train/cd_kl",
        "comm/kept_edge_fraction",
        "comm/mean_degree",
        "train/policy_gradient_loss",
        "train/value_loss",
        "train/entropy_loss",
        "train/approx_kl",
        "train/clip_fraction",
        "train/explained_variance",
    ):
        assert key in header, key


def test_permuting_agents_permutes_actions_and_keeps_the_value():
    env = nav(n_envs=8, n_agents=5)
    model = small_model(env, policy_kwargs=dict(n_hops=2))
    obs = env.reset()
    perm = np.array([3, 0, 4, 1, 2])
    permuted = {"obs": obs["obs"][:, perm], "comm": obs["comm"][:, perm][:, :, perm]}
    actions, _ = model.predict(obs, deterministic=True)
    permuted_actions, _ = model.predict(permuted, deterministic=True)
    np.testing.assert_array_equal(permuted_actions, actions[:, perm])
    with th.no_grad():
        v = model.policy.predict_values(model.policy.obs_to_tensor(obs)[0], deterministic=True)
        pv = model.policy.predict_values(model.policy.obs_to_tensor(permuted)[0], deterministic=True)
    th.testing.assert_close(v, pv, atol=1e-5, rtol=1e-5)


def test_same_seed_same_weights_after_a_short_learn():
    a = small_model(nav(), seed=3)
    a.learn(128)
    b = small_model(nav(), seed=3)  # seeding is global in SB3: build after the first has learned
    b.learn(128)
    for (name, pa), (_, pb) in zip(a.policy.state_dict().items(), b.policy.state_dict().items()):
        assert th.equal(pa, pb), name


def test_save_load_gives_identical_deterministic_predictions_in_macdppo_and_plain_ppo(tmp_path):
    env = nav()
    model = small_model(env)
    model.learn(64)
    model.save(tmp_path / "m.zip")
    obs = env.reset()
    expected, _ = model.predict(obs, deterministic=True)
    for loader in (MACDPPO, PPO):
        loaded = loader.load(tmp_path / "m.zip")
        np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], expected)
    single = {"obs": obs["obs"][0], "comm": obs["comm"][0]}
    action, _ = MACDPPO.load(tmp_path / "m.zip").predict(single, deterministic=True)
    np.testing.assert_array_equal(action, expected[0])


def test_model_trained_at_one_team_size_loads_and_acts_at_another(tmp_path):
    model = small_model(nav(n_agents=3))
    model.learn(64)
    model.save(tmp_path / "m.zip")
    big = nav(n_envs=2, n_agents=9)
    loaded = MACDPPO.load(tmp_path / "m.zip", env=big)
    actions, _ = loaded.predict(big.reset(), deterministic=True)
    assert actions.shape == (2, 9)
    loaded.learn(64)  # and keeps training there
    with pytest.raises(ValueError, match="width"):
        MACDPPO.load(tmp_path / "m.zip", env=make_vec_env("predator_prey", 2))


def test_set_env_to_another_team_size():
    model = small_model(nav(n_agents=3))
    model.learn(64)
    model.set_env(nav(n_envs=2, n_agents=6))
    model.learn(64, reset_num_timesteps=False)
    assert model.rollout_buffer.n_envs == 2 and model.rollout_buffer.obs_shape["obs"][0] == 6
    assert model.num_timesteps >= 128


@pytest.mark.parametrize("name, kwargs", [("navigation", dict(n_agents=4)), ("predator_prey", dict(n_predators=3, n_preys=1))])
def test_short_learn_decreases_the_vae_loss(name, kwargs):
    env = make_vec_env(name, 8, seed=0, **kwargs)
    model = MACDPPO(
        "MACDPolicy",
        env,
        n_steps=32,
        batch_size=256,
        n_epochs=4,
        seed=0,
        cd_coef=1.0,
        learning_rate=1e-3,
        policy_kwargs=dict(hidden_dim=32, cognition_dim=8),
    )
    obs = model.policy.obs_to_tensor(env.reset())[0]

    def vae_loss():
        with th.no_grad():
            th.manual_seed(0)
            out = model.policy.features_extractor.communicate(obs).cdn
            return (out.recon_loss + out.prior_kl).item()

    before = vae_loss()
    model.learn(2048)
    assert vae_loss() < 0.8 * before


def test_sb3_tools_evaluate_policy_callbacks_tensorboard_vecnormalize(tmp_path):
    env = VecNormalize(nav(), norm_obs_keys=["obs"])
    eval_env = VecNormalize(nav(n_envs=2, seed=50), norm_obs_keys=["obs"], training=False)
    model = small_model(env, tensorboard_log=str(tmp_path / "tb"))
    callbacks = [
        EvalCallback(eval_env, n_eval_episodes=2, eval_freq=32, best_model_save_path=str(tmp_path / "best"), verbose=0),
        CheckpointCallback(save_freq=32, save_path=str(tmp_path / "ckpt")),
    ]
    model.learn(128, callback=callbacks)
    assert list((tmp_path / "tb").rglob("events.out.tfevents*"))
    assert list((tmp_path / "ckpt").glob("*.zip"))
    assert (tmp_path / "best" / "best_model.zip").exists()
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=2)
    assert np.isfinite(mean)
    assert MACDPolicy is type(model.policy)


def test_policy_rejects_wrong_spaces():
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

    with pytest.raises(ValueError, match="joint observation"):
        MACDPPO("MACDPolicy", sb3_make_vec_env("CartPole-v1", 1))
    with pytest.raises(ValueError, match="ratio_mode"):
        MACDPPO("MACDPolicy", nav(), ratio_mode="per-agent")
    with pytest.raises(ValueError, match="comm mode"):
        MACDPPO("MACDPolicy", nav(), policy_kwargs=dict(comm="gossip"))
