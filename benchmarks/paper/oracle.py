"""The best possible on navigation, beside Table I: a scripted controller with full information.

    python benchmarks/paper/oracle.py [--episodes 100] [--no-write]

At the first step every team solves the optimal agent-landmark assignment (Hungarian, on distances) with full
knowledge of every position; then each agent drives straight to its landmark: each step it takes the discrete
move whose next velocity (MPE's update: v(1 - damping) + accel dt) is closest to ``(landmark - position) /
(horizon dt)``, so it brakes on arrival. The horizon (steps to close the gap) is chosen on the validation seeds
(500,000 + k) among 1..5 at each N, then the controller runs on the evaluation seeds (1,000,000 + k) that the
tables use, with the same episodes as ``evaluate.py`` (env k of a batch on seed + k). Collisions between agents
are the environment's. Writes the "Navigation: the full-information limit" section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))  # results_md
from results_md import benchmark_parser, machine, publish  # noqa: E402
from scipy.optimize import linear_sum_assignment  # noqa: E402

from sb3_macd.envs import make_scenario  # noqa: E402
from sb3_macd.envs.world import ACTION_DIRECTIONS  # noqa: E402
from sb3_macd.evaluation import EVAL_SEED  # noqa: E402
from sb3_macd.training import VALIDATION_SEED  # noqa: E402

TEAMS = (6, 15, 20, 29)
#: paper Table I (success %, steps): MACD-RL, TRANSFER
PAPER = {6: ((100, 14.17), (100, 14.2)), 15: ((99, 15.13), (97, 17.18)), 20: ((99, 17.05), (98, 20.11)),
         29: ((98, 20.06), (96, 25.2))}  # fmt: skip


def drive(scenario, goals, horizon: int, callback=None) -> dict[str, float]:
    """Run every env of a reset ``scenario`` to its first episode's end, each agent driving to ``goals(scenario)``
    ``(B, N, 2)`` every step: the discrete move whose next velocity (MPE's update) is closest to closing the gap in
    ``horizon`` steps. Success (%), steps and reward, the tables' definitions. ``callback(scenario, running)``, if
    given, is called after every step (``running``: the envs whose first episode had not ended before it)."""
    w, n, episodes = scenario.world, scenario.n_agents, scenario.n_envs
    finished: dict[int, dict] = {}
    while len(finished) < episodes:
        wanted = (goals(scenario) - w.pos[:, :n]) / (horizon * w.dt)
        after = w.vel[:, :n, None] * (1.0 - w.damping) + ACTION_DIRECTIONS[None, None] * (scenario.agent_accel * w.dt)
        running = None if callback is None else np.array([b not in finished for b in range(episodes)])
        result = scenario.step(np.linalg.norm(after - wanted[:, :, None], axis=-1).argmin(axis=-1))
        if callback is not None:
            callback(scenario, running)
        for b in np.flatnonzero(result.terminated | result.truncated):
            finished.setdefault(int(b), result.infos[b])
    infos = [finished[b] for b in range(episodes)]
    return {
        "success": 100.0 * np.mean([i["success"] for i in infos]),
        "steps": float(np.mean([i["steps"] for i in infos])),
        "steps_std": float(np.std([i["steps"] for i in infos])),
        "reward": float(np.mean([i["mean_reward"] for i in infos])),
    }


def run(n_agents: int, episodes: int, seed: int, horizon: int, callback=None) -> dict[str, float]:
    """The full-information controller over ``episodes`` episodes (:func:`drive` to the first step's assignment)."""
    s = make_scenario("navigation", n_envs=episodes, seed=seed, n_agents=n_agents)
    s.reset()
    n = n_agents
    _, cost = s.offsets(None, slice(0, n), slice(n, 2 * n))
    targets = np.stack([linear_sum_assignment(c)[1] for c in cost])  # (B, N): landmark of each agent
    return drive(s, lambda sc: np.take_along_axis(sc.world.pos[:, n:], targets[..., None], axis=1), horizon, callback)


def choose_horizon(n_agents: int, episodes: int = 300) -> int:
    """The horizon (1..5) at ``n_agents`` with the highest success on validation episodes, then the fewest steps."""
    return min(range(1, 6), key=lambda h: (-(r := run(n_agents, episodes, VALIDATION_SEED, h))["success"], r["steps"]))


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    lines = [
        "## Navigation: the full-information limit (`benchmarks/paper/oracle.py`)",
        "",
        "A scripted controller that sees everything: the optimal assignment (Hungarian) at the first step, then "
        "straight to the landmark, braking on arrival (the horizon chosen on 300 validation episodes at each N). "
        f"{args.episodes} episodes on the evaluation seeds, the episodes `evaluate.py` runs; {machine()}. "
        "The paper's rows for comparison (its environment, not ours).",
        "",
        "| N | horizon | success % | steps | steps std | reward | paper MACD-RL success % / steps "
        "| paper TRANSFER success % / steps |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for n in TEAMS:
        horizon = choose_horizon(n)
        r = run(n, args.episodes, EVAL_SEED, horizon)
        (pm, ps), (tm, ts) = PAPER[n]
        lines.append(
            f"| {n} | {horizon} | {r['success']:.0f} | {r['steps']:.2f} | {r['steps_std']:.2f} | {r['reward']:.3f} "
            f"| {pm} / {ps} | {tm} / {ts} |"
        )
        print(lines[-1])
    publish("oracle", lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
