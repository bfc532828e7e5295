"""Train MACD-RL (or a baseline): ``python train.py --help``."""

import sys

from sb3_macd.cli import train_main

if __name__ == "__main__":
    sys.exit(train_main())
