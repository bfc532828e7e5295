"""Command lines behind ``train.py`` / ``sb3-macd-train`` and ``evaluate.py`` / ``sb3-macd-evaluate``."""

from sb3_macd.cli.common import (
    EVALUATE_SWEEP_FLAGS,
    GRID_FLAGS,
    REQUIRES,
    TRAIN_MODES,
    OneLineErrorParser,
    refuse_unused,
)
from sb3_macd.cli.evaluate import evaluate_main, evaluate_parser
from sb3_macd.cli.train import train_main, train_parser

__all__ = [
    "EVALUATE_SWEEP_FLAGS", "GRID_FLAGS", "REQUIRES", "TRAIN_MODES", "OneLineErrorParser", "evaluate_main",
    "evaluate_parser", "refuse_unused", "train_main", "train_parser",
]  # fmt: skip
