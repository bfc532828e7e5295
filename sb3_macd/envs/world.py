"""Batched particle physics: ``B`` independent MPE worlds stepped in one numpy call.

The rules are MPE's (``mpe2._mpe_utils.core.World``): dt 0.1, damping 0.25, soft contact force
``contact_force * delta / dist * k * log(1 + exp(-(dist - dist_min) / k))`` with margin ``k = 1e-3``,
unit mass, speed clamped to ``max_speed``. Integration follows **mpe2** (the newer generation):
positions move with the old velocity first, then the velocity is damped and accelerated::

    p <- p + v * dt
    v <- v * (1 - damping) + F / m * dt
    v <- v * min(1, max_speed / |v|)

Every array carries a leading batch axis ``B``; all pairs of colliding entities are handled at once
over ``(B, C, C)``, with no Python loop over entities or pairs.
"""

from __future__ import annotations

import numpy as np

# Pairs further apart than this many contact margins exert a force below 1e-20 (exp(-46)); skipping
# them changes no float64 result that has a velocity of any practical size.
_FAR_CONTACT = 46.0


def pairwise_distance(a: np.ndarray, b: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
    """Offsets ``b_j - a_i`` as an (x, y) pair of ``(B, n, m)`` arrays, and distances ``(B, n, m)``.

    x and y are kept as separate planes: contiguous ``(B, n, m)`` arithmetic is several times faster
    in numpy than arrays with a trailing axis of 2.
    """
    dx = b[:, None, :, 0] - a[:, :, None, 0]
    dy = b[:, None, :, 1] - a[:, :, None, 1]
    return (dx, dy), np.sqrt(dx * dx + dy * dy)


class BatchedWorld:
    """State and physics of ``n_envs`` particle worlds with the same set of entities.

    :param n_envs: number of independent worlds ``B``
    :param size: radius of each entity, shape ``(E,)``
    :param movable: whether each entity moves, shape ``(E,)``
    :param collide: whether each entity takes part in contacts, shape ``(E,)``
    :param accel: control sensitivity (MPE's ``accel``, 5.0 where MPE has ``None``), shape ``(E,)``
    :param max_speed: speed limit, ``inf`` for none, shape ``(E,)``
    :param mass: mass of each entity, shape ``(E,)`` (MPE: 1.0)
    """

    dt = 0.1
    damping = 0.25
    contact_force = 1e2
    contact_margin = 1e-3

    def __init__(
        self,
        n_envs: int,
        size: np.ndarray,
        movable: np.ndarray,
        collide: np.ndarray,
        accel: np.ndarray,
        max_speed: np.ndarray,
        mass: np.ndarray | None = None,
    ) -> None:
        self.n_envs = int(n_envs)
        self.size = np.asarray(size, dtype=np.float64)
        self.n_entities = len(self.size)
        self.movable = np.asarray(movable, dtype=bool)
        self.collide = np.asarray(collide, dtype=bool)
        self.accel = np.asarray(accel, dtype=np.float64)
        self.max_speed = np.asarray(max_speed, dtype=np.float64)
        self.mass = np.ones(self.n_entities) if mass is None else np.asarray(mass, dtype=np.float64)
        for name in ("movable", "collide", "accel", "max_speed", "mass"):
            if getattr(self, name).shape != (self.n_entities,):
                raise ValueError(f"{name} must have shape ({self.n_entities},), got {getattr(self, name).shape}")
        self.colliders = np.flatnonzero(self.collide)
        self._collider_dist_min = self.size[self.colliders, None] + self.size[None, self.colliders]
        self.pos = np.zeros((self.n_envs, self.n_entities, 2))
        self.vel = np.zeros((self.n_envs, self.n_entities, 2))
        # An inactive entity (a captured prey) has left the world: no contacts, no motion.
        self.active = np.ones((self.n_envs, self.n_entities), dtype=bool)

    @staticmethod
    def control_force(actions: np.ndarray, accel: np.ndarray) -> np.ndarray:
        """MPE's discrete controls: 0 no-op, 1 -x, 2 +x, 3 -y, 4 +y, scaled by ``accel``.

        :param actions: integer actions, shape ``(B, A)``
        :param accel: sensitivity of each of the ``A`` acting entities, shape ``(A,)``
        :return: force, shape ``(B, A, 2)``
        """
        return ACTION_DIRECTIONS[actions] * accel[:, None]

    def contact_forces(self) -> np.ndarray:
        """Soft contact force on every entity from every other colliding entity, shape ``(B, E, 2)``."""
        forces = np.zeros_like(self.pos)
        c = self.colliders
        if len(c) < 2:
            return forces
        delta, dist = pairwise_distance(self.pos[:, c], self.pos[:, c])  # delta: from i to j
        scaled_gap = (dist - self._collider_dist_min) / self.contact_margin
        act = self.active[:, c]
        near = (scaled_gap < _FAR_CONTACT) & act[:, :, None] & act[:, None, :]
        near[:, np.arange(len(c)), np.arange(len(c))] = False
        if not near.any():
            return forces
        b, i, j = np.nonzero(near)
        penetration = np.logaddexp(0.0, -scaled_gap[b, i, j]) * self.contact_margin
        # Force on i pushes it away from j: along p_i - p_j = -delta.
        offset = np.stack((delta[0][b, i, j], delta[1][b, i, j]), axis=-1)
        pair_force = -self.contact_force * offset / dist[b, i, j, None] * penetration[:, None]
        collider_forces = np.zeros((self.n_envs, len(c), 2))
        np.add.at(collider_forces, (b, i), pair_force)
        forces[:, c] = collider_forces
        return forces

    def step(self, control: np.ndarray) -> None:
        """Advance every world by one ``dt``.

        :param control: control force on every entity, shape ``(B, E, 2)`` (zero for non-actors)
        """
        force = control + self.contact_forces()
        moving = self.movable[None, :] & self.active
        pos = self.pos + self.vel * self.dt
        vel = self.vel * (1.0 - self.damping) + force / self.mass[None, :, None] * self.dt
        speed = np.sqrt(np.einsum("bek,bek->be", vel, vel))
        limit = self.max_speed[None, :]
        too_fast = speed > limit
        if too_fast.any():  # as MPE: v / |v| * max_speed
            safe_speed = np.where(too_fast, speed, 1.0)[..., None]
            safe_limit = np.where(too_fast, limit, 1.0)[..., None]
            vel = np.where(too_fast[..., None], vel / safe_speed * safe_limit, vel)
        self.pos = np.where(moving[..., None], pos, self.pos)
        self.vel = np.where(moving[..., None], vel, self.vel)


ACTION_DIRECTIONS = np.array([[0.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
N_ACTIONS = len(ACTION_DIRECTIONS)
