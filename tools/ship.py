"""Evaluate the shipped models and refresh models/*.eval.json and models/README.md's table ("Evaluated").

    python tools/ship.py [--episodes 100] [--only NAME [NAME ...]]

Each ``<name>.eval.json`` is ``evaluate.py <name>.zip --episodes N --format json`` (per-episode results on seeds
1,000,000 + k, deterministic). ``--only`` re-evaluates just those models (the ones you shipped) and keeps the
others' ``.eval.json``, which is what re-evaluating them would write again. models/README.md's table per scenario is
built from the ``.eval.json`` files, with the TRANSFER model as the t-test baseline. ``<name>.yaml`` beside each zip
is the config ``train.py`` trained it with, and ``<name>.train.json`` its training record (timesteps, wall-clock
time, evaluation during training). The models of one scenario must share one recipe (``sb3_macd.fairness``):
their configs may differ only in the method and its own settings, and they must be of one design (the first
design's 4 slots or the current design's entity sets: ``sb3_macd.serialization.model_design``); anything else is
refused before any work. Each scenario's heading names its design.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys

import yaml

from sb3_macd.cli import OneLineErrorParser
from sb3_macd.envs import scenario_class, task_settings
from sb3_macd.evaluation import EpisodeResults, results_table
from sb3_macd.fairness import check_same_recipe
from sb3_macd.serialization import model_design
from sb3_macd.training import load_scenario_config

ROOT = pathlib.Path(__file__).resolve().parents[1]
HERE = ROOT / "models"  # the shipped models
README = ROOT / "models" / "README.md"  # the shipped models' card


def main() -> None:
    parser = OneLineErrorParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--only", nargs="+", metavar="NAME", help="re-evaluate only these models (models/NAME.zip)")
    args = parser.parse_args()
    zips = sorted(HERE.glob("*.zip"), key=_scenario_order)
    unknown = sorted(set(args.only or []) - {p.stem for p in zips})
    if unknown:
        parser.error(f"--only: no models/{unknown[0]}.zip (expected the name of a shipped model)")
    groups: dict[str, list[pathlib.Path]] = {}
    for zip_path in zips:
        scenario = zip_path.stem.rsplit("_", 1)[0]  # navigation_n6_macd -> navigation_n6
        groups.setdefault(scenario, []).append(zip_path)
    for paths in groups.values():  # before any evaluation: a pair trained unlike is refused
        if args.only is None or any(p.stem in args.only for p in paths):
            configs = {
                p.stem: yaml.safe_load(p.with_suffix(".yaml").read_text()) for p in paths if p.with_suffix(".yaml").is_file()
            }
            try:
                check_same_recipe(configs)
            except ValueError as error:
                parser.error(str(error))
            designs = {p.stem: model_design(p) for p in paths}
            if len(set(designs.values())) > 1:
                scenario = paths[0].stem.rsplit("_", 1)[0]
                parser.error(f"{scenario} mixes designs ({designs}): ship the whole group of one design")
    sections = []
    for scenario, paths in groups.items():
        results = [_evaluated(path, args.episodes, args.only is None or path.stem in args.only) for path in paths]
        baseline = next((r for r, p in zip(results, paths) if p.stem.endswith("_transfer")), None)
        table = results_table(results, baseline).strip()
        times = []
        for path in paths:
            record = path.with_suffix(".train.json")
            if record.exists():
                info = json.loads(record.read_text())
                times.append(f"`{path.stem}`: {info['timesteps']:,} steps in {info['wall_time_min']:.0f} min")
        names = " ".join(p.name for p in paths)
        heading = f"**{scenario}**, {model_design(paths[0])} design{_task_note(paths[0])} (`{names}`)"
        sections.append(f"{heading}\n\n{table}\n\nTraining: " + "; ".join(times))
    body = (
        f"Measured by `python tools/ship.py` ({args.episodes} episodes per model on evaluation seeds, deterministic; "
        "t-test marks against the TRANSFER model, order success/steps/reward).\n\n" + "\n\n".join(sections)
    )
    text = README.read_text()
    start, end = "<!-- models:start -->", "<!-- models:end -->"
    before, rest = text.split(start, 1)
    README.write_text(before + start + "\n" + body + "\n" + end + rest.split(end, 1)[1])
    print(body)


def _task_note(path: pathlib.Path) -> str:
    """The settings of the task ``path`` was trained on that are not its scenario's defaults (team aside), as
    ", prey_policy evade" (Table II's prey), or ""."""
    trained = load_scenario_config(path) or {}
    if "env" not in trained:
        return ""
    cls = scenario_class(trained["env"])
    team = set(cls.parse_team(cls.team_label(trained["env_kwargs"])))
    ours, defaults = task_settings(trained["env"], trained["env_kwargs"]), task_settings(trained["env"], {})
    return "".join(f", {k} {v}" for k, v in ours.items() if k not in team and defaults.get(k) != v)


def _scenario_order(path: pathlib.Path) -> tuple:
    """navigation before predator_prey, then by team size (n6 before n15; 3v1 before 5v2 before 7v2 before 7v4)."""
    scenario, team, _ = path.stem.rsplit("_", 2)
    return scenario, tuple(int(n) for n in team.lstrip("n").split("v")), path.stem


def _evaluated(path: pathlib.Path, episodes: int, again: bool) -> EpisodeResults:
    """``path``'s results on the evaluation seeds: from its ``.eval.json``, evaluated first if ``again`` (or if
    the stored one has another number of episodes)."""
    out = path.with_suffix(".eval.json")
    stored = json.loads(out.read_text())[0] if out.is_file() else None
    if again or stored is None or stored["summary"]["episodes"] != episodes:
        cmd = [
            sys.executable,
            "evaluate.py",
            str(path.relative_to(ROOT)),  # the record names the model as the repository does, on any machine
            "--episodes",
            str(episodes),
            "--format",
            "json",
            "--out",
            str(out),
        ]
        subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
        stored = json.loads(out.read_text())[0]
    return EpisodeResults.from_json(stored)


if __name__ == "__main__":
    main()
