"""SB3 ``VecEnv`` over ``n_envs`` teams of one batched scenario: the fast path for training."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvObs, VecEnvStepReturn

from sb3_macd.envs import make_scenario
from sb3_macd.envs.base import Scenario
from sb3_macd.envs.render import render_frame
from sb3_macd.envs.world import N_ACTIONS


def joint_spaces(n_agents: int, obs_dim: int, n_actions: int = N_ACTIONS) -> tuple[gym.spaces.Dict, gym.spaces.MultiDiscrete]:
    """The joint interface of docs/DESIGN.md: ``Dict(obs=Box(N, D), comm=Box(0, 1, (N, N)))`` and ``MultiDiscrete``."""
    observation_space = gym.spaces.Dict(
        {
            "obs": gym.spaces.Box(-np.inf, np.inf, (n_agents, obs_dim), dtype=np.float32),
            "comm": gym.spaces.Box(0.0, 1.0, (n_agents, n_agents), dtype=np.float32),
        }
    )
    return observation_space, gym.spaces.MultiDiscrete([n_actions] * n_agents)


class MultiAgentVecEnv(VecEnv):
    """``n_envs`` teams of one scenario, stepped together in numpy, as an SB3 ``VecEnv``.

    Each of the ``n_envs`` "environments" SB3 sees is a whole team: observation ``{"obs": (N, D), "comm": (N, N)}``,
    action ``MultiDiscrete([5] * N)``, reward the **mean** of the agents' rewards. Finished episodes are reset
    automatically; their final observation is in ``infos[i]["terminal_observation"]``, a time-limit end is
    flagged ``infos[i]["TimeLimit.truncated"] = True``, and the final info also holds ``success``, ``steps``,
    ``mean_reward`` (the paper's per-step reward), ``agent_rewards`` and scenario extras (``captures``). Every
    step's info holds the agents' own rewards of that step, ``agent_reward`` (shape ``(N,)``).

    :param scenario: a batched scenario with ``scenario.n_envs`` envs
    :param render_mode: ``"rgb_array"`` or ``None``
    """

    def __init__(self, scenario: Scenario, render_mode: str | None = None) -> None:
        self.scenario = scenario
        self.render_mode = render_mode
        observation_space, action_space = joint_spaces(scenario.n_agents, scenario.obs_dim)
        super().__init__(scenario.n_envs, observation_space, action_space)
        self._actions: np.ndarray | None = None

    # -- SB3 VecEnv API ----------------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        if any(seed is not None for seed in self._seeds):
            self.scenario.rngs = [
                np.random.default_rng(seed) if seed is not None else rng for seed, rng in zip(self._seeds, self.scenario.rngs)
            ]
        obs = self.scenario.reset()
        self._reset_seeds()
        self._reset_options()
        return {"obs": obs, "comm": self.scenario.communication()}

    def seed(self, seed: int | np.random.SeedSequence | None = None) -> Sequence[Any]:
        """SB3's rule for an int (env ``i`` plays ``seed + i`` from the next reset); a numpy ``SeedSequence``
        gives env ``i`` its ``i``-th child instead (a resumed segment's streams)."""
        if isinstance(seed, np.random.SeedSequence):
            self._seeds = seed.spawn(self.num_envs)
            return self._seeds
        return super().seed(seed)

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        if actions.shape == (self.num_envs * self.scenario.n_agents,):
            actions = actions.reshape(self.num_envs, self.scenario.n_agents)
        self._actions = self.scenario.check_actions(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called before step_async()")
        result = self.scenario.step(self._actions)
        self._actions = None
        obs, comm = result.obs, result.comm
        done = result.terminated | result.truncated
        infos = result.infos
        finished = np.flatnonzero(done)
        if len(finished):
            for b in finished:
                infos[b]["terminal_observation"] = {"obs": obs[b].copy(), "comm": comm[b].copy()}
                infos[b]["TimeLimit.truncated"] = bool(result.truncated[b])
            obs[finished] = self.scenario.reset(finished)
            comm[finished] = self.scenario.communication(finished)
        for info, agent_reward in zip(infos, result.rewards):
            info["agent_reward"] = agent_reward  # (N,): per-agent credit (MACDPPO); SB3 sees the team's mean
        reward = result.rewards.mean(axis=1).astype(np.float32)
        return {"obs": obs, "comm": comm}, reward, done, infos

    def close(self) -> None:
        pass

    def _check_all(self, what: str, indices: Any) -> None:
        """Attributes and methods belong to the one batched scenario that all teams share."""
        if sorted(self._get_indices(indices)) != list(range(self.num_envs)):
            raise ValueError(
                f"{what} with indices={indices!r}: the {self.num_envs} teams of a MultiAgentVecEnv share one batched "
                "scenario, so attributes and methods apply to all of them at once; pass indices=None"
            )

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The scenario's attribute, once per requested index (every team shares the scenario's value)."""
        target = self if attr_name == "render_mode" else self.scenario
        return [getattr(target, attr_name)] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set a scenario attribute for all teams; a subset of indices is a ``ValueError`` (see ``_check_all``)."""
        self._check_all("set_attr", indices)
        setattr(self.scenario, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        """Call a scenario method once for all teams; a subset of indices is a ``ValueError``."""
        self._check_all("env_method", indices)
        result = getattr(self.scenario, method_name)(*method_args, **method_kwargs)
        return [result] * self.num_envs

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: Any = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return [render_frame(self.scenario, b) for b in range(self.num_envs)]


def make_vec_env(
    name: str,
    n_envs: int = 1,
    seed: int | None = None,
    render_mode: str | None = None,
    **kwargs: Any,
) -> MultiAgentVecEnv:
    """An SB3 ``VecEnv`` of ``n_envs`` teams of scenario ``name`` (``"navigation"`` or ``"predator_prey"``).

    :param name: scenario name
    :param n_envs: number of teams stepped together
    :param seed: env ``i`` is seeded with ``seed + i`` (``None``: fresh entropy)
    :param render_mode: ``"rgb_array"`` to make ``get_images()`` return frames
    :param kwargs: scenario arguments, e.g. ``n_agents=6`` or ``n_predators=3, n_preys=1``
    """
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
    return MultiAgentVecEnv(make_scenario(name, n_envs=n_envs, seed=seed, **kwargs), render_mode=render_mode)


# -- what a model checks of the env it is given ------------------------------------------------


def env_obs_layout(env: Any) -> dict[str, Any] | None:
    """The JSON form of the env's observation layout (``make_vec_env``'s scenarios have one), or None."""
    try:
        layout = env.get_attr("obs_layout", [0])[0] if hasattr(env, "get_attr") else env.unwrapped.obs_layout
    except (AttributeError, TypeError):
        return None
    return layout.to_json() if hasattr(layout, "to_json") else None


def check_normalisation(env: Any) -> None:
    """Refuse a ``VecNormalize`` that normalises the communication matrix: it must stay 0/1."""
    while isinstance(env, VecEnvWrapper):
        if isinstance(env, VecNormalize) and env.norm_obs and "comm" in (env.norm_obs_keys or []):
            raise ValueError(
                "VecNormalize must not normalise the 'comm' adjacency (it must stay 0/1): "
                "use VecNormalize(env, norm_obs_keys=['obs']) or norm_obs=False"
            )
        env = env.venv


def check_same_observation_width(saved: spaces.Space, given: spaces.Space) -> None:
    """A model runs at another team size N only with the same per-agent observation width D."""
    if not (
        isinstance(saved, spaces.Dict) and isinstance(given, spaces.Dict) and "obs" in saved.spaces and "obs" in given.spaces
    ):
        raise ValueError(f"expected joint Dict(obs, comm) observation spaces, got {saved} and {given}")
    saved_d, given_d = saved["obs"].shape[-1], given["obs"].shape[-1]
    if saved_d != given_d:
        raise ValueError(
            f"model expects per-agent observations of width {saved_d}, but the env gives {given_d}: "
            "use the scenario and observation slots (k_* arguments) the model was trained with"
        )
