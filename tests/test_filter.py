"""The cognition-difference filter: monotone f, communication cost, Lagrange target, tau annealing, message counts."""

import csv
import pathlib

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.logger import configure

from sb3_macd import MACDPPO, make_vec_env
from sb3_macd.communication import CommBudget, expected_messages
from sb3_macd.evaluation import _act, results_table, run_episodes
from sb3_macd.nn.cdn import CognitionDifferenceNetwork, MonotoneEdgeGate

#: the N=6 MACD-RL model shipped before the filter existed: its f kept every edge
PRE_FILTER_MODEL = (
    pathlib.Path(__file__).resolve().parent.parent / "studies" / "records" / "filter" / "start" / "navigation_n6_macd.zip"
)
TINY = dict(policy_kwargs=dict(hidden_dim=16, cognition_dim=4, n_heads=2, n_hops=1))


def nav(n_envs=8, n_agents=5, seed=0):
    return make_vec_env("navigation", n_envs, seed=seed, n_agents=n_agents)


@pytest.mark.parametrize("seed", range(5))
def test_monotone_f_never_raises_the_keep_probability_with_a_larger_kl(seed):
    th.manual_seed(seed)
    gate = MonotoneEdgeGate(threshold=float(th.randn(())), slope=float(th.rand(()) * 10 + 1e-3))
    with th.no_grad():
        gate.raw_slope.add_(th.randn(()))
    x = th.linspace(0.0, 50.0, 2001)
    assert th.all(gate(x).diff() <= 0)
    # Through the whole CDN input: f(x(KL)) with the running KL normalisation is non-increasing in KL too.
    cdn = CognitionDifferenceNetwork(obs_dim=4, kl_norm=True)
    cdn.kl_scale.fill_(float(th.rand(()) * 3 + 0.1))
    kl = th.linspace(0.0, 1000.0, 4001).reshape(1, 1, -1)
    margin = cdn.edge_fn(cdn.eval().edge_input(kl, th.ones(1, 1, 1)))
    assert th.all(margin.diff() <= 0)


@pytest.mark.parametrize("detach_kl", [False, True])
def test_detach_kl_keeps_the_edges_gradient_off_the_cognitions(detach_kl):
    th.manual_seed(0)
    cdn = CognitionDifferenceNetwork(obs_dim=6, hidden_dim=8, cognition_dim=3, detach_kl=detach_kl)
    out = cdn(th.randn(2, 4, 6), th.ones(2, 4, 4))
    out.edges.sum().backward()  # what PPO's loss sees of the filter: the straight-through edges
    encoder_grad = sum(p.grad.abs().sum() for p in cdn.posterior.parameters() if p.grad is not None)
    assert (encoder_grad == 0) == detach_kl
    assert cdn.edge_fn.threshold.grad is not None and cdn.edge_fn.threshold.grad != 0  # f still learns


def test_kl_scale_follows_the_in_range_kl_in_training_only():
    cdn = CognitionDifferenceNetwork(obs_dim=4, kl_norm=True, kl_norm_momentum=1.0)
    kl = th.full((2, 3, 3), 4.0)
    comm = th.ones(2, 3, 3)
    cdn.eval().edge_input(kl, comm)
    assert cdn.kl_scale.item() == 1.0
    cdn.train().edge_input(kl, comm)
    assert cdn.kl_scale.item() == pytest.approx(np.log1p(4.0))


def _kept_probability(model, obs):
    with th.no_grad():
        obs_tensor, _ = model.policy.obs_to_tensor(obs)
        network = model.policy.features_extractor.cdn.eval()
        cdn = network(obs_tensor["obs"], obs_tensor["comm"], deterministic=True)
        candidates = obs_tensor["comm"] * (1 - th.eye(obs_tensor["comm"].shape[-1]))
        return float((network.keep_probability(cdn) * candidates).sum() / candidates.sum())


def test_a_communication_cost_lowers_the_kept_fraction():
    obs = make_vec_env("navigation", 64, seed=123, n_agents=5).reset()
    kept = {}
    for comm_coef in (0.0, 5.0):
        model = MACDPPO(
            "MACDPolicy",
            nav(),
            n_steps=32,
            batch_size=128,
            n_epochs=4,
            learning_rate=1e-2,
            comm_coef=comm_coef,
            target_kept_fraction=None,  # the cost alone: the default budget would hold both runs near 0.4
            seed=0,
            **TINY,
        )
        model.learn(2048)
        kept[comm_coef] = _kept_probability(model, obs)
    assert kept[5.0] < kept[0.0] - 0.05, kept


def test_lagrange_multiplier_rises_above_the_target_and_is_saved(tmp_path):
    model = MACDPPO(
        "MACDPolicy", nav(4), n_steps=16, batch_size=64, n_epochs=1, target_kept_fraction=0.0, lagrange_lr=0.5, seed=0, **TINY
    )
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(128)
    assert model.lagrange_multiplier > 0
    with open(tmp_path / "progress.csv") as f:
        header = next(csv.reader(f))
    for key in (
        "comm/expected_kept_fraction",
        "comm/kl_in_range_mean",
        "comm/kl_in_range_median",
        "comm/kl_scale",
        "comm/lagrange_multiplier",
        "comm/tau",
    ):
        assert key in header, key
    model.save(tmp_path / "m.zip")
    loaded = MACDPPO.load(tmp_path / "m.zip")
    assert loaded.lagrange_multiplier == pytest.approx(model.lagrange_multiplier)
    assert loaded.lagrange_integral == pytest.approx(model.lagrange_integral)  # kp 0: the multiplier itself
    assert model.lagrange_integral == pytest.approx(model.lagrange_multiplier)


def test_the_pi_multiplier_falls_as_soon_as_the_budget_is_undershot():
    # kept 0.9, 0.9, 0.9 then 0.3 against a target of 0.5, lagrange_lr 0.5: the plain multiplier (kp 0) is the
    # integral, 0.2 a step up to 0.6, then 0.5 while kept is already below target; with kp 2 it falls to 0.1 at once.
    trace = {}
    for kp in (0.0, 2.0):
        budget = CommBudget(target_kept_fraction=0.5, lagrange_lr=0.5, lagrange_kp=kp)
        trace[kp] = [budget.update(kept, 0.0) for kept in (0.9, 0.9, 0.9, 0.3)]
    assert trace[0.0] == pytest.approx([0.2, 0.4, 0.6, 0.5])
    assert trace[2.0] == pytest.approx([1.0, 1.2, 1.4, 0.1])
    assert CommBudget(target_kept_fraction=0.5, multiplier=0.3).update(0.7, 0.0) == pytest.approx(0.4)  # old models
    with pytest.raises(ValueError, match="lagrange_kp"):
        MACDPPO("MACDPolicy", nav(2), lagrange_kp=-1.0, **TINY)


def _expected_messages(model, obs):
    with th.no_grad():
        obs_tensor, _ = model.policy.obs_to_tensor(obs)
        network = model.policy.features_extractor.cdn.eval()
        cdn = network(obs_tensor["obs"], obs_tensor["comm"], deterministic=True)
        return float(expected_messages(network.keep_probability(cdn), obs_tensor["comm"]))


def test_a_message_budget_presses_only_above_it(tmp_path):
    """target_messages: above the budget the multiplier rises and the expected messages fall; a budget above
    every agent's candidates never presses (the multiplier stays 0)."""
    obs = make_vec_env("navigation", 64, seed=123, n_agents=5).reset()
    messages, multiplier = {}, {}
    for budget in (None, 0.2, 10.0):
        model = MACDPPO(
            "MACDPolicy", nav(), n_steps=32, batch_size=128, n_epochs=4, learning_rate=1e-2, seed=0,
            target_kept_fraction=None, target_messages=budget, lagrange_lr=2.0, **TINY,
        )  # fmt: skip
        model.set_logger(configure(str(tmp_path / str(budget)), ["csv"]))
        model.learn(2048)
        messages[budget], multiplier[budget] = _expected_messages(model, obs), model.lagrange_multiplier
    assert messages[0.2] < messages[None] - 0.2, messages
    assert multiplier[0.2] > 0 and multiplier[10.0] == 0.0 and multiplier[None] == 0.0, multiplier
    with open(tmp_path / "0.2" / "progress.csv") as f:
        assert "comm/expected_messages" in next(csv.reader(f))


def test_a_lower_kl_weight_keeps_the_cognitions_further_from_the_prior():
    obs = make_vec_env("navigation", 64, seed=123, n_agents=5).reset()
    prior_kl = {}
    for weight in (1.0, 0.01):
        model = MACDPPO("MACDPolicy", nav(), n_steps=32, batch_size=128, n_epochs=4, learning_rate=3e-3, seed=0,
                        cd_coef=1.0, cd_kl_weight=weight, **TINY)  # fmt: skip
        model.learn(1024)
        with th.no_grad():
            obs_tensor, _ = model.policy.obs_to_tensor(obs)
            prior_kl[weight] = float(model.policy.features_extractor.cdn(obs_tensor["obs"], obs_tensor["comm"]).prior_kl)
    assert prior_kl[0.01] > 2 * prior_kl[1.0], prior_kl


def test_tau_anneals_linearly_to_tau_final():
    model = MACDPPO("MACDPolicy", nav(4), n_steps=16, batch_size=64, n_epochs=1, tau_final=0.25, seed=0, **TINY)
    taus = []
    model.train = (lambda train: lambda: (train(), taus.append(model.policy.features_extractor.cdn.tau)))(model.train)
    model.learn(64 * 4)
    # After rollout k of 4 the progress is k / 4: tau = 1 + (0.25 - 1) * k / 4, a straight line through both ends.
    np.testing.assert_allclose(taus, [1.0 - 0.75 * k / 4 for k in (1, 2, 3, 4)])


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(comm_coef=-1),
        dict(target_kept_fraction=1.5),
        dict(tau_final=0),
        dict(lagrange_lr=-0.1),
        dict(target_messages=0),
        dict(cd_kl_weight=-0.5),
        dict(target_messages=2.0, target_kept_fraction=0.4),
    ],
)
def test_bad_filter_knobs_are_refused(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        MACDPPO("MACDPolicy", nav(2), **kwargs, **TINY)


def test_models_saved_before_the_monotone_f_still_load(tmp_path):
    model = MACDPPO(
        "MACDPolicy", nav(2), seed=0, policy_kwargs=dict(hidden_dim=16, cognition_dim=4, edge_fn="mlp", kl_norm=False)
    )
    for key in ("edge_fn", "kl_norm"):  # what a zip of the first shipped models records
        model.policy_kwargs.pop(key)
    model.save(tmp_path / "old.zip")
    loaded = MACDPPO.load(tmp_path / "old.zip", env=nav(2))
    assert loaded.policy.features_extractor.cdn.edge_fn.__class__.__name__ == "MLPEdgeMap"
    for a, b in zip(model.policy.parameters(), loaded.policy.parameters()):
        assert th.equal(a, b)


def _fixed_observation(n=5):
    rng = np.random.default_rng(0)
    comm = (rng.random((3, n, n)) < 0.5).astype(np.float32)
    comm = np.maximum(comm, comm.transpose(0, 2, 1))
    comm[:, np.arange(n), np.arange(n)] = 0
    obs = rng.normal(size=(3, n, nav(1, n).observation_space["obs"].shape[1])).astype(np.float32)
    return {"obs": obs, "comm": comm}


def _edges_by_hand(model, obs, b):
    """Env ``b``'s kept edges from the posteriors alone, pair by pair: KL(q_i || q_j) of two diagonal Gaussians,
    x = log(1 + KL) / scale, keep when f(x) = slope * (threshold - x) > 0 and j is in range of i."""
    cdn = model.policy.features_extractor.cdn
    with th.no_grad():
        hidden = cdn.encoder(th.as_tensor(obs["obs"][b : b + 1]))
        mu, logvar = cdn.posterior(hidden).chunk(2, dim=-1)
    mu, var = mu[0].double().numpy(), np.exp(logvar.clamp(*cdn.logvar_range)[0].double().numpy())
    gate, n = cdn.edge_fn, mu.shape[0]
    kept = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            kl = 0.5 * np.sum(np.log(var[j] / var[i]) + (var[i] + (mu[i] - mu[j]) ** 2) / var[j] - 1.0)
            x = np.log1p(max(kl, 0.0)) / float(cdn.kl_scale)
            keep = gate.slope.item() * (gate.threshold.item() - x) > 0
            kept[i, j] = float(keep and i != j and obs["comm"][b, i, j] > 0)
    return kept


@pytest.mark.parametrize("comm", ["range", "full", "none", "cdn"])
def test_message_counts_equal_a_hand_count(comm):
    obs = _fixed_observation()
    model = MACDPPO("MACDPolicy", nav(1), seed=0, policy_kwargs=dict(comm=comm, hidden_dim=16, cognition_dim=4))
    if comm == "cdn":  # a threshold inside the spread of the cognition differences: some edges kept, some dropped
        with th.no_grad():
            x = model.policy.communication(obs).cdn.edge_x
        x = x[obs["comm"] > 0].sort().values
        middle = len(x) // 2  # halfway between two differences: no edge sits on the threshold
        model.policy.features_extractor.cdn.edge_fn.threshold.data.fill_(float(x[middle - 1] + x[middle]) / 2)
    _, kept, candidates = _act(model, obs, deterministic=True)
    n = obs["comm"].shape[1]
    by_hand_candidates = [sum(obs["comm"][b, i, j] for i in range(n) for j in range(n) if i != j) for b in range(3)]
    if comm == "cdn":
        by_hand = [int(_edges_by_hand(model, obs, b).sum()) for b in range(3)]
    else:
        by_hand = {"range": by_hand_candidates, "full": [n * (n - 1)] * 3, "none": [0] * 3}[comm]
    np.testing.assert_array_equal(candidates, by_hand_candidates)
    np.testing.assert_array_equal(kept, by_hand)
    if comm == "cdn":
        assert 0 < sum(kept) < sum(candidates), (kept, candidates)


def test_evaluation_tables_carry_the_message_columns():
    model = MACDPPO("MACDPolicy", nav(1), seed=0, policy_kwargs=dict(comm="range", hidden_dim=16, cognition_dim=4))
    result = run_episodes(model, "navigation", {"n_agents": 5}, episodes=4)
    summary = result.summary()
    assert summary["messages_mean"] == pytest.approx(summary["candidates_mean"])  # TRANSFER keeps every candidate
    assert summary["kept_fraction"] == pytest.approx(1.0)
    for fmt in ("markdown", "csv", "json"):
        table = results_table([result], fmt=fmt)
        assert "messages" in table and "candidates" in table and "kept fraction" in table


def _approx_kl_per_update(model: MACDPPO) -> list[float]:
    """``train/approx_kl`` of each of the updates of three rollouts of 4 envs x 32 steps."""
    logs = []
    model.train = (lambda train: lambda: (train(), logs.append(model.logger.name_to_value["train/approx_kl"])))(model.train)
    model.learn(4 * 32 * 3)
    return logs


def _approx_kls(store_noise: bool) -> list[float]:
    from sb3_macd.training import warm_start

    # The trained policy is a first-design model: its observation slots, flat encoder and team value.
    env = make_vec_env("navigation", 4, seed=0, n_agents=15, k_agents=4, k_landmarks=4)
    model = MACDPPO(
        "MACDPolicy",
        env,
        n_steps=32,
        batch_size=128,
        n_epochs=1,
        seed=0,
        learning_rate=0.0,
        store_edge_noise=store_noise,
        policy_kwargs=dict(critic="team", obs_layout=None),
    )
    warm_start(model, MACDPPO.load(PRE_FILTER_MODEL, env=env))  # a trained policy, a fresh f
    return _approx_kl_per_update(model)


def test_the_update_sees_the_edges_the_rollout_sampled():
    # With learning rate 0 the policy does not change, so PPO's ratio must stay 1: only if the update reuses
    # the rollout's edge noise. Resampled edges make the ratio noise (approx_kl of several nats at N=15).
    stored, resampled = _approx_kls(True), _approx_kls(False)
    assert max(stored) < 0.1, stored
    assert min(resampled) > 1.0, resampled


def test_the_evaluation_rule_for_edges_is_argmax_or_sampled_and_is_restored():
    model = MACDPPO("MACDPolicy", nav(1, 6), seed=0, policy_kwargs=dict(hidden_dim=16, cognition_dim=4))
    cdn = model.policy.features_extractor.cdn
    cdn.edge_fn.threshold.data.fill_(0.0)  # x = log(1 + KL) >= 0: the argmax keeps no edge, a sample keeps some
    kept = {
        rule: run_episodes(model, "navigation", {"n_agents": 6}, episodes=4, edges=rule).summary()["kept_fraction"]
        for rule in ("argmax", "sample")
    }
    assert kept["argmax"] == 0.0 and kept["sample"] > 0.1, kept
    assert cdn.deterministic_edges == "argmax"
    with pytest.raises(ValueError, match="edges must be one of"):
        run_episodes(model, "navigation", {"n_agents": 6}, episodes=1, edges="all")


def test_a_warm_start_across_critic_kinds_keeps_the_actor_and_starts_the_critic_fresh():
    from sb3_macd.training import warm_start

    env = make_vec_env("navigation", 2, seed=0, n_agents=4, k_agents=4, k_landmarks=4)
    tiny = dict(hidden_dim=16, cognition_dim=4, n_heads=2, n_hops=1, obs_layout=None)
    team = MACDPPO("MACDPolicy", env, n_steps=16, batch_size=32, seed=0, policy_kwargs=dict(critic="team", **tiny))
    agent = MACDPPO("MACDPolicy", env, n_steps=16, batch_size=32, seed=1, policy_kwargs=dict(critic="agent", **tiny))
    before = {k: v.clone() for k, v in agent.policy.state_dict().items()}
    fresh = warm_start(agent, team)
    after, source = agent.policy.state_dict(), team.policy.state_dict()
    assert fresh and all(name.startswith(("mlp_extractor.critic.", "value_net.", "value_norm.")) for name in fresh)
    for name, value in after.items():
        if name.startswith(("mlp_extractor.critic.", "value_net.", "value_norm.")):
            assert th.equal(value, before[name]), name  # left at its own initialisation
        else:
            assert th.equal(value, source[name]), name  # the actor and the encoders come from the source
    wider = MACDPPO(
        "MACDPolicy", env, n_steps=16, batch_size=32, policy_kwargs=dict(critic="agent", **{**tiny, "hidden_dim": 32})
    )
    with pytest.raises(ValueError, match="shapes differ"):
        warm_start(wider, team)  # another network: one line, not torch's size-mismatch traceback


def _approx_kls_at_rest(store_cognition_noise: bool) -> list[float]:
    """approx_kl of each update with learning rate 0 (the current design: entity sets, a value per agent)."""
    model = MACDPPO("MACDPolicy", nav(4, 6), n_steps=32, batch_size=64, n_epochs=2, seed=0, learning_rate=0.0,
                    store_cognition_noise=store_cognition_noise,
                    policy_kwargs=dict(hidden_dim=16, cognition_dim=4, kl_norm=False, ortho_init=False))  # fmt: skip
    return _approx_kl_per_update(model)


def test_the_update_sees_the_cognitions_the_rollout_sampled():
    # The SCN reads the sampled cognitions mu + sigma * eps: with the rollout's eps replayed, PPO's ratio is 1 at
    # unchanged weights (kl_norm off: its running mean moves in training passes); with a fresh eps it is not
    # (ortho_init off: SB3 scales the action head by 0.01, which would leave the logits all but flat).
    replayed, fresh = _approx_kls_at_rest(True), _approx_kls_at_rest(False)
    assert max(replayed) < 1e-6, replayed
    assert min(fresh) > 1e-3, fresh


def test_store_cognition_noise_needs_the_edges_noise():
    with pytest.raises(ValueError, match="store_edge_noise"):
        MACDPPO("MACDPolicy", nav(1, 3), store_cognition_noise=True, store_edge_noise=False)
