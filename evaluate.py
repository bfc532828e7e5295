"""Evaluate models and print the paper's success / steps / reward table: ``python evaluate.py --help``."""

import sys

from sb3_macd.cli import evaluate_main

if __name__ == "__main__":
    sys.exit(evaluate_main())
