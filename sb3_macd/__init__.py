"""sb3-macd: MACD-RL (cognition difference + soft communication networks) for Stable-Baselines3."""

from sb3_macd.envs.parallel import parallel_env
from sb3_macd.envs.registration import register_envs
from sb3_macd.envs.vec import make_vec_env
from sb3_macd.version import __version__
from sb3_macd.wrappers import joint_agents_v0

register_envs()

__all__ = ["MACDPPO", "MACDPolicy", "__version__", "joint_agents_v0", "make_vec_env", "parallel_env"]


def __getattr__(name: str):
    # torch-heavy parts load on first use, so the environments import in a blink.
    if name == "MACDPPO":
        from sb3_macd.ppo import MACDPPO

        return MACDPPO
    if name == "MACDPolicy":
        from sb3_macd.policies import MACDPolicy

        return MACDPolicy
    raise AttributeError(f"module 'sb3_macd' has no attribute {name!r}")
