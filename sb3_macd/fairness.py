"""The same recipe for every method: what two configs may differ in when their models are compared.

MACD-RL, TRANSFER and the no-communication baseline are compared only when they were trained with the same
config but for each method's own settings (the filter's and the VAE's, which the others do not have), and with
the same budget. ``tools/ship.py`` refuses a pair that breaks this.
"""

from __future__ import annotations

from typing import Any

from sb3_macd.methods import OWN_ALGO_SETTINGS, OWN_POLICY_SETTINGS
from sb3_macd.training.config import DEFAULTS

#: settings that some method reads alone (MACD-RL's filter and VAE): the only ones two methods' configs may differ in
METHOD_POLICY_SETTINGS, METHOD_ALGO_SETTINGS = OWN_POLICY_SETTINGS, OWN_ALGO_SETTINGS


def recipe_differences(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """The settings in which configs ``a`` and ``b`` differ, other than the method and its own settings
    (``"algo_kwargs.n_epochs: 4 != 10"``, ...); empty when they are one recipe. A setting a config does not name
    reads as its default (the config was written before the package gained it)."""
    out = []
    for key in sorted(set(a) | set(b)):
        if key == "method":
            continue
        va, vb = a.get(key, DEFAULTS.get(key)), b.get(key, DEFAULTS.get(key))
        if key in ("policy_kwargs", "algo_kwargs") and isinstance(va, dict) and isinstance(vb, dict):
            own = METHOD_POLICY_SETTINGS if key == "policy_kwargs" else METHOD_ALGO_SETTINGS
            for sub in sorted((set(va) | set(vb)) - own):
                if va.get(sub) != vb.get(sub):
                    out.append(f"{key}.{sub}: {va.get(sub)!r} != {vb.get(sub)!r}")
        elif va != vb:
            out.append(f"{key}: {va!r} != {vb!r}")
    return out


def check_same_recipe(configs: dict[str, dict[str, Any]]) -> None:
    """Raise a ``ValueError`` naming the first difference between any config and the first one (budgets
    included: ``total_timesteps`` is a setting like any other)."""
    names = list(configs)
    for name in names[1:]:
        found = recipe_differences(configs[names[0]], configs[name])
        if found:
            raise ValueError(f"{names[0]} and {name} were not trained with one recipe: {found[0]} (and {len(found) - 1} more)")
