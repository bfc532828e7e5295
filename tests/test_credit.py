"""The current design: every entity in range as a set, and per-agent credit (values, GAE, ratios, ValueNorm)."""

import pathlib

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback

from sb3_macd import MACDPPO, make_vec_env
from sb3_macd.buffers import AgentRolloutBuffer, per_agent_rewards
from sb3_macd.envs import make_scenario
from sb3_macd.nn.entities import EntitySetEncoder
from sb3_macd.policies import ValueNorm


def test_agents_see_every_landmark_and_agent_in_range_at_n29():
    scenario = make_scenario("navigation", n_envs=8, seed=3, n_agents=29)
    obs = scenario.reset()
    pos = scenario.world.pos
    agents, landmarks = pos[:, :29], pos[:, 29:]
    # Independent count: distances by broadcasting, not the scenario's memoised geometry.
    d_al = np.linalg.norm(agents[:, :, None] - landmarks[:, None], axis=-1)
    d_aa = np.linalg.norm(agents[:, :, None] - agents[:, None], axis=-1)
    in_range_landmarks = (d_al <= 1.0).sum(-1)
    in_range_agents = (d_aa <= 1.0).sum(-1) - 1
    layout = scenario.obs_layout
    own, (_, wa, ka), (_, wl, kl) = layout.own, *layout.kinds
    agent_flags = obs[..., own : own + wa * ka].reshape(8, 29, ka, wa)[..., -1]
    landmark_flags = obs[..., own + wa * ka :].reshape(8, 29, kl, wl)[..., -1]
    np.testing.assert_array_equal(landmark_flags.sum(-1), in_range_landmarks)
    np.testing.assert_array_equal(agent_flags.sum(-1), in_range_agents)
    assert in_range_landmarks.max() > 4, "the first design's 4 slots would have hidden some"


def test_entity_encoder_is_a_set_function_independent_of_the_slot_count():
    th.manual_seed(0)
    small = {"own": 4, "kinds": [["agent", 5, 3], ["landmark", 3, 4]]}
    big = {"own": 4, "kinds": [["agent", 5, 6], ["landmark", 3, 9]]}
    enc_small, enc_big = EntitySetEncoder(small, 16, nearest=0), EntitySetEncoder(big, 16, nearest=0)
    enc_big.load_state_dict(enc_small.state_dict())  # the same weights fit any slot count

    def observation(layout, agents, landmarks, order):
        own = np.array([0.1, -0.2, 0.3, 0.4])
        blocks = [own]
        for entities, (_, width, slots) in zip((agents, landmarks), layout["kinds"]):
            block = np.zeros((slots, width))
            for s, e in enumerate(order(entities)):
                block[s, :-1], block[s, -1] = e, 1.0
            blocks.append(block.ravel())
        return th.tensor(np.concatenate(blocks), dtype=th.float32).view(1, 1, -1)

    rng = np.random.default_rng(0)
    agents, landmarks = rng.normal(size=(2, 4)), rng.normal(size=(3, 2))
    a = enc_small(observation(small, agents, landmarks, lambda e: e))
    b = enc_big(observation(big, agents, landmarks, lambda e: e[::-1]))  # other order, more padding
    th.testing.assert_close(a, b)
    c = enc_small(observation(small, agents[:1], landmarks, lambda e: e))
    assert not th.allclose(a, c), "a seen agent must change the encoding"
    # With the nearest entities also read in detail, order matters, the slot count still does not.
    detail_small, detail_big = EntitySetEncoder(small, 16, nearest=2), EntitySetEncoder(big, 16, nearest=2)
    detail_big.load_state_dict(detail_small.state_dict())
    th.testing.assert_close(
        detail_small(observation(small, agents, landmarks, lambda e: e)),
        detail_big(observation(big, agents, landmarks, lambda e: e)),
    )


def test_entity_encoder_buckets_change_the_cost_not_the_result(monkeypatch):
    import sb3_macd.nn.entities as entities

    scenario = make_scenario("navigation", n_envs=64, seed=0, n_agents=15)
    obs = th.as_tensor(scenario.reset(), dtype=th.float32)  # 960 agents, crowded and sparse ones mixed
    th.manual_seed(0)
    encoder = EntitySetEncoder(scenario.obs_layout.to_json(), 16)
    results = []
    for buckets in (1, 3):
        monkeypatch.setattr(entities, "BUCKETS", buckets)
        monkeypatch.setattr(entities, "BUCKET_ROWS", 64)
        encoder.zero_grad()
        out = encoder(obs)
        out.pow(2).sum().backward()
        results.append((out.detach(), [p.grad.clone() for p in encoder.parameters()]))
    (one, grads_one), (bucketed, grads_bucketed) = results
    th.testing.assert_close(bucketed, one)
    for a, b in zip(grads_bucketed, grads_one):
        th.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)


def test_matched_rewards_average_to_the_shared_team_reward():
    shared = make_scenario("navigation", n_envs=4, seed=1, n_agents=5)
    matched = make_scenario("navigation", n_envs=4, seed=1, n_agents=5, reward="matched")
    shared.reset(), matched.reset()
    actions = np.random.default_rng(0).integers(0, 5, (4, 5))
    r_shared, r_matched = shared.step(actions).rewards, matched.step(actions).rewards
    np.testing.assert_allclose(r_matched.mean(1), r_shared[:, 0])
    assert np.ptp(r_matched, axis=1).max() > 0 and np.ptp(r_shared, axis=1).max() == 0


def test_per_agent_rewards_keep_the_wrappers_team_reward_and_each_agents_deviation():
    infos = [{"agent_reward": np.array([-1.0, -3.0])}, {}]
    out = per_agent_rewards(np.array([-2.0 + 5.0, 7.0]), infos, 2)  # env 0: a bonus of +5 added by a wrapper
    np.testing.assert_allclose(out, [[4.0, 2.0], [7.0, 7.0]])


def test_per_agent_rewards_are_normalised_like_the_team_reward():
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from sb3_macd.buffers import reward_scale

    env = VecNormalize(VecMonitor(make_vec_env("navigation", 4, seed=0, n_agents=3, reward="matched")), norm_obs=False)
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(5):
        team, _, infos = env.step(rng.integers(0, 5, (4, 3)))[1:]
        agents = per_agent_rewards(team, infos, 3, reward_scale(env))
        raw = np.stack([info["agent_reward"] for info in infos])
        scale = 1.0 / np.sqrt(env.ret_rms.var + env.epsilon)
        assert scale != pytest.approx(1.0, abs=0.05), "the normaliser must be scaling for this test to mean anything"
        np.testing.assert_allclose(agents.mean(1), team, rtol=1e-5, atol=1e-6)  # the team's, as SB3 sees it
        np.testing.assert_allclose(
            agents - agents.mean(1, keepdims=True), scale * (raw - raw.mean(1, keepdims=True)), rtol=1e-4, atol=1e-6
        )
    assert reward_scale(make_vec_env("navigation", 2, seed=0, n_agents=3)) == 1.0


def test_time_limit_truncations_bootstrap_each_agent_from_its_terminal_value():
    env = make_vec_env("navigation", 3, seed=0, n_agents=3, max_steps=4, reward="matched")
    # TRANSFER's edges are fixed by range; MACD-RL samples its edges, so its values differ call to call.
    model = MACDPPO("MACDPolicy", env, n_steps=6, batch_size=18, seed=0, policy_kwargs={"hidden_dim": 16, "comm": "range"})
    seen = []  # every step's env rewards and infos, recorded by the callback

    class Record(BaseCallback):
        def _on_step(self) -> bool:
            seen.append((self.locals["rewards"].copy(), self.locals["infos"]))
            return True

    _, callback = model._setup_learn(6, Record())  # SB3's own preparation of a rollout (buffers, first obs)
    model.collect_rollouts(env, callback, model.rollout_buffer, 6)
    buffer, gamma, policy = model.rollout_buffer, model.gamma, model.policy
    truncated = 0
    for step, (rewards, infos) in enumerate(seen):
        expected = per_agent_rewards(rewards, infos, 3)
        for b, info in enumerate(infos):
            if info.get("TimeLimit.truncated"):
                obs = {k: th.as_tensor(v[None]) for k, v in info["terminal_observation"].items()}
                with th.no_grad():
                    expected[b] += gamma * policy.predict_agent_values(obs)[0].numpy()  # one env alone
                truncated += 1
        np.testing.assert_allclose(buffer.agent_rewards[step], expected, rtol=1e-5, atol=1e-6)
    assert truncated == 3, "every env hits the time limit once in 6 steps of 4"


def test_agent_gae_equals_sb3s_gae_run_on_each_agent_alone():
    steps, envs, n = 7, 3, 4
    rng = np.random.default_rng(0)
    obs_space = spaces.Dict({"obs": spaces.Box(-1, 1, (n, 2)), "comm": spaces.Box(0, 1, (n, n))})
    act_space = spaces.MultiDiscrete([5] * n)
    buffer = AgentRolloutBuffer(steps, obs_space, act_space, gamma=0.9, gae_lambda=0.8, n_envs=envs)
    rewards, values = rng.normal(size=(steps, envs, n)), rng.normal(size=(steps, envs, n))
    starts = rng.random((steps, envs)) < 0.3
    for t in range(steps):
        obs = {"obs": np.zeros((envs, n, 2)), "comm": np.zeros((envs, n, n))}
        buffer.add_agents(obs, np.zeros((envs, n)), rewards[t], starts[t], th.tensor(values[t]), th.zeros(envs, n))
    last, dones = rng.normal(size=(envs, n)), rng.random(envs) < 0.5
    buffer.compute_agent_returns(th.tensor(last), dones)
    for i in range(n):  # SB3's own GAE, one agent at a time
        single = RolloutBuffer(steps, spaces.Box(-1, 1, (1,)), spaces.Discrete(5), gamma=0.9, gae_lambda=0.8, n_envs=envs)
        for t in range(steps):
            single.add(
                np.zeros((envs, 1)),
                np.zeros((envs, 1)),
                rewards[t, :, i],
                starts[t],
                th.tensor(values[t, :, i : i + 1]),
                th.zeros(envs),
            )
        single.compute_returns_and_advantage(th.tensor(last[:, i : i + 1]), dones)
        np.testing.assert_allclose(buffer.agent_advantages[..., i], single.advantages, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(buffer.agent_returns[..., i], single.returns, rtol=1e-5, atol=1e-5)


def test_value_norm_tracks_the_targets_and_inverts():
    norm = ValueNorm(beta=0.9)
    x = th.tensor([0.0, 1.0])
    th.testing.assert_close(norm.normalize(x), x)  # before any update: identity
    targets = th.randn(10_000) * 5.0 - 30.0
    for _ in range(3):
        norm.update(targets)
    mean, std = norm.mean_std()
    assert abs(mean.item() + 30.0) < 0.3 and abs(std.item() - 5.0) < 0.2
    th.testing.assert_close(norm.denormalize(norm.normalize(targets)), targets, rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("comm", ["cdn", "range"])
def test_new_models_have_agent_values_and_sb3_sees_the_team_mean(comm, tmp_path):
    from sb3_macd.serialization import model_design

    env = make_vec_env("navigation", 4, seed=0, n_agents=3)
    model = MACDPPO("MACDPolicy", env, n_steps=16, batch_size=32, n_epochs=1, policy_kwargs=dict(comm=comm, hidden_dim=16))
    assert model.policy.critic == "agent" and isinstance(model.rollout_buffer, AgentRolloutBuffer)
    assert model.policy_kwargs["obs_layout"] == env.scenario.obs_layout.to_json()
    model.learn(64)
    assert model.policy.value_norm.debias > 0, "the critic's targets were normalised"
    obs, _ = model.policy.obs_to_tensor(env.reset())
    with th.no_grad():
        team = model.policy.predict_values(obs, deterministic=True)
        agents = model.policy.predict_agent_values(obs, deterministic=True)
    assert team.shape == (4, 1) and agents.shape == (4, 3)
    th.testing.assert_close(team, agents.mean(-1, keepdim=True))
    with pytest.raises(ValueError, match="ratio_mode='agent'"):
        MACDPPO("MACDPolicy", env, ratio_mode="joint")
    model.save(tmp_path / "model.zip")
    assert model_design(tmp_path / "model.zip") == "current"


#: a first-design model kept beside its replaced chain's rows (tools/pick.py --archive)
FIRST_DESIGN = pathlib.Path(__file__).resolve().parents[1] / "benchmarks/paper/table1/first_design/navigation_n15_macd.zip"


def test_first_design_models_still_load_and_run_with_their_slots():
    from sb3_macd.serialization import model_design
    from sb3_macd.training import load_scenario_config

    model = MACDPPO.load(FIRST_DESIGN)
    assert model.policy.critic == "team" and model.observation_space["obs"].shape == (15, 36)
    assert load_scenario_config(FIRST_DESIGN)["env_kwargs"]["k_landmarks"] == 4
    assert model_design(FIRST_DESIGN) == "first"
    env = make_vec_env("navigation", 2, **load_scenario_config(FIRST_DESIGN)["env_kwargs"])
    actions, _ = model.predict(env.reset(), deterministic=True)
    assert actions.shape == (2, 15)


def test_seeds_have_one_job_each():
    from sb3_macd.seeds import EVAL_SEED, VALIDATION_SEED, check_selection_seed, check_training_seed
    from sb3_macd.training import TrainConfig, choose_model

    check_training_seed(0, 32)
    with pytest.raises(ValueError, match="training seeds must lie in"):
        check_training_seed(VALIDATION_SEED - 16, 32)  # its last envs would play validation episodes
    with pytest.raises(ValueError, match="training seeds must lie in"):
        TrainConfig(seed=EVAL_SEED)
    check_selection_seed(VALIDATION_SEED, 300)
    with pytest.raises(ValueError, match="evaluation seeds report results, they never choose"):
        check_selection_seed(EVAL_SEED, 300)
    with pytest.raises(ValueError, match="they never choose"):
        choose_model("models", episodes=10, seed=EVAL_SEED)  # refused before any episode


def test_a_pair_must_share_one_recipe_and_budget():
    import yaml

    from sb3_macd.fairness import check_same_recipe, recipe_differences

    macd = yaml.safe_load(open("sb3_macd/configs/navigation_macd.yaml"))
    transfer = yaml.safe_load(open("sb3_macd/configs/navigation_transfer.yaml"))
    assert recipe_differences(macd, transfer) == []  # the package's own pair: one recipe
    longer = {**transfer, "total_timesteps": transfer["total_timesteps"] + 800_000}
    with pytest.raises(ValueError, match="total_timesteps"):
        check_same_recipe({"macd": macd, "transfer": longer})
    # What the shipped N=6 pair once was: its third stage ran 4 epochs for MACD-RL and 10 for TRANSFER.
    ten = {**transfer, "algo_kwargs": {**transfer["algo_kwargs"], "n_epochs": 10}}
    assert recipe_differences(macd, ten) == [f"algo_kwargs.n_epochs: {macd['algo_kwargs']['n_epochs']} != 10"]
    assert recipe_differences(macd, {**ten, "policy_kwargs": {**macd["policy_kwargs"], "tau": 0.5}}) == [
        f"algo_kwargs.n_epochs: {macd['algo_kwargs']['n_epochs']} != 10"
    ]  # MACD-RL's own settings (the Gumbel temperature) are not the recipe
    # a config written before the package gained a setting reads as its default; another value is a difference
    older = {k: v for k, v in macd.items() if k != "uncovered_penalty"}
    assert recipe_differences(older, {**transfer, "uncovered_penalty": 0.0}) == []
    assert recipe_differences(older, {**transfer, "uncovered_penalty": 0.5}) == ["uncovered_penalty: 0.0 != 0.5"]


@pytest.mark.parametrize("stage", ["navigation_{m}.yaml", "navigation_{m}_finetune.yaml", "predator_prey_{m}.yaml"])
def test_the_package_configs_give_every_method_one_recipe(stage):
    """MACD-RL, TRANSFER and no communication: the same config but for the method and MACD-RL's own settings."""
    from sb3_macd.fairness import check_same_recipe
    from sb3_macd.training import CONFIG_DIR, load_config

    configs = {m: load_config(CONFIG_DIR / stage.format(m=m)).to_dict() for m in ("macd", "transfer", "none")}
    check_same_recipe(configs)


def test_the_agents_objectives_can_be_summed():
    env = make_vec_env("navigation", 4, seed=0, n_agents=3)
    # One minibatch of one rollout, raw advantages: the logged loss is then -mean(A) per agent, summed or averaged.
    kwargs = dict(n_steps=16, batch_size=64, n_epochs=1, seed=0, normalize_advantage=False,
                  policy_kwargs=dict(comm="range", hidden_dim=16))  # fmt: skip
    losses = {}
    for reduction in ("mean", "sum"):
        model = MACDPPO("MACDPolicy", env, agent_objective=reduction, **kwargs)
        model.learn(64)
        losses[reduction] = model.logger.name_to_value["train/policy_gradient_loss"]
    assert abs(losses["mean"]) > 1e-3  # a real loss, not rounding noise around 0
    assert losses["sum"] == pytest.approx(3 * losses["mean"], rel=1e-4)  # 3 agents: the same terms, added up
    with pytest.raises(ValueError, match="agent_objective"):
        MACDPPO("MACDPolicy", env, agent_objective="max")
