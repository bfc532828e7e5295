"""Cooperative navigation (MPE's simple_spread, TRANSFER's coverage task) under partial observability."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from sb3_macd.envs.base import ALL_IN_RANGE, ObsLayout, Scenario, nearest_visible
from sb3_macd.envs.world import BatchedWorld


def optimal_matching_distances(cost: np.ndarray) -> np.ndarray:
    """Distances of the optimal one-to-one agent-landmark matching (Hungarian), per env.

    :param cost: agent-landmark distances, shape ``(B, N, N)``
    :return: matched distances, shape ``(B, N)``, in agent order
    """
    matched = np.empty(cost.shape[:2])
    for b in range(cost.shape[0]):
        rows, cols = linear_sum_assignment(cost[b])
        matched[b, rows] = cost[b, rows, cols]
    return matched


class Navigation(Scenario):
    """N agents must cover N landmarks, one each, with no assignment given.

    Shared reward: minus the mean distance of the optimal agent-landmark matching. Success: every
    matched distance below ``success_distance`` (0.1); the episode then terminates.

    Observation of agent i (width ``4 + 5 * k_agents + 3 * k_landmarks``, independent of N; its
    :class:`ObsLayout` is ``obs_layout``): own velocity and position; the other agents within
    ``detection_range``, nearest first, as relative position, relative velocity and a visibility flag; the
    landmarks within range as relative position and flag. Missing slots are zero. With the default 32 slots
    per kind an agent sees every agent and landmark in range (the paper's Definition 2) up to N = 32.

    :param n_agents: team size N (and number of landmarks)
    :param k_agents: observed neighbour slots (4 in the first design)
    :param k_landmarks: observed landmark slots (4 in the first design)
    :param success_distance: a landmark counts as covered below this distance
    :param reward: ``"shared"`` (the paper's: every agent gets the team's reward, minus the mean matched
        distance) or ``"matched"`` (each agent gets minus its own distance in the optimal matching; the agents'
        rewards average to the team's). The team reward, what SB3 sees, is the same either way.
    """

    name = "navigation"
    agent_prefix = "agent"
    agent_size = 0.05
    landmark_size = 0.05
    agent_accel = 5.0  # MPE's default sensitivity
    legacy_slots = {"k_agents": 4, "k_landmarks": 4}
    table_title = "Table I: cooperative navigation"

    def __init__(
        self,
        n_envs: int = 1,
        n_agents: int = 6,
        detection_range: float = 1.0,
        comm_range: float = 1.5,
        max_steps: int = 50,
        k_agents: int = ALL_IN_RANGE,
        k_landmarks: int = ALL_IN_RANGE,
        arena_size: float = 1.0,
        success_distance: float = 0.1,
        reward: str = "shared",
        seed: int | None = None,
    ) -> None:
        if int(n_agents) < 1:
            raise ValueError(f"n_agents must be >= 1, got {n_agents}")
        if int(k_agents) < 0 or int(k_landmarks) < 0:
            raise ValueError(f"k_agents and k_landmarks must be >= 0, got {k_agents}, {k_landmarks}")
        if reward not in ("shared", "matched"):
            raise ValueError(f"reward must be 'shared' or 'matched', got {reward!r}")
        self.n_agents = int(n_agents)
        self.k_agents = int(k_agents)
        self.k_landmarks = int(k_landmarks)
        self.success_distance = float(success_distance)
        self.reward = reward
        self.obs_layout = ObsLayout(4, (("agent", 5, self.k_agents), ("landmark", 3, self.k_landmarks)))
        super().__init__(n_envs, detection_range, comm_range, max_steps, arena_size, seed)

    def _make_world(self) -> BatchedWorld:
        n = self.n_agents
        agent = np.arange(2 * n) < n
        return BatchedWorld(
            self.n_envs,
            size=np.where(agent, self.agent_size, self.landmark_size),
            movable=agent,
            collide=agent,  # landmarks do not collide, as in simple_spread
            accel=np.where(agent, self.agent_accel, 0.0),
            max_speed=np.full(2 * n, np.inf),
        )

    @property
    def landmark_pos(self) -> np.ndarray:
        return self.world.pos[:, self.n_agents :]

    def _spawn(self, b: int, rng: np.random.Generator) -> None:
        self.world.pos[b] = rng.uniform(-self.arena_size, self.arena_size, (2 * self.n_agents, 2))

    def _observe(self, envs: np.ndarray | None) -> np.ndarray:
        n = self.n_agents
        agents, landmarks = slice(0, n), slice(n, 2 * n)
        a_pos = self.world.pos[:, agents] if envs is None else self.world.pos[envs, agents]
        a_vel = self.world.vel[:, agents] if envs is None else self.world.vel[envs, agents]
        d_aa, r_aa = self.offsets(envs, agents, agents)
        see_a = r_aa <= self.detection_range
        see_a[:, self.agent_index, self.agent_index] = False
        d_al, r_al = self.offsets(envs, agents, landmarks)
        return np.concatenate(
            [
                a_vel.astype(np.float32),
                a_pos.astype(np.float32),
                nearest_visible(d_aa, r_aa, see_a, self.k_agents, a_vel, a_vel),
                nearest_visible(d_al, r_al, r_al <= self.detection_range, self.k_landmarks),
            ],
            axis=-1,
        )

    def matched_distances(self) -> np.ndarray:
        """Distance of each agent to its landmark in the optimal matching, shape ``(B, N)``."""
        _, cost = self.offsets(None, slice(0, self.n_agents), slice(self.n_agents, 2 * self.n_agents))
        return optimal_matching_distances(cost)

    def _reward_and_success(self) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        matched = self.matched_distances()
        reward = -matched.mean(axis=1)
        covered = matched < self.success_distance
        #: after the last step, per env and agent (in agent order): the distance to the agent's landmark in the
        #: optimal matching and whether it is covered; and the fraction covered per env (read by training-time
        #: reward shaping and by studies; they stay the step's when a VecEnv resets an ended env's positions)
        self.matched = matched
        self.covered = covered
        self.coverage = covered.mean(axis=1)
        success = covered.all(axis=1)
        if self.reward == "matched":
            return -matched, success, {}
        return np.repeat(reward[:, None], self.n_agents, axis=1), success, {}
