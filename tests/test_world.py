"""Physics of the batched world against the real mpe2 package, on equal states and actions."""

import numpy as np
import pytest

from sb3_macd.envs.mpe2_compat import mpe2_env
from sb3_macd.envs.world import BatchedWorld

simple_spread, simple_tag = mpe2_env("simple_spread"), mpe2_env("simple_tag")  # v3 before mpe2 1.2, v4 since


def world_like(mpe_world, n_envs=1):
    ents = mpe_world.entities
    return BatchedWorld(
        n_envs,
        size=np.array([e.size for e in ents]),
        movable=np.array([e.movable for e in ents]),
        collide=np.array([e.collide for e in ents]),
        accel=np.array([(e.accel if e.accel is not None else 5.0) if e.movable else 0.0 for e in ents]),
        max_speed=np.array([e.max_speed if e.max_speed is not None else np.inf for e in ents]),
    )


def run_both(mpe_env, positions, velocities, actions_per_step):
    """Step mpe2 and our world from the same state with the same actions; return both trajectories."""
    raw = mpe_env.unwrapped
    mpe_world = raw.world
    ours = world_like(mpe_world)
    for e, p, v in zip(mpe_world.entities, positions, velocities):
        e.state.p_pos = np.array(p, dtype=np.float64)
        e.state.p_vel = np.array(v, dtype=np.float64)
    ours.pos[0] = positions
    ours.vel[0] = velocities
    names = mpe_env.agents
    acting = np.flatnonzero(ours.movable)
    theirs_traj, ours_traj = [], []
    for actions in actions_per_step:
        mpe_env.step({a: int(actions[i]) for i, a in enumerate(names)})
        theirs_traj.append(np.array([[e.state.p_pos, e.state.p_vel] for e in mpe_world.entities]))
        control = np.zeros_like(ours.pos)
        control[0, acting] = BatchedWorld.control_force(np.asarray(actions)[None], ours.accel[acting])
        ours.step(control)
        ours_traj.append(np.stack([ours.pos[0], ours.vel[0]], axis=1))
    return np.array(theirs_traj), np.array(ours_traj)


def test_collisions_match_mpe2_simple_spread():
    env = simple_spread.parallel_env(N=4, max_cycles=100)
    env.reset(seed=0)
    # Agents (size 0.15 in mpe2) start overlapping in pairs and drive into each other.
    pos = np.array([[0.0, 0.0], [0.2, 0.05], [-0.5, 0.5], [-0.35, 0.45], [0.9, 0.9], [-0.9, -0.9], [0.5, -0.5], [0.0, 0.8]])
    vel = np.array([[0.3, 0.0], [-0.3, 0.1], [0.0, 0.0], [0.1, -0.2], [0, 0], [0, 0], [0, 0], [0, 0]])
    rng = np.random.default_rng(0)
    actions = [[2, 1, 2, 1]] * 5 + [list(rng.integers(0, 5, 4)) for _ in range(15)]
    theirs, ours = run_both(env, pos, vel, actions)
    assert np.abs(theirs[0, :4, 1] - vel[:4]).max() > 0.1, "contacts must change the velocities"
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)


def test_bodies_obstacles_and_speed_limits_match_mpe2_simple_tag():
    env = simple_tag.parallel_env(num_good=1, num_adversaries=3, num_obstacles=2, max_cycles=100)
    env.reset(seed=1)
    # 3 predators, 1 prey, 2 obstacles; a predator starts inside an obstacle, the prey touches a predator.
    pos = np.array([[0.0, 0.0], [0.5, 0.5], [-0.5, 0.3], [0.1, 0.05], [0.55, 0.4], [-0.8, -0.8]])
    vel = np.zeros_like(pos)
    actions = [[2, 3, 4, 1]] * 25  # long enough to hit max_speed (1.0 predators, 1.3 prey)
    theirs, ours = run_both(env, pos, vel, actions)
    speeds = np.linalg.norm(theirs[:, :4, 1], axis=-1)
    assert speeds[:, :3].max() == pytest.approx(1.0), "the predators' speed limit must be reached"
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)


def test_integration_order_is_position_first():
    w = BatchedWorld(1, size=[0.05], movable=[True], collide=[False], accel=[5.0], max_speed=[np.inf])
    w.vel[0, 0] = [1.0, 0.0]
    w.step(BatchedWorld.control_force(np.array([[2]]), w.accel))
    np.testing.assert_allclose(w.pos[0, 0], [0.1, 0.0])  # moved with the old velocity
    np.testing.assert_allclose(w.vel[0, 0], [0.75 + 0.5, 0.0])  # then damped and accelerated


def test_batched_envs_are_independent():
    args = dict(size=[0.1, 0.1], movable=[True, True], collide=[True, True], accel=[5.0, 5.0], max_speed=[np.inf, np.inf])
    big, small = BatchedWorld(3, **args), BatchedWorld(1, **args)
    big.pos[:] = [[0, 0], [0.15, 0]]
    big.pos[1] = [[0, 0], [1.0, 0]]
    small.pos[0] = big.pos[0]
    big.step(np.zeros_like(big.pos))
    small.step(np.zeros_like(small.pos))
    np.testing.assert_array_equal(big.pos[0], small.pos[0])
    np.testing.assert_array_equal(big.vel[0], small.vel[0])
    np.testing.assert_array_equal(big.vel[1], 0.0)  # far apart: no contact in env 1


def test_bad_world_arguments_raise():
    with pytest.raises(ValueError, match="movable must have shape"):
        BatchedWorld(1, size=[0.1, 0.1], movable=[True], collide=[True, True], accel=[1, 1], max_speed=[1, 1])
