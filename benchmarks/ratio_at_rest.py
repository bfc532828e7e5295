"""PPO's ratio at unchanged weights: does the update see the policy the rollout acted with?

    python benchmarks/ratio_at_rest.py [--envs 16] [--steps 64] [--no-write] [MODEL.zip ...]

At the start of an update the weights are the rollout's, so every action's ratio ``pi_new / pi_old`` must be 1.
MACD-RL's policy is random beyond its actions: the CDN samples its edges (Gumbel noise) and its cognitions
(``mu + sigma * eps``, which the SCN reads, eq. 12). MACDPPO replays the rollout's edge noise in the update
(``store_edge_noise``, on since the filter study); the cognitions' ``eps`` is replayed only with
``store_cognition_noise=True``. Per model: a rollout of ``--steps`` steps in ``--envs`` teams of its own scenario
(validation seeds 500,000 + k), then each action's per-agent log-probability again in a training-mode pass (as
``MACDPPO.train`` makes it) with the edge noise replayed and the cognitions drawn afresh, and with both replayed.
The columns: the mean ``|log-ratio|`` and the share of agent-steps whose ratio is outside PPO's clip range
``[0.8, 1.2]`` already at rest (their gradient is cut, or pushed by noise). TRANSFER has no random input: its
ratio at rest is 1. Writes the "ratio_at_rest" section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np
import torch as th

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from results_md import benchmark_parser, machine, publish  # noqa: E402

from sb3_macd import make_vec_env  # noqa: E402
from sb3_macd.nn.cdn import CDNNoise  # noqa: E402
from sb3_macd.seeds import VALIDATION_SEED  # noqa: E402
from sb3_macd.training import load_saved_model  # noqa: E402

DEFAULT_MODELS = [
    "models/navigation_n6_macd.zip",
    "models/navigation_n15_macd.zip",
    "models/navigation_n20_macd.zip",
    "models/navigation_n15_transfer.zip",
    "models/wip/probe_starts/pp5v2_macd_s0.zip",
    "models/wip/probe_starts/pp7v2_macd_s0.zip",
]
CLIP = 0.2  # the configs' clip range


def log_ratios_at_rest(path: pathlib.Path, n_envs: int, steps: int) -> dict[str, np.ndarray]:
    """Per-agent log-ratios at the rollout's weights: ``"fresh cognitions"`` and ``"both replayed"``."""
    model, name, env_kwargs = load_saved_model(path)
    policy = model.policy
    env = make_vec_env(name, n_envs, seed=VALIDATION_SEED, **env_kwargs)
    cdn = getattr(policy.features_extractor, "cdn", None)
    out: dict[str, list[np.ndarray]] = {"fresh cognitions": [], "both replayed": []}
    obs = env.reset()
    for _ in range(steps):
        tensors = {key: th.as_tensor(value) for key, value in obs.items()}
        with th.no_grad():
            policy.set_training_mode(False)  # the rollout's pass, as SB3 collects
            distribution, _, _ = policy._run(tensors, deterministic=False)
            actions = distribution.get_actions()
            rollout = distribution.agent_log_prob(actions)
            noise = None if cdn is None else cdn.last_noise
            policy.set_training_mode(True)  # the update's pass
            for label, replay in (("fresh cognitions", None if noise is None else CDNNoise(noise.edges)),
                                  ("both replayed", noise)):  # fmt: skip
                again = policy.evaluate_actions_detailed(tensors, actions, noise=replay).agent_log_prob
                out[label].append((again - rollout).flatten().numpy())
        obs, _, _, _ = env.step(actions.numpy())
    return {label: np.concatenate(values) for label, values in out.items()}


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("models", nargs="*", default=DEFAULT_MODELS)
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=64)
    args = parser.parse_args()
    if args.envs < 1 or args.steps < 1:
        parser.error(f"--envs and --steps must be >= 1, got {args.envs} and {args.steps}")
    missing = [m for m in args.models if not (ROOT / m).is_file()]
    if missing:
        parser.error(f"no such model {missing[0]}")
    th.set_num_threads(1)
    th.manual_seed(0)
    lines = [
        "## PPO's ratio at unchanged weights (`benchmarks/ratio_at_rest.py`)",
        "",
        f"Per model: {args.envs} teams x {args.steps} steps of its own scenario (validation seeds "
        f"{VALIDATION_SEED:,} + k), torch seeded 0; each action's per-agent log-probability in the rollout's pass and "
        "again in a training-mode pass at the same weights. Replaying the edge noise alone is what the chains of "
        "the current design do (`store_edge_noise`); replaying the cognitions' noise too is "
        f"`store_cognition_noise=True`. {machine()}.",
        "",
        "| model | agent-steps | edges replayed, cognitions fresh: mean abs log-ratio | outside [0.8, 1.2] | "
        "both replayed: mean abs log-ratio | outside [0.8, 1.2] |",
        "|---|---|---|---|---|---|",
    ]
    for path in args.models:
        ratios = log_ratios_at_rest(ROOT / path, args.envs, args.steps)
        cells = []
        for label in ("fresh cognitions", "both replayed"):
            log_ratio = ratios[label]
            outside = np.abs(np.exp(log_ratio) - 1.0) > CLIP
            cells += [f"{np.abs(log_ratio).mean():.4f}", f"{100 * outside.mean():.2f}%"]
        lines.append(f"| `{path}` | {len(ratios['both replayed']):,} | " + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    publish("ratio_at_rest", lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
