"""SuperSuit's SB3 route with the time limit kept: ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1`` make
every agent its own SB3 env (what SB3's PettingZoo tutorial trains with plain ``PPO("MlpPolicy")``), but SuperSuit's
SB3 wrapper reports ``terminations | truncations`` as ``done`` and drops ``TimeLimit.truncated``, so SB3 does not
bootstrap from the value at a time limit. :func:`agents_vec_env` builds the same stack with the flag restored."""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_macd.extras import require


def agents_vec_env(parallel_env: Any, n_copies: int, restore_truncation: bool = True) -> Any:
    """SuperSuit's agent-per-env SB3 ``VecEnv`` of ``n_copies`` copies of ``parallel_env`` (``num_cpus=0``);
    with ``restore_truncation`` (default) each step's infos carry ``TimeLimit.truncated``, as SB3 expects."""
    ss = require("supersuit", "supersuit")
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    class TruncationKept(SB3VecEnvWrapper):
        """SuperSuit's ``SB3VecEnvWrapper``, but ``info["TimeLimit.truncated"]`` says when an agent's episode
        ended at the time limit rather than terminating (SB3's ``PPO`` then bootstraps from
        ``terminal_observation``, which SuperSuit does keep)."""

        def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict[str, Any]]]:
            observations, rewards, terminations, truncations, infos = self.venv.step_wait()
            terminations, truncations = np.asarray(terminations, bool), np.asarray(truncations, bool)
            for info, cut in zip(infos, truncations & ~terminations):
                info["TimeLimit.truncated"] = bool(cut)
            return observations, rewards, terminations | truncations, infos

    stacked = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(parallel_env), n_copies, num_cpus=0,
                                    base_class="stable_baselines3")  # fmt: skip
    return TruncationKept(stacked.venv) if restore_truncation else stacked
