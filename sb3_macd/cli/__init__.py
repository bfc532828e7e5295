"""Command lines behind ``train.py`` / ``sb3-macd-train`` and ``evaluate.py`` / ``sb3-macd-evaluate``.

The entry points parse first and load the library after, so that ``--help`` and ``--version`` need no torch.
"""

from sb3_macd.cli.common import (
    EVALUATE_SWEEP_FLAGS,
    GRID_FLAGS,
    REQUIRES,
    TRAIN_MODES,
    OneLineErrorParser,
    refuse_unused,
)
from sb3_macd.cli.parsers import evaluate_parser, train_parser


def train_main(argv: list[str] | None = None) -> int:
    """``train.py``: one run, or a grid (``--sweep``) or a search (``--tune``) on Ray."""
    parser = train_parser()
    args = parser.parse_args(argv)
    from sb3_macd.cli.train import run_train

    return run_train(parser, args)


def evaluate_main(argv: list[str] | None = None) -> int:
    """``evaluate.py``: the paper's tables of model zips or of a sweep, with pictures."""
    parser = evaluate_parser()
    args = parser.parse_args(argv)
    from sb3_macd.cli.evaluate import run_evaluate

    return run_evaluate(parser, args)


__all__ = [
    "EVALUATE_SWEEP_FLAGS", "GRID_FLAGS", "REQUIRES", "TRAIN_MODES", "OneLineErrorParser", "evaluate_main",
    "evaluate_parser", "refuse_unused", "train_main", "train_parser",
]  # fmt: skip
