"""What SB3 and Gymnasium users expect: is_success, VecMonitor, VecNormalize, indices, PPO.load, registration."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

import sb3_macd
from sb3_macd import MACDPPO, make_vec_env

TINY = dict(n_steps=16, batch_size=32, n_epochs=1, policy_kwargs=dict(hidden_dim=16, cognition_dim=4, n_heads=2, n_hops=1))


def nav(n_envs=2, n_agents=3, **kwargs):
    return make_vec_env("navigation", n_envs, seed=0, n_agents=n_agents, max_steps=5, **kwargs)


def test_final_infos_carry_is_success_and_vecmonitor_reports_it():
    env = VecMonitor(nav(), info_keywords=("is_success",))
    env.reset()
    for _ in range(5):
        _, _, dones, infos = env.step(np.zeros((2, 3), dtype=int))
    assert dones.all()
    for info in infos:
        assert info["is_success"] == info["success"]
        assert "episode" in info and info["episode"]["l"] == 5


def test_vecnormalize_of_the_comm_matrix_is_refused_at_construction():
    with pytest.raises(ValueError, match="norm_obs_keys=\\['obs'\\]"):
        MACDPPO("MACDPolicy", VecNormalize(nav()), **TINY)
    model = MACDPPO("MACDPolicy", VecNormalize(nav(), norm_obs_keys=["obs"]), **TINY)
    with pytest.raises(ValueError, match="comm"):
        model.set_env(VecNormalize(nav()))


def test_indices_are_honoured_or_refused():
    env = nav(n_envs=3)
    assert env.get_attr("n_agents", indices=[0, 2]) == [3, 3]
    assert env.get_attr("n_agents", indices=1) == [3]
    env.set_attr("max_steps", 7)
    assert env.get_attr("max_steps") == [7, 7, 7]
    with pytest.raises(ValueError, match="indices=None"):
        env.set_attr("max_steps", 9, indices=[0])
    with pytest.raises(ValueError, match="indices=None"):
        env.env_method("communication", indices=[1])
    assert len(env.env_method("communication", indices=[0, 1, 2])) == 3


def test_plain_ppo_acts_with_a_macd_zip_but_refuses_to_train_it(tmp_path):
    MACDPPO("MACDPolicy", nav(), **TINY).save(tmp_path / "m.zip")
    model = PPO.load(tmp_path / "m.zip", env=nav())
    obs = nav().reset()
    actions, _ = model.predict(obs, deterministic=True)
    assert actions.shape == (2, 3)
    with pytest.raises(RuntimeError, match="MACDPPO.load"):
        model.learn(64)


@pytest.mark.parametrize(
    "kwargs", [dict(net_arch=[64, 64]), dict(activation_fn=__import__("torch").nn.ReLU), dict(share_features_extractor=False)]
)
def test_unsupported_policy_kwargs_are_refused(kwargs):
    key = next(iter(kwargs))
    with pytest.raises(ValueError, match=key):
        MACDPPO("MACDPolicy", nav(), policy_kwargs=kwargs)


def test_predict_adapts_to_the_observations_team_size(tmp_path):
    MACDPPO("MACDPolicy", nav(), **TINY).save(tmp_path / "m.zip")
    model = MACDPPO.load(tmp_path / "m.zip")
    for n in (2, 7):
        obs = make_vec_env("navigation", 4, seed=1, n_agents=n).reset()
        actions, _ = model.predict(obs, deterministic=True)
        assert actions.shape == (4, n)
        single, _ = model.predict({k: v[0] for k, v in obs.items()}, deterministic=True)
        np.testing.assert_array_equal(single, actions[0])
    assert model.observation_space["obs"].shape[0] == 3  # the model itself is unchanged


@pytest.mark.parametrize(
    ("env_id", "kwargs", "n"),
    [("sb3_macd/Navigation-v0", {"n_agents": 4}, 4), ("sb3_macd/PredatorPrey-v0", {"n_predators": 3, "n_preys": 1}, 3)],
)
def test_gymnasium_registration(env_id, kwargs, n):
    assert sb3_macd.__name__  # importing sb3_macd registers the ids
    env = gym.make(env_id, max_steps=4, **kwargs)
    obs, _ = env.reset(seed=0)
    assert obs["obs"].shape[0] == n and obs["comm"].shape == (n, n)
    truncated = terminated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(env.action_space.sample())
    assert "is_success" in info


def test_the_normaliser_is_plain_json_inside_the_zip_and_makes_an_sb3_vecnormalize(tmp_path):
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_macd.runs import save_checkpoint
    from sb3_macd.training import load_vec_normalize

    env = VecNormalize(nav(), norm_obs=False, norm_reward=True, gamma=0.97)
    model = MACDPPO("MACDPolicy", env, **TINY)
    model.learn(64)
    path = save_checkpoint(model, tmp_path / "m.zip", {})  # the normaliser travels inside the zip, as JSON
    restored = load_vec_normalize(path, nav())
    assert restored.gamma == 0.97 and restored.ret_rms.count == pytest.approx(env.ret_rms.count)
    assert restored.ret_rms.var == pytest.approx(env.ret_rms.var)


def test_resume_refuses_a_checkpoint_with_only_a_pickled_normaliser(tmp_path):
    import pickle

    from sb3_macd.training import train

    marker = tmp_path / "executed"

    class Evil:
        def __reduce__(self):
            return (marker.write_text, ("yes",))

    MACDPPO("MACDPolicy", nav(), **TINY).save(tmp_path / "ckpt.zip")
    (tmp_path / "ckpt.vecnormalize.pkl").write_bytes(pickle.dumps(Evil()))
    config = {"env": "navigation", "env_kwargs": {"n_agents": 3}, "total_timesteps": 64, "n_envs": 2}
    with pytest.raises(ValueError, match="pickle"):
        train(config, tmp_path / "run", resume=tmp_path / "ckpt.zip", progress=False)
    assert not marker.exists()


@pytest.mark.parametrize("name", ["navigation_n29_macd", "predator_prey_7v4_transfer"])
def test_a_shipped_model_still_plays_the_episodes_its_record_holds(name):
    """The shipped records (models/<name>.eval.json, evaluation seeds) still come out of the model: the first
    episodes, step for step (the env's observation code changed since they were written)."""
    import json
    import pathlib

    from sb3_macd.evaluation import run_episodes
    from sb3_macd.training import load_saved_model

    models = pathlib.Path(__file__).resolve().parents[1] / "models"
    (record,) = json.loads((models / f"{name}.eval.json").read_text())
    model, env, kwargs = load_saved_model(models / f"{name}.zip")
    episodes = 8
    result = run_episodes(model, env, record["env_kwargs"], episodes, seed=record["seed"])
    assert result.steps.tolist() == record["episodes"]["steps"][:episodes]
    np.testing.assert_allclose(result.reward, record["episodes"]["reward"][:episodes], rtol=1e-9)
