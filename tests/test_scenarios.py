"""Scenario rules: observations, communication, rewards, success, capture, truncation, seeding."""

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from sb3_macd.envs import Navigation, PredatorPrey, make_scenario


def place(scenario, positions, velocities=None):
    scenario.world.pos[0] = positions
    scenario.world.vel[0] = 0.0 if velocities is None else velocities
    scenario._geometry.clear()


def test_observation_width_does_not_depend_on_team_size():
    widths = {Navigation(n_agents=n).obs_dim for n in (1, 6, 15, 20, 29)}
    assert widths == {4 + 5 * 32 + 3 * 32}  # 32 slots per kind: everything in range up to N = 32
    assert Navigation(n_agents=6, k_agents=4, k_landmarks=4).obs_dim == 4 + 5 * 4 + 3 * 4  # the first design
    widths = {PredatorPrey(n_predators=p, n_preys=q).obs_dim for p, q in ((3, 1), (5, 2), (7, 2), (7, 4))}
    assert len(widths) == 1


def test_navigation_observation_nearest_visible_first_zero_padded():
    s = Navigation(n_agents=3, k_agents=2, k_landmarks=2, detection_range=1.0)
    s.reset()
    agents = [[0.0, 0.0], [0.5, 0.0], [0.0, 0.9]]
    landmarks = [[0.0, -0.3], [2.0, 2.0], [-0.6, 0.0]]
    place(s, agents + landmarks, [[0.1, 0.2], [0.3, 0.0], [0.0, -0.1]] + [[0, 0]] * 3)
    o = s.observe()[0, 0]
    np.testing.assert_allclose(o[:4], [0.1, 0.2, 0.0, 0.0])  # own velocity, own position
    # neighbours: agent 1 (0.5 away) then agent 2 (0.9 away); relative position, relative velocity, flag
    np.testing.assert_allclose(o[4:9], [0.5, 0.0, 0.2, -0.2, 1.0], atol=1e-6)
    np.testing.assert_allclose(o[9:14], [0.0, 0.9, -0.1, -0.3, 1.0], atol=1e-6)
    # landmarks: nearest (0.3 away) then (0.6 away); the far one is not visible
    np.testing.assert_allclose(o[14:17], [0.0, -0.3, 1.0], atol=1e-6)
    np.testing.assert_allclose(o[17:20], [-0.6, 0.0, 1.0], atol=1e-6)
    # agent 2 sees agent 0 (0.9) but not agent 1 (1.03): second slot is padding
    o2 = s.observe()[0, 2]
    np.testing.assert_allclose(o2[4:9], [0.0, -0.9, 0.1, 0.3, 1.0], atol=1e-6)
    np.testing.assert_array_equal(o2[9:14], 0.0)


@pytest.mark.parametrize("n_agents, slots", [(29, 32), (12, 5)])
def test_every_slot_matches_a_per_agent_reference(n_agents, slots):
    """The batched gather against a loop over envs and agents: nearest first, features, flags, zero padding."""
    s = Navigation(n_envs=3, n_agents=n_agents, k_agents=slots, k_landmarks=slots, seed=5)
    s.reset()
    s.world.vel[:] = np.random.default_rng(0).normal(size=s.world.vel.shape)
    s._geometry.clear()
    obs = s.observe()
    pos, vel = s.world.pos, s.world.vel
    for b in range(3):
        for i in range(n_agents):
            expected = [vel[b, i], pos[b, i]]
            for kind, width in ((range(n_agents), 5), (range(n_agents, 2 * n_agents), 3)):
                seen = [j for j in kind if j != i and np.linalg.norm(pos[b, j] - pos[b, i]) <= 1.0]
                seen.sort(key=lambda j: np.linalg.norm(pos[b, j] - pos[b, i]))
                block = np.zeros((slots, width))
                for slot, j in enumerate(seen[:slots]):
                    relative_velocity = list(vel[b, j] - vel[b, i]) if width == 5 else []
                    block[slot] = [*(pos[b, j] - pos[b, i]), *relative_velocity, 1.0]
                expected.append(block.ravel())
            np.testing.assert_allclose(obs[b, i], np.concatenate(expected), atol=1e-6)


def test_communication_is_symmetric_within_range_no_self():
    s = Navigation(n_agents=3, comm_range=1.5)
    s.reset()
    place(s, [[0, 0], [1.4, 0], [0, 1.6], [0, 0], [0, 0], [0, 0]])
    np.testing.assert_array_equal(s.communication()[0], [[0, 1, 0], [1, 0, 0], [0, 0, 0]])


def test_navigation_reward_is_minus_mean_optimal_matching_and_success_terminates():
    s = Navigation(n_agents=3, max_steps=50)
    s.reset()
    agents = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    landmarks = np.array([[0.95, 0.0], [0.0, 0.3], [0.0, 1.05]])
    place(s, np.concatenate([agents, landmarks]))
    result = s.step(np.zeros((1, 3), dtype=int))
    cost = np.linalg.norm(agents[:, None] - landmarks[None], axis=-1)
    r, c = linear_sum_assignment(cost)
    np.testing.assert_allclose(result.rewards[0], -cost[r, c].mean())
    assert not result.terminated[0] and not result.truncated[0]
    place(s, np.concatenate([landmarks + [[0.05, 0.0], [0.0, 0.08], [0.0, -0.02]], landmarks]))
    result = s.step(np.zeros((1, 3), dtype=int))
    assert result.terminated[0] and not result.truncated[0]
    info = result.infos[0]
    assert info["success"] is True and info["steps"] == 2
    np.testing.assert_allclose(info["mean_reward"], info["agent_rewards"].mean() / 2)


def test_time_limit_truncates_not_terminates():
    s = Navigation(n_agents=2, max_steps=3, seed=0)
    s.reset()
    place(s, [[-1, -1], [-1, -0.9], [1, 1], [0.9, 1]])
    for _t in range(3):
        result = s.step(np.zeros((1, 2), dtype=int))
        assert not result.terminated[0]
    assert result.truncated[0] and result.infos[0]["success"] is False and result.infos[0]["steps"] == 3


def test_capture_removes_prey_rewards_predator_and_success_when_all_caught():
    s = PredatorPrey(n_predators=2, n_preys=2, n_obstacles=0, shaping=0.0, prey_noise=0.0, seed=0)
    s.reset()
    # predator 0 touches prey 0 (0.1 < 0.075 + 0.05); predator 1 is far from prey 1
    place(s, [[0.0, 0.0], [-0.8, -0.8], [0.1, 0.0], [0.8, 0.8]])
    result = s.step(np.zeros((1, 2), dtype=int))
    np.testing.assert_allclose(result.rewards[0], [10.0, 0.0])
    np.testing.assert_array_equal(s.prey_alive[0], [False, True])
    assert not result.terminated[0]
    # a captured prey is invisible: predator 0's prey slots now show only prey 1 when in range
    s.world.pos[0, 1] = s.world.pos[0, 3] + [0.1, 0.0]
    s._geometry.clear()
    result = s.step(np.zeros((1, 2), dtype=int))
    assert result.rewards[0, 1] == 10.0
    assert result.terminated[0] and result.infos[0]["success"] and result.infos[0]["captures"] == 2


def test_predator_shaping_reward_is_distance_to_nearest_remaining_prey():
    s = PredatorPrey(n_predators=1, n_preys=2, n_obstacles=0, shaping=0.1, prey_noise=0.0)
    s.reset()
    place(s, [[0.0, 0.0], [0.6, 0.0], [0.0, -0.9]])
    s.world.movable[:] = False  # freeze everything so the distances are the placed ones
    result = s.step(np.zeros((1, 1), dtype=int))
    np.testing.assert_allclose(result.rewards[0, 0], -0.1 * 0.6)


def test_preys_flee_visible_predators_and_stay_in_arena():
    s = PredatorPrey(n_predators=1, n_preys=1, n_obstacles=0, prey_noise=0.0)
    s.reset()
    place(s, [[0.0, 0.0], [0.3, 0.0]])
    assert s.prey_actions()[0, 0] == 2  # +x, away from the predator
    place(s, [[0.5, 0.0], [0.98, 0.0]])
    assert s.prey_actions()[0, 0] != 2  # the border pushes back harder than the predator pushes out


def test_the_evading_prey_runs_for_the_gap_between_predators():
    s = PredatorPrey(n_predators=2, n_preys=1, n_obstacles=0, prey_noise=0.0, prey_policy="evade")
    s.reset()
    place(s, [[0.3, 0.0], [0.0, 0.3], [0.0, 0.0]])  # hunters on +x and +y
    assert s.prey_actions()[0, 0] in (1, 3)  # -x or -y, both away from the nearest hunter
    place(s, [[0.3, 0.2], [0.3, -0.2], [0.0, 0.0]])  # hunters ahead-left and ahead-right of +x
    assert s.prey_actions()[0, 0] == 1  # -x: straight back, away from both
    place(s, [[-0.25, 0.0], [0.25, 0.0], [0.0, 0.0]])  # hunters on both sides along x: escape along y
    assert s.prey_actions()[0, 0] in (3, 4)
    place(s, [[0.0, 0.0], [0.3, 0.0], [0.75, 0.0]])  # cornered against the +x border: not out of the arena
    assert s.prey_actions()[0, 0] != 2


def test_the_evading_prey_is_harder_to_catch_than_the_fleeing_one():
    steps = {}
    for policy in ("flee", "evade"):
        s = make_scenario("predator_prey", n_envs=64, seed=0, n_predators=3, n_preys=1, prey_policy=policy, max_steps=60)
        s.reset()
        caught = np.zeros(64, dtype=bool)
        for _ in range(60):  # a chasing heuristic: every predator moves straight at the prey
            delta = s.world.pos[:, 3:4] - s.world.pos[:, :3]
            actions = np.where(np.abs(delta[..., 0]) > np.abs(delta[..., 1]), 1 + (delta[..., 0] > 0), 3 + (delta[..., 1] > 0))
            caught |= s.step(actions).terminated
        steps[policy] = caught.mean()
    assert steps["evade"] < steps["flee"]


def test_equal_seeds_equal_trajectories_and_env_b_uses_seed_plus_b():
    def rollout(n_envs, seed):
        s = make_scenario("predator_prey", n_envs=n_envs, seed=seed, n_predators=3, n_preys=2)
        obs = [s.reset()]
        rng = np.random.default_rng(123)
        for _ in range(20):
            obs.append(s.step(rng.integers(0, 5, (n_envs, 3))).obs)
        return np.array(obs)

    a, b = rollout(4, 7), rollout(4, 7)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[:, 0], a[:, 1])
    single = make_scenario("predator_prey", n_envs=1, seed=8, n_predators=3, n_preys=2)
    np.testing.assert_array_equal(single.reset()[0], a[0, 1])


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: make_scenario("spread"), "unknown scenario"),
        (lambda: make_scenario("navigation", n_agents=0), "n_agents must be >= 1"),
        (lambda: make_scenario("navigation", n_predators=3), "takes no argument"),
        (lambda: make_scenario("predator_prey", n_preys=0), "n_preys must be >= 1"),
        (lambda: make_scenario("navigation", comm_range=-1.0), "comm_range must be > 0"),
        (lambda: make_scenario("predator_prey", prey_policy="hide"), "prey_policy must be 'flee' or 'evade'"),
    ],
)
def test_bad_scenario_arguments_raise_value_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_bad_actions_raise_value_error():
    s = Navigation(n_envs=2, n_agents=3)
    s.reset()
    with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
        s.step(np.zeros((2, 4), dtype=int))
    with pytest.raises(ValueError, match="0..4"):
        s.step(np.full((2, 3), 5))
    with pytest.raises(ValueError, match="0..4"):
        s.step(np.full((2, 3), -1))
    with pytest.raises(ValueError, match="integers"):
        s.step(np.full((2, 3), 0.5))
