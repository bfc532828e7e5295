"""mpe2's scenarios by name, whichever version the installed mpe2 ships.

mpe2 1.2 renamed ``simple_spread_v3`` / ``simple_tag_v3`` to ``simple_spread_v4`` / ``simple_tag_v4`` (the v4 envs
differ only in defaults we do not use: rendering's ``dynamic_rescaling`` and ``terminate_on_success``'s last step).
Tested with mpe2 1.0.0, 1.1.1 and 1.2.0 (``pip install 'sb3-macd[mpe2]'``)::

    from sb3_macd.envs.mpe2_compat import mpe2_env
    env = joint_agents_v0(mpe2_env("simple_spread").parallel_env(N=3))
"""

from __future__ import annotations

import importlib
import pkgutil
import re
from types import ModuleType

from sb3_macd.extras import require


def mpe2_env(name: str) -> ModuleType:
    """The newest ``mpe2.<name>_vK`` module that the installed mpe2 has, e.g. ``mpe2_env("simple_tag")``."""
    mpe2 = require("mpe2", "mpe2")
    pattern = re.compile(rf"{re.escape(name)}_v(\d+)")
    names = [info.name for info in pkgutil.iter_modules(mpe2.__path__)]
    versions = [(int(m.group(1)), m.group(0)) for m in map(pattern.fullmatch, names) if m]
    if not versions:
        raise ValueError(f"mpe2 {mpe2.__version__} has no environment {name!r}; expected a name such as 'simple_spread'")
    return importlib.import_module(f"mpe2.{max(versions)[1]}")
