"""sb3-macd: MACD-RL (cognition difference + soft communication networks) for Stable-Baselines3."""

from sb3_macd.registration import register_envs
from sb3_macd.version import __version__

register_envs()

__all__ = ["MACDPPO", "MACDPolicy", "__version__", "joint_agents_v0", "make_vec_env", "parallel_env"]

#: public name -> the module that defines it: loaded on first use, so that ``import sb3_macd`` (and the command
#: lines' ``--help``) need neither torch nor SB3
_LAZY = {
    "MACDPPO": "sb3_macd.ppo",
    "MACDPolicy": "sb3_macd.policies",
    "joint_agents_v0": "sb3_macd.wrappers",
    "make_vec_env": "sb3_macd.envs.vec",
    "parallel_env": "sb3_macd.envs.parallel",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'sb3_macd' has no attribute {name!r}")
