"""Predator-prey (MPE's simple_tag bodies): learned predators hunt scripted, faster preys."""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_macd.envs.base import ALL_IN_RANGE, ObsLayout, Scenario, nearest_visible
from sb3_macd.envs.world import ACTION_DIRECTIONS, N_ACTIONS, BatchedWorld


class PredatorPrey(Scenario):
    """P learned predators capture Q scripted preys among obstacles.

    Bodies as MPE's simple_tag: predators size 0.075, accel 3.0, max speed 1.0; preys size 0.05,
    accel 4.0, max speed 1.3; obstacles size 0.2, fixed. A prey touched by a predator is captured and
    leaves the world; every predator touching it gets ``capture_reward``. Each predator also gets
    ``-shaping * distance to the nearest remaining prey`` per step (0 disables it). Success: all preys
    captured; the episode then terminates.

    Preys see everything (the detection range does not limit them), and flee. ``prey_policy="flee"`` (the
    default, the tables' prey): away from the predators, each weighted by its inverse squared distance, pushed
    back from the arena's border, taking the discrete move best aligned with that. ``prey_policy="evade"`` (a
    harder prey): for each of its five moves it predicts where it will be ``evade_horizon`` steps ahead and
    where the predators will be if they keep their velocities, and takes the move that leaves the nearest
    predator farthest away, less a penalty for leaving the inner 80% of the arena; it runs for the gaps
    between predators instead of away from their mass. Either way, with probability ``prey_noise`` a prey
    moves at random instead (seeded per env).

    Observation of a predator (width ``4 + 5 * k_predators + 5 * k_preys + 3 * k_obstacles``): own velocity
    and position; nearest visible other predators and remaining preys (relative position, relative velocity,
    flag); nearest visible obstacles (relative position, flag); zero-padded. The default slots (32 predators, 8
    preys, 8 obstacles; 3 / 2 / 2 in the first design) show every entity in range for the paper's teams.
    """

    name = "predator_prey"
    agent_prefix = "predator"
    team_key = "n_predators"
    table_title = "Table II: predator-prey"
    team_format = "predators v preys, such as 5v2"
    legacy_slots = {"k_predators": 3, "k_preys": 2, "k_obstacles": 2}

    @classmethod
    def team_label(cls, env_kwargs: dict[str, Any]) -> str:
        return f"{cls.team_size(env_kwargs)}v{int(env_kwargs.get('n_preys', cls.default('n_preys')))}"

    @classmethod
    def parse_team(cls, team: Any) -> dict[str, int]:
        parts = str(team).lower().split("v") if isinstance(team, str) else []
        if len(parts) != 2 or not all(p.isdigit() and int(p) >= 1 for p in parts):
            raise ValueError(f"team {team!r} is not {cls.team_format}")
        return {"n_predators": int(parts[0]), "n_preys": int(parts[1])}

    def __init__(
        self,
        n_envs: int = 1,
        n_predators: int = 3,
        n_preys: int = 1,
        n_obstacles: int = 2,
        detection_range: float = 1.0,
        comm_range: float = 1.5,
        max_steps: int = 100,
        k_predators: int = ALL_IN_RANGE,
        k_preys: int = 8,
        k_obstacles: int = 8,
        arena_size: float = 1.0,
        capture_reward: float = 10.0,
        shaping: float = 0.1,
        prey_noise: float = 0.1,
        prey_policy: str = "flee",
        evade_horizon: int = 3,
        seed: int | None = None,
    ) -> None:
        for key, value in (("n_predators", n_predators), ("n_preys", n_preys)):
            if int(value) < 1:
                raise ValueError(f"{key} must be >= 1, got {value}")
        if int(n_obstacles) < 0 or min(k_predators, k_preys, k_obstacles) < 0:
            raise ValueError("n_obstacles and the k_* slot counts must be >= 0")
        if not 0.0 <= prey_noise <= 1.0:
            raise ValueError(f"prey_noise is a probability, got {prey_noise}")
        if prey_policy not in ("flee", "evade"):
            raise ValueError(f"prey_policy must be 'flee' or 'evade', got {prey_policy!r}")
        if int(evade_horizon) < 1:
            raise ValueError(f"evade_horizon must be >= 1 step, got {evade_horizon}")
        self.prey_policy, self.evade_horizon = prey_policy, int(evade_horizon)
        self.n_agents = self.n_predators = int(n_predators)
        self.n_preys = int(n_preys)
        self.n_obstacles = int(n_obstacles)
        self.k_predators, self.k_preys, self.k_obstacles = int(k_predators), int(k_preys), int(k_obstacles)
        self.capture_reward = float(capture_reward)
        self.shaping = float(shaping)
        self.prey_noise = float(prey_noise)
        kinds = (("predator", 5, self.k_predators), ("prey", 5, self.k_preys), ("obstacle", 3, self.k_obstacles))
        self.obs_layout = ObsLayout(4, kinds)
        self.prey_slice = slice(self.n_predators, self.n_predators + self.n_preys)
        self.obstacle_slice = slice(self.n_predators + self.n_preys, self.n_predators + self.n_preys + self.n_obstacles)
        super().__init__(n_envs, detection_range, comm_range, max_steps, arena_size, seed)

    def _make_world(self) -> BatchedWorld:
        p, q, o = self.n_predators, self.n_preys, self.n_obstacles
        kind = np.array([0] * p + [1] * q + [2] * o)
        return BatchedWorld(
            self.n_envs,
            size=np.array([0.075, 0.05, 0.2])[kind],
            movable=kind < 2,
            collide=np.ones(len(kind), dtype=bool),
            accel=np.array([3.0, 4.0, 0.0])[kind],
            max_speed=np.array([1.0, 1.3, np.inf])[kind],
        )

    @property
    def prey_alive(self) -> np.ndarray:
        return self.world.active[:, self.prey_slice]

    def _spawn(self, b: int, rng: np.random.Generator) -> None:
        a = self.arena_size
        movers = self.n_predators + self.n_preys
        self.world.pos[b, :movers] = rng.uniform(-a, a, (movers, 2))
        self.world.pos[b, movers:] = rng.uniform(-0.9 * a, 0.9 * a, (self.n_obstacles, 2))

    def prey_actions(self) -> np.ndarray:
        """The scripted preys' discrete actions, shape ``(B, Q)``."""
        actions = self._evade_actions() if self.prey_policy == "evade" else self._flee_actions()
        draws = np.stack([rng.random(2 * self.n_preys) for rng in self.rngs])
        explore = draws[:, : self.n_preys] < self.prey_noise
        random_action = np.minimum((draws[:, self.n_preys :] * N_ACTIONS).astype(np.int64), N_ACTIONS - 1)
        return np.where(explore, random_action, actions)

    def _evade_actions(self) -> np.ndarray:
        w, h, a = self.world, self.evade_horizon, self.arena_size
        prey_pos, prey_vel = w.pos[:, self.prey_slice], w.vel[:, self.prey_slice]  # (B, Q, 2)
        accel, top = w.accel[self.prey_slice], w.max_speed[self.prey_slice]
        # the velocity each move gives (MPE's update), held for h steps
        vel = prey_vel[:, :, None] * (1.0 - w.damping) + ACTION_DIRECTIONS[None, None] * (accel[None, :, None, None] * w.dt)
        speed = np.linalg.norm(vel, axis=-1, keepdims=True)
        vel *= np.minimum(1.0, top[None, :, None, None] / np.maximum(speed, 1e-9))
        ahead = prey_pos[:, :, None] + vel * (w.dt * h)  # (B, Q, 5, 2)
        hunters = w.pos[:, : self.n_predators] + w.vel[:, : self.n_predators] * (w.dt * h)  # (B, P, 2)
        gap = np.linalg.norm(ahead[:, :, :, None] - hunters[:, None, None], axis=-1).min(axis=-1)  # (B, Q, 5)
        outside = np.clip(np.abs(ahead) - 0.8 * a, 0.0, None).sum(axis=-1)
        return np.argmax(gap - 4.0 * outside, axis=-1)

    def _flee_actions(self) -> np.ndarray:
        prey_pos = self.world.pos[:, self.prey_slice]
        delta, dist = self.offsets(None, slice(0, self.n_predators), self.prey_slice)  # predator -> prey
        inv_sq = 1.0 / np.maximum(dist, 1e-6) ** 2
        away = np.stack(((delta[0] * inv_sq).sum(axis=1), (delta[1] * inv_sq).sum(axis=1)), axis=-1)  # (B, Q, 2)
        away /= np.maximum(np.linalg.norm(away, axis=-1, keepdims=True), 1e-6)
        a = self.arena_size
        border = np.clip((np.abs(prey_pos) - 0.7 * a) / (0.3 * a), 0.0, None)
        direction = away - 2.0 * np.sign(prey_pos) * border
        return np.argmax(direction @ ACTION_DIRECTIONS[1:].T, axis=-1) + 1

    def _scripted_control(self) -> np.ndarray:
        control = np.zeros_like(self.world.pos)
        control[:, self.prey_slice] = BatchedWorld.control_force(self.prey_actions(), self.world.accel[self.prey_slice])
        return control

    def _observe(self, envs: np.ndarray | None) -> np.ndarray:
        w, me = self.world, slice(0, self.n_predators)
        rows = slice(None) if envs is None else envs
        vel, alive = w.vel[rows], w.active[rows][:, self.prey_slice]
        me_vel = vel[:, me]
        blocks = [me_vel.astype(np.float32), w.pos[rows][:, me].astype(np.float32)]
        d_pp, r_pp = self.offsets(envs, me, me)
        see = r_pp <= self.detection_range
        see[:, self.agent_index, self.agent_index] = False
        blocks.append(nearest_visible(d_pp, r_pp, see, self.k_predators, me_vel, me_vel))
        d_pq, r_pq = self.offsets(envs, me, self.prey_slice)
        see = (r_pq <= self.detection_range) & alive[:, None, :]
        blocks.append(nearest_visible(d_pq, r_pq, see, self.k_preys, vel[:, self.prey_slice], me_vel))
        d_po, r_po = self.offsets(envs, me, self.obstacle_slice)
        blocks.append(nearest_visible(d_po, r_po, r_po <= self.detection_range, self.k_obstacles))
        return np.concatenate(blocks, axis=-1)

    def _reward_and_success(self) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        w, p = self.world, self.n_predators
        _, dist = self.offsets(None, slice(0, p), self.prey_slice)  # (B, P, Q)
        alive = self.prey_alive
        touching = (dist < w.size[:p, None] + w.size[None, self.prey_slice]) & alive[:, None, :]
        rewards = self.capture_reward * touching.sum(axis=2).astype(np.float64)
        captured = touching.any(axis=1)
        w.active[:, self.prey_slice] &= ~captured
        alive = self.prey_alive
        if self.shaping:
            nearest = np.where(alive[:, None, :], dist, np.inf).min(axis=2)
            rewards -= self.shaping * np.where(np.isfinite(nearest), nearest, 0.0)
        success = ~alive.any(axis=1)
        return rewards, success, {"captures": (~alive).sum(axis=1)}
