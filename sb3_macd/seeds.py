"""Seeds with one job each: training, validation (every choice) and evaluation (reporting only).

Training env ``b`` of a run with seed ``s`` plays seed ``s + b``; validation episode ``k`` plays
``VALIDATION_SEED + k``; evaluation episode ``k`` plays ``EVAL_SEED + k``. The three ranges never meet, and
the helpers below refuse what would make them meet: a training seed that reaches the validation range, and a
choice (a checkpoint, a setting, a recipe, a chain's start, a filter, a prey) made on evaluation seeds.
"""

from __future__ import annotations

VALIDATION_SEED = 500_000
EVAL_SEED = 1_000_000
#: what a MACD-RL model acting deterministically does with its edges there (``run_episodes(edges=...)``)
EDGE_RULES = ("argmax", "sample")


def check_training_seed(seed: int, n_envs: int) -> None:
    """Training seeds ``seed .. seed + n_envs - 1`` must lie below the validation range."""
    if int(seed) < 0 or int(seed) + int(n_envs) > VALIDATION_SEED:
        raise ValueError(
            f"training seed {seed} with {n_envs} envs plays seeds up to {int(seed) + int(n_envs) - 1}: training seeds "
            f"must lie in 0..{VALIDATION_SEED - 1} (validation and evaluation episodes use the seeds above)"
        )


def check_selection_seed(seed: int, episodes: int) -> None:
    """A choice is made on validation episodes ``seed .. seed + episodes - 1``, all within the validation range."""
    if not VALIDATION_SEED <= int(seed) or int(seed) + int(episodes) > EVAL_SEED:
        raise ValueError(
            f"choices are made on validation seeds {VALIDATION_SEED}..{EVAL_SEED - 1}, got episodes on seeds "
            f"{seed}..{int(seed) + int(episodes) - 1}: evaluation seeds report results, they never choose"
        )
