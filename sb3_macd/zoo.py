"""The rl-zoo3 route: rl-zoo3's ``train`` and ``enjoy`` with MACDPPO registered as ``macdppo``.

    python -m sb3_macd.zoo train --algo macdppo --env sb3_macd/Navigation-v0 --env-kwargs n_agents:6
    python -m sb3_macd.zoo enjoy --algo macdppo --env sb3_macd/Navigation-v0 --model models/navigation_n6_macd.zip \\
        --env-kwargs n_agents:6 --no-render -n 500 --deterministic

``python -m rl_zoo3.train --algo macdppo`` itself cannot work: rl-zoo3 checks ``--algo`` against its own
algorithm table before it imports ``--gym-packages``, so no package can add an algorithm from there. This module
adds ``macdppo`` to that table, imports ``sb3_macd`` (which registers the envs), passes our hyperparameters
(``sb3_macd/configs/zoo/macdppo.yml``) unless ``--conf-file`` is given, and hands over to rl-zoo3.
``enjoy --model ZIP`` runs any model zip (rl-zoo3 itself looks for one in its log-folder layout), on the scenario
arguments it was trained with unless ``--env-kwargs`` says otherwise.
"""

from __future__ import annotations

import os
import pathlib
import sys
import tempfile

from sb3_macd.extras import MissingExtraError, require
from sb3_macd.ppo import MACDPPO
from sb3_macd.training import load_scenario_config

HYPERPARAMS = pathlib.Path(__file__).parent / "configs" / "zoo" / "macdppo.yml"


def register_algo() -> None:
    """Add ``macdppo`` to rl-zoo3's algorithm table (requires ``pip install rl_zoo3``)."""
    try:
        ALGOS = require("rl_zoo3.utils", "zoo").ALGOS
    except MissingExtraError as error:
        raise SystemExit(str(error)) from None

    ALGOS["macdppo"] = MACDPPO


def _flag_value(argv: list[str], *names: str) -> str | None:
    for i, arg in enumerate(argv):
        if arg in names and i + 1 < len(argv):
            return argv[i + 1]
    return None


def with_recorded_env_kwargs(argv: list[str], model: str) -> list[str]:
    """``argv`` with the scenario arguments the model was trained with (its observation slots, say) added to
    ``--env-kwargs`` where the command line does not set them."""

    recorded = (load_scenario_config(model) or {}).get("env_kwargs", {})
    if "--env-kwargs" not in argv:
        argv = [*argv, "--env-kwargs"]
    start = argv.index("--env-kwargs") + 1
    end = next((i for i in range(start, len(argv)) if argv[i].startswith("-")), len(argv))
    given = {pair.split(":", 1)[0] for pair in argv[start:end]}
    added = [f"{key}:{value!r}" for key, value in recorded.items() if key not in given]
    return argv[:end] + added + argv[end:]


def main(argv: list[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in ("train", "enjoy"):
        raise SystemExit("usage: python -m sb3_macd.zoo {train,enjoy} [rl-zoo3 arguments]")
    command, rest = argv[0], argv[1:]
    register_algo()
    import sb3_macd  # noqa: F401  (registers sb3_macd/Navigation-v0 and sb3_macd/PredatorPrey-v0)

    if command == "train":
        from rl_zoo3.train import train as run

        if _flag_value(rest, "-conf", "--conf-file") is None:
            rest += ["--conf-file", str(HYPERPARAMS)]
        sys.argv = ["rl_zoo3.train", *rest]
        run()
        return

    from huggingface_sb3 import EnvironmentName
    from rl_zoo3.enjoy import enjoy as run

    model = _flag_value(rest, "--model")
    with tempfile.TemporaryDirectory() as folder:
        if model is not None:
            # rl-zoo3's layout for --exp-id -1: FOLDER/ALGO/ENV_NAME.zip
            i = rest.index("--model")
            rest = rest[:i] + rest[i + 2 :]
            if not os.path.isfile(model):
                raise SystemExit(f"no such model file: {model}")
            rest = with_recorded_env_kwargs(rest, model)
            algo = _flag_value(rest, "--algo") or "macdppo"
            env_name = EnvironmentName(_flag_value(rest, "--env") or "sb3_macd/Navigation-v0")
            target = pathlib.Path(folder) / algo / f"{env_name}.zip"
            target.parent.mkdir(parents=True)
            target.symlink_to(pathlib.Path(model).resolve())
            rest += ["--folder", folder, "--exp-id", "-1"]
        sys.argv = ["rl_zoo3.enjoy", *rest]
        run()


if __name__ == "__main__":
    main()
