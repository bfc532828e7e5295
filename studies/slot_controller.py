"""What an agent can do with what it sees: a scripted, decentralised navigation controller, slot by slot.

    python studies/slot_controller.py [--episodes 100] [--no-write] [--check]

No learning and no communication. Every step, each agent solves the optimal assignment (Hungarian, on
distances) between itself plus the agents it sees and the landmarks it sees, all in its own frame, as an
observation with ``K`` slots per kind shows them (the ``K`` nearest within detection range 1.0; "all in range":
every entity within range, what the current design observes). It drives to the landmark the assignment gives
it, braking on arrival as ``benchmarks/paper/oracle.py`` does; an agent left without a landmark explores by a rule.
The horizon (1..4 steps) and the exploring rule ("spread": away from the agents it sees; "center": towards the
arena's centre) are chosen per N on the validation seeds (500,000 + k) with every entity in range, then every
K runs on the evaluation seeds (1,000,000 + k), the episodes ``evaluate.py`` runs. The full-information
controller of ``benchmarks/paper/oracle.py`` is the ceiling.

Writes the "slot_controller" section of benchmarks/RESULTS.md (``--check``: fails if the section differs).
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np
from scipy.optimize import linear_sum_assignment

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "benchmarks" / "paper"))
from oracle import drive  # noqa: E402
from results_md import benchmark_parser, publish  # noqa: E402

from sb3_macd.envs import make_scenario  # noqa: E402
from sb3_macd.seeds import EVAL_SEED, VALIDATION_SEED  # noqa: E402

TEAMS = (6, 15, 20, 29)
SLOTS = (4, 8, 16, None)  # None: every entity within detection range
EXPLORE = ("spread", "center")


def nearest(dist: np.ndarray, visible: np.ndarray, k: int | None) -> np.ndarray:
    """Indices of the ``k`` nearest visible entities (all visible ones when ``k`` is None), closest first."""
    order = np.flatnonzero(visible)
    order = order[np.argsort(dist[order], kind="stable")]
    return order if k is None else order[:k]


def goals(s, k: int | None, explore: str) -> np.ndarray:
    """Each agent's target position ``(B, N, 2)`` from what its ``k`` slots show."""
    w, n, r = s.world, s.n_agents, s.detection_range
    agents, landmarks = w.pos[:, :n], w.pos[:, n:]
    d_aa = np.linalg.norm(agents[:, :, None] - agents[:, None], axis=-1)  # (B, N, N)
    d_al = np.linalg.norm(agents[:, :, None] - landmarks[:, None], axis=-1)  # (B, N, M)
    target = np.empty_like(agents)
    for b in range(agents.shape[0]):
        for i in range(n):
            seen_agents = nearest(d_aa[b, i], (d_aa[b, i] <= r) & (np.arange(n) != i), k)
            seen_landmarks = nearest(d_al[b, i], d_al[b, i] <= r, k)
            team = np.concatenate([[i], seen_agents])
            if len(seen_landmarks):
                cost = np.linalg.norm(agents[b, team][:, None] - landmarks[b, seen_landmarks][None], axis=-1)
                rows, cols = linear_sum_assignment(cost)
                mine = cols[rows == 0]
                if len(mine):
                    target[b, i] = landmarks[b, seen_landmarks[mine[0]]]
                    continue
            if explore == "spread" and len(seen_agents):
                away = agents[b, i] - agents[b, seen_agents].mean(axis=0)
                target[b, i] = agents[b, i] + r * away / max(np.linalg.norm(away), 1e-6)
            else:  # towards the centre, where the arena's landmarks are nearest on average
                target[b, i] = 0.0
    return target


def run(n_agents: int, episodes: int, seed: int, k: int | None, horizon: int, explore: str, callback=None) -> dict[str, float]:
    """Success (%), steps and reward (the tables' definitions) over ``episodes`` episodes."""
    s = make_scenario("navigation", n_envs=episodes, seed=seed, n_agents=n_agents)
    s.reset()
    return drive(s, lambda scenario: goals(scenario, k, explore), horizon, callback)


def choose(n_agents: int, episodes: int = 100) -> tuple[int, str]:
    """The horizon and exploring rule at ``n_agents``, chosen on validation episodes with every entity in range:
    the highest success, then the fewest steps."""
    choices = [(h, e) for h in range(1, 5) for e in EXPLORE]
    scored = {c: run(n_agents, episodes, VALIDATION_SEED, None, *c) for c in choices}
    return min(choices, key=lambda c: (-scored[c]["success"], scored[c]["steps"]))


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    label = {None: "all in range"}
    lines = [
        "## What an agent can do with what it sees: a scripted decentralised controller (`studies/slot_controller.py`)",
        "",
        "No learning, no communication: each step every agent assigns landmarks (Hungarian) among itself and the "
        "agents it sees, over the landmarks it sees, with K slots per kind (the K nearest within detection range "
        "1.0) or every entity in range, then drives to its own (braking on arrival); an agent left without a "
        "landmark explores. Horizon and exploring rule chosen per N on 100 validation episodes with every entity "
        f"in range; then {args.episodes} evaluation episodes per K (seeds 1,000,000 + k, as `evaluate.py`). "
        "Deterministic (no randomness but the episodes' seeds). Success % / steps; the full-information "
        "controller (`benchmarks/paper/oracle.py`) succeeds 100% at every N.",
        "",
        "| N | horizon, exploring | " + " | ".join(f"K = {label.get(k, k)}" for k in SLOTS) + " |",
        "|---|---|" + "---|" * len(SLOTS),
    ]
    for n in TEAMS:
        horizon, explore = choose(n)
        cells = [run(n, args.episodes, EVAL_SEED, k, horizon, explore) for k in SLOTS]
        lines.append(
            f"| {n} | {horizon}, {explore} | " + " | ".join(f"{c['success']:.0f} / {c['steps']:.1f}" for c in cells) + " |"
        )
        print(lines[-1], flush=True)
    publish("slot_controller", lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
