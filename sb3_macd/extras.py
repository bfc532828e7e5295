"""Optional dependencies, installed as extras so that ``pip install sb3-macd`` stays light.

A missing one raises :class:`MissingExtraError` with one line that names the extra to install; the command lines
print that line instead of a traceback.
"""

from __future__ import annotations

import importlib
from types import ModuleType

#: extra -> (the distributions it adds, what needs it)
EXTRAS = {
    "sweep": ("ray[tune], optuna", "experiment grids and hyperparameter search (train.py --sweep / --tune)"),
    "viz": ("matplotlib, imageio, imageio-ffmpeg", "plots and videos (evaluate.py --plot / --attention / --render)"),
    "zoo": ("rl_zoo3", "the rl-zoo3 route (python -m sb3_macd.zoo)"),
    "mpe2": ("mpe2", "the mpe2 scenarios (sb3_macd.envs.mpe2_compat)"),
    "supersuit": ("supersuit", "SuperSuit's wrappers (tests/test_supersuit.py)"),
    "peer": ("benchmarl, vmas, torchrl, torch-geometric", "the BenchMARL peer benchmark (benchmarks/peer.py)"),
}


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message names the extra that installs it."""


def require(module: str, extra: str) -> ModuleType:
    """Import ``module`` (e.g. ``"ray.tune"``), or raise :class:`MissingExtraError` naming ``extra``."""
    try:
        return importlib.import_module(module)
    except ImportError as error:
        if error.name is None or not module.startswith(error.name.split(".")[0]):
            raise  # the module is there but broken: show the real error
        packages, purpose = EXTRAS[extra]
        raise MissingExtraError(
            f"{purpose} needs {packages} (no module {error.name!r}): pip install 'sb3-macd[{extra}]'"
        ) from None
