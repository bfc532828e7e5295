"""SuperSuit in the loop: the wrappers users stack over our ParallelEnvs keep PettingZoo's API, and joint_agents_v0
takes a SuperSuit-wrapped env (ours, and mpe2's simple_spread) to a MACDPPO that trains."""

import numpy as np
import pytest
import supersuit as ss
from pettingzoo.test import parallel_api_test
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_macd import MACDPPO, joint_agents_v0, parallel_env
from sb3_macd.envs.mpe2_compat import mpe2_env

#: the SuperSuit wrappers users stack most, each with the arguments it needs
WRAPPERS = {
    "pad_observations_v0": ss.pad_observations_v0,
    "pad_action_space_v0": ss.pad_action_space_v0,
    "frame_stack_v1": lambda env: ss.frame_stack_v1(env, 3),
    "dtype_v0": lambda env: ss.dtype_v0(env, np.float32),
    "black_death_v3": pytest.param(
        ss.black_death_v3,
        # SuperSuit 3.11.0 ends an episode only when every agent is terminated *and* truncated, so it never ends
        # ours (nor mpe2's) and steps the finished env; fixed upstream after 3.11 (SuperSuit PR #265, AND -> OR)
        marks=pytest.mark.xfail(raises=RuntimeError, strict=True, reason="SuperSuit 3.11.0's black_death never ends"),
    ),
    "clip_reward_v0": lambda env: ss.clip_reward_v0(env, lower_bound=-0.5, upper_bound=0.5),
}
SCENARIOS = {"navigation": {"n_agents": 3}, "predator_prey": {"n_predators": 3, "n_preys": 1}}
TINY = {"n_steps": 16, "batch_size": 32, "n_epochs": 1}
TINY_POLICY = {"hidden_dim": 16, "cognition_dim": 4, "n_heads": 2, "n_hops": 1}


@pytest.mark.parametrize("wrapper", WRAPPERS.values(), ids=WRAPPERS)
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_supersuit_wrappers_keep_the_parallel_api(scenario, wrapper):
    env = wrapper(parallel_env(scenario, max_steps=30, **SCENARIOS[scenario]))
    parallel_api_test(env, num_cycles=60)


def test_a_clipped_reward_is_clipped_and_a_frame_stack_is_wider():
    plain = parallel_env("navigation", n_agents=3)
    stacked = ss.frame_stack_v1(ss.clip_reward_v0(parallel_env("navigation", n_agents=3), -0.05, 0.05), 3)
    width = plain.observation_space("agent_0").shape[0]
    assert stacked.observation_space("agent_0").shape == (3 * width,)
    stacked.reset(seed=0)
    _, rewards, *_ = stacked.step({a: 0 for a in stacked.agents})
    assert all(-0.05 <= r <= 0.05 for r in rewards.values())


def _train_tiny(make_env, comm):
    venv = DummyVecEnv([make_env, make_env])
    model = MACDPPO("MACDPolicy", venv, seed=0, policy_kwargs={"comm": comm, **TINY_POLICY}, **TINY)
    model.learn(64)
    obs = venv.reset()
    actions, _ = model.predict(obs, deterministic=True)
    assert actions.shape == (2, venv.observation_space["obs"].shape[0])
    return model


@pytest.mark.parametrize("comm", ["cdn", "range"])
def test_joint_agents_takes_our_env_through_supersuit_and_trains(comm):
    def make_env():
        env = ss.dtype_v0(ss.frame_stack_v1(parallel_env("navigation", n_agents=3, max_steps=20), 2), np.float32)
        return joint_agents_v0(env)

    model = _train_tiny(make_env, comm)
    assert model.num_timesteps >= 64
    # the communication matrix comes through the wrappers: our scenario's, not "everyone talks"
    env = make_env()
    obs, _ = env.reset(seed=0)
    scenario = env.env.unwrapped  # through SuperSuit's wrappers
    np.testing.assert_array_equal(obs["comm"], scenario.communication_matrix())
    assert obs["obs"].shape == (3, 2 * scenario.observation_space("agent_0").shape[0])


def test_joint_agents_takes_mpe2_simple_spread_through_supersuit_and_trains():
    module = mpe2_env("simple_spread")

    def make_env():
        env = module.parallel_env(N=3, max_cycles=20, continuous_actions=False)
        return joint_agents_v0(ss.clip_reward_v0(ss.dtype_v0(env, np.float32), lower_bound=-5, upper_bound=5))

    assert _train_tiny(make_env, "cdn").num_timesteps >= 64


@pytest.mark.parametrize("restore", [True, False])
def test_supersuits_sb3_route_keeps_the_time_limit_only_with_the_restoring_wrapper(restore):
    from stable_baselines3 import PPO

    from sb3_macd.supersuit_compat import agents_vec_env

    venv = agents_vec_env(parallel_env("navigation", n_agents=3, max_steps=5), 2, restore_truncation=restore)
    assert venv.num_envs == 6  # an SB3 env per agent: 2 copies x 3 agents
    venv.reset()
    for _ in range(5):
        _, _, dones, infos = venv.step(np.zeros(venv.num_envs, dtype=int))
    assert dones.all() and all("terminal_observation" in info for info in infos)
    if restore:  # nobody covered a landmark in 5 steps: the time limit ended every agent's episode
        assert all(info["TimeLimit.truncated"] for info in infos)
    else:
        assert not any("TimeLimit.truncated" in info for info in infos)  # SuperSuit's own: SB3 cannot bootstrap
    # SB3's tutorial route trains (no seed=: SuperSuit 3.11's ConcatVecEnv has no seed() for SB3 to call)
    PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1).learn(96)


def test_the_sb3_supersuit_baseline_trains_validates_and_acts_for_a_team(tmp_path):
    import importlib.util
    import json
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "sb3_supersuit.py"
    spec = importlib.util.spec_from_file_location("sb3_supersuit", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    out = tmp_path / "run"
    script.main(["run", "--team", "3", "--timesteps", "192", "--n-copies", "2", "--n-steps", "32", "--batch-size", "64",
                 "--eval-freq", "64", "--eval-episodes", "2", "--max-steps", "20", "--out", str(out)])  # fmt: skip
    rows = [json.loads(line) for line in (out / "evaluations.jsonl").read_text().splitlines()]
    assert [r["timesteps"] for r in rows] == sorted({r["timesteps"] for r in rows}) and rows[0]["team_size"] == 3
    assert json.loads((out / "training.json").read_text())["timesteps"] >= 192
    scores = script.evaluate(str(out / "model.zip"), "navigation", 5, episodes=2, seed=0)  # any team size: per agent
    assert 0 <= scores["success"] <= 100 and scores["steps"] <= 50
