"""What both command lines share: one-line errors, team flags, the rule that every flag is honoured or refused."""

from __future__ import annotations

import argparse
import os
from typing import Any

TEAM_FLAGS = {"n_agents": "--n-agents", "n_predators": "--n-predators", "n_preys": "--n-preys"}


class OneLineErrorParser(argparse.ArgumentParser):
    """Errors as one line, ``prog: error: message (see --help)``, exit status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def add_version_flag(parser: argparse.ArgumentParser) -> None:
    from sb3_macd.version import __version__

    parser.add_argument("--version", action="version", version=f"%(prog)s (sb3-macd) {__version__}")


def add_team_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--n-agents", type=int, help="navigation team size N")
    parser.add_argument("--n-predators", type=int, help="predator-prey: number of learned predators")
    parser.add_argument("--n-preys", type=int, help="predator-prey: number of scripted preys")


def team_overrides(args: argparse.Namespace, env: str) -> dict[str, int]:
    allowed = {"navigation": {"n_agents"}, "predator_prey": {"n_predators", "n_preys"}}[env]
    overrides = {key: getattr(args, key) for key in TEAM_FLAGS if getattr(args, key) is not None}
    wrong = sorted(set(overrides) - allowed)
    if wrong:
        raise ValueError(f"{', '.join(TEAM_FLAGS[k] for k in wrong)} does not apply to {env}")
    return overrides


#: flags of --sweep / --tune only
GRID_FLAGS = {"sweep", "tune", "trials", "workers", "address", "status"}
#: the flags each mode honours; any other flag given there is refused with one line (:func:`refuse_unused`)
TRAIN_MODES = {
    "--sweep": {"sweep", "out", "workers", "address", "threads", "device", "verbose", "trust_model", "no_progress", "status"},
    "--tune": {"tune", "out", "trials", "workers", "address", "threads", "no_progress"},
}
EVALUATE_SWEEP_FLAGS = {"sweep", "episodes", "seed", "format", "out", "plot", "threads"}
#: flags that only mean something beside another one
REQUIRES = {"show_comm_range": "render", "agent": "attention"}


def refuse_unused(parser: argparse.ArgumentParser, args: argparse.Namespace, mode: str, honoured: set[str]) -> None:
    """Raise a ``ValueError`` naming the first flag that was given (differs from its default) but that ``mode``
    does not honour, or that needs a flag that was not given (:data:`REQUIRES`)."""
    for action in parser._actions:
        dest, value = action.dest, getattr(args, action.dest, None)
        unset = (None, False, [])
        if action.default == argparse.SUPPRESS or value == action.default or (value in unset and action.default in unset):
            continue
        flag = action.option_strings[-1] if action.option_strings else dest
        if dest not in honoured:
            raise ValueError(f"{flag} does not apply {mode}")
        needed = REQUIRES.get(dest)
        if needed and getattr(args, needed, None) in (None, False):
            raise ValueError(f"{flag} needs --{needed.replace('_', '-')}")


def dests(parser: argparse.ArgumentParser) -> set[str]:
    return {a.dest for a in parser._actions if a.default != argparse.SUPPRESS}


def set_threads(threads: int | None) -> None:
    import torch as th

    th.set_num_threads(threads or min(2, os.cpu_count() or 1))


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def positive_count(text: str) -> int:
    """A step count such as 100000 or 1e6 (finite, >= 1)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a step count such as 1000000 or 1e6, got {text!r}") from None
    if not (value >= 1 and value < 1e15):
        raise argparse.ArgumentTypeError(f"expected a finite step count >= 1, got {text!r}")
    return int(value)


def make_team_size(env_name: str, env_kwargs: dict[str, Any]) -> int:
    from sb3_macd.envs import scenario_class

    return scenario_class(env_name).team_size(env_kwargs)
