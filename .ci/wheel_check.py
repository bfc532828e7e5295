"""Run by .ci/run inside a fresh venv that holds only the built wheel: every module imports, the data files are
there, and a tiny MACDPPO learns, saves, loads in plain SB3 and evaluates."""

import importlib
import pathlib
import pkgutil
import sys

import sb3_macd

root = pathlib.Path(sb3_macd.__file__).parent
assert "site-packages" in str(root), f"sb3_macd imported from {root}, not from the installed wheel"
modules = [m.name for m in pkgutil.walk_packages([str(root)], prefix="sb3_macd.")]
for name in modules:
    importlib.import_module(name)
for needed in ("sb3_macd.nn.cdn", "sb3_macd.nn.scn", "sb3_macd.policies", "sb3_macd.ppo", "sb3_macd.envs.vec"):
    assert needed in sys.modules, f"{needed} is not in the wheel"
for pattern in ("configs/*.yaml", "configs/zoo/*.yml", "sweeps/*.yaml"):
    assert list(root.glob(pattern)), f"the wheel has no {pattern}"

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402

from sb3_macd import MACDPPO, make_vec_env  # noqa: E402

env = make_vec_env("navigation", n_envs=2, seed=0, n_agents=3)
model = MACDPPO("MACDPolicy", env, n_steps=32, batch_size=64, n_epochs=1, seed=0)
model.learn(64)
model.save("tiny.zip")
mean, std = evaluate_policy(PPO.load("tiny.zip"), make_vec_env("navigation", 2, seed=1000, n_agents=3), n_eval_episodes=2)
print(f"wheel: {len(modules)} modules import; tiny MACDPPO learned {model.num_timesteps} steps, reward {mean:.2f}")
