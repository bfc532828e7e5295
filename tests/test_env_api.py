"""The three ways in: PettingZoo ParallelEnv, SB3 VecEnv, and joint_agents_v0, checked by the libraries' own checkers."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import parallel_api_test
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

import sb3_macd
from sb3_macd import joint_agents_v0, make_vec_env, parallel_env
from sb3_macd.envs.mpe2_compat import mpe2_env

simple_spread, simple_tag = mpe2_env("simple_spread"), mpe2_env("simple_tag")  # v3 before mpe2 1.2, v4 since

SCENARIOS = [("navigation", dict(n_agents=4)), ("predator_prey", dict(n_predators=3, n_preys=1))]


@pytest.fixture(autouse=True)
def checker_warnings_are_errors():
    """Every warning of the Gymnasium / SB3 / PettingZoo checkers fails the test, but the ones named here."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # Positions and velocities have no hard limit in MPE's physics (no walls), so the observation Box is
        # unbounded, as mpe2's own spaces are; Gymnasium's checker warns about any infinite bound.
        warnings.filterwarnings("ignore", message=r".*Box observation space (minimum|maximum) value is (-)?infinity")
        # SB3's checker asks for 1D vectors; the joint (N, D) and (N, N) arrays are what MACDPolicy reads (the
        # "custom policy" the warning itself suggests).
        warnings.filterwarnings("ignore", message=r"Your observation (obs|comm) has an unconventional shape")
        # mpe2 imports PettingZoo's deprecated-module helper when it registers its envs.
        warnings.filterwarnings("ignore", message="The old environment creation API has been deprecated")
        yield


def test_public_api():
    assert sb3_macd.__version__
    assert {"MACDPPO", "MACDPolicy", "make_vec_env", "parallel_env", "joint_agents_v0"} <= set(sb3_macd.__all__)


@pytest.mark.parametrize("name, kwargs", SCENARIOS)
def test_parallel_api(name, kwargs):
    parallel_api_test(parallel_env(name, max_steps=30, **kwargs), num_cycles=100)


@pytest.mark.parametrize("name, kwargs", SCENARIOS)
def test_joint_wrapper_passes_gymnasium_and_sb3_checkers(name, kwargs):
    env = joint_agents_v0(parallel_env(name, **kwargs))
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(env)
    obs, _ = env.reset(seed=0)
    assert obs["obs"].shape == (env.n_agents, env.observation_space["obs"].shape[1])
    np.testing.assert_array_equal(np.diag(obs["comm"]), 0.0)


def test_joint_wrapper_on_mpe2_simple_spread():
    env = joint_agents_v0(simple_spread.parallel_env(N=3, max_cycles=10))
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(env)
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs["comm"], 1 - np.eye(3))  # no communication_matrix(): everyone talks
    for _t in range(10):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
    assert truncated and not terminated  # max_cycles is a time limit


def test_joint_wrapper_on_one_team_of_simple_tag_with_a_comm_function():
    calls = []

    def prey_policy(agent, obs):
        calls.append(agent)
        return 0

    env = joint_agents_v0(
        simple_tag.parallel_env(num_adversaries=3, num_good=1, max_cycles=5),
        team="adversary",
        other_policy=prey_policy,
        comm_fn=lambda e: np.ones((3, 3)),
    )
    assert env.team == ["adversary_0", "adversary_1", "adversary_2"]
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(env)
    env.reset(seed=0)
    env.step(np.array([1, 2, 3]))
    assert calls[-1] == "agent_0"


def test_joint_wrapper_bad_inputs():
    with pytest.raises(ValueError, match="other_policy"):
        joint_agents_v0(simple_tag.parallel_env(), team="adversary")
    with pytest.raises(ValueError, match="identical agents"):
        joint_agents_v0(simple_tag.parallel_env(), other_policy=lambda a, o: 0)
    with pytest.raises(ValueError, match="selects no agent"):
        joint_agents_v0(simple_spread.parallel_env(), team="predator")
    env = joint_agents_v0(parallel_env("navigation", n_agents=3))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        env.step(np.zeros(4, dtype=int))
    with pytest.raises(ValueError, match="0..4"):
        env.step(np.array([0, 1, 7]))


def test_parallel_env_bad_inputs():
    env = parallel_env("navigation", n_agents=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="missing"):
        env.step({"agent_0": 0})
    with pytest.raises(ValueError, match="0..4"):
        env.step({"agent_0": 0, "agent_1": 9})
    with pytest.raises(ValueError, match="unknown scenario"):
        parallel_env("tag")
    with pytest.raises(ValueError, match="render_mode"):
        make_vec_env("navigation", 2, render_mode="human")


def test_vec_env_bad_actions():
    env = make_vec_env("navigation", 2, n_agents=3)
    env.reset()
    with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
        env.step(np.zeros((2, 2), dtype=int))


@pytest.mark.parametrize("name, kwargs", SCENARIOS)
def test_vec_env_and_parallel_env_give_identical_trajectories(name, kwargs):
    n_envs, seed = 3, 11
    vec = make_vec_env(name, n_envs, seed=seed, max_steps=15, **kwargs)
    singles = [parallel_env(name, max_steps=15, **kwargs) for _ in range(n_envs)]
    vec_obs = vec.reset()
    single_obs = [env.reset(seed=seed + b)[0] for b, env in enumerate(singles)]
    rng = np.random.default_rng(0)
    names = singles[0].possible_agents
    for _t in range(40):  # crosses episode ends and auto-resets
        for b in range(n_envs):
            np.testing.assert_array_equal(vec_obs["obs"][b], np.stack([single_obs[b][a] for a in names]))
            np.testing.assert_array_equal(vec_obs["comm"][b], singles[b].communication_matrix())
        actions = rng.integers(0, 5, (n_envs, len(names)))
        vec_obs, rewards, dones, infos = vec.step(actions)
        for b, env in enumerate(singles):
            obs, rew, term, trunc, info = env.step({a: actions[b, i] for i, a in enumerate(names)})
            assert rewards[b] == pytest.approx(np.mean([rew[a] for a in names]))
            assert dones[b] == (term[names[0]] or trunc[names[0]])
            if dones[b]:
                assert infos[b]["TimeLimit.truncated"] == trunc[names[0]]
                assert infos[b]["success"] == info[names[0]]["success"]
                np.testing.assert_array_equal(infos[b]["terminal_observation"]["obs"], np.stack([obs[a] for a in names]))
                obs, _ = env.reset()
            single_obs[b] = obs


def test_vec_env_final_info_and_seed():
    env = make_vec_env("navigation", 2, seed=0, n_agents=3, max_steps=4)
    first = env.reset()
    env.seed(0)
    np.testing.assert_array_equal(env.reset()["obs"], first["obs"])
    for _ in range(4):
        _, _, dones, infos = env.step(np.zeros((2, 3), dtype=int))
    assert dones.all()
    for info in infos:
        assert info["TimeLimit.truncated"] and info["steps"] == 4 and "terminal_observation" in info


def test_vec_env_works_under_vec_monitor_vec_normalize_and_eval_callback(tmp_path):
    env = VecNormalize(VecMonitor(make_vec_env("navigation", 4, seed=0, n_agents=3, max_steps=10)), norm_obs_keys=["obs"])
    eval_env = VecNormalize(
        VecMonitor(make_vec_env("navigation", 2, seed=100, n_agents=3, max_steps=10)), norm_obs_keys=["obs"], training=False
    )
    model = PPO("MultiInputPolicy", env, n_steps=16, batch_size=32, n_epochs=1, seed=0)
    callback = EvalCallback(eval_env, n_eval_episodes=2, eval_freq=16, log_path=str(tmp_path), verbose=0)
    model.learn(128, callback=callback)
    assert (tmp_path / "evaluations.npz").exists()
    assert env.obs_rms["obs"].mean.shape == (3, env.observation_space["obs"].shape[1])


@pytest.mark.parametrize("name, kwargs", SCENARIOS)
def test_plain_sb3_ppo_trains_on_vec_env(name, kwargs):
    env = make_vec_env(name, 4, seed=0, **kwargs)
    model = PPO("MultiInputPolicy", env, n_steps=32, batch_size=64, n_epochs=1, seed=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(256)
    assert model.num_timesteps == 256 and model._n_updates == 2  # 4 envs x 32 steps, twice
    assert any(not th.equal(a, b) for a, b in zip(before, model.policy.parameters())), "the update changed nothing"


def test_dummy_vec_env_over_joint_wrapper_matches_our_vec_env():
    vec = make_vec_env("navigation", 1, seed=5, n_agents=3)
    dummy = DummyVecEnv([lambda: joint_agents_v0(parallel_env("navigation", n_agents=3))])
    dummy.seed(5)
    a, b = vec.reset(), dummy.reset()
    np.testing.assert_array_equal(a["obs"], b["obs"])
    np.testing.assert_array_equal(a["comm"], b["comm"])


@pytest.mark.parametrize("name, kwargs", SCENARIOS)
def test_rgb_array_frames(name, kwargs):
    env = parallel_env(name, render_mode="rgb_array", **kwargs)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 480, 3) and frame.dtype == np.uint8 and frame.min() < 255
    vec = make_vec_env(name, 2, render_mode="rgb_array", **kwargs)
    vec.reset()
    assert vec.get_images()[1].shape == (480, 480, 3)
    assert isinstance(joint_agents_v0(env).observation_space, gym.spaces.Dict)
