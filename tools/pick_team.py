"""Ship one team of a sweep as a whole: every method's model of one cell and seed, or none of them.

    python tools/pick_team.py runs/sweeps/table2_current pp7v4 predator_prey_7v4 \
        --against benchmarks/paper/prey/predator_prey_7v4_evade_{method}.zip \
        --archive benchmarks/paper/table2/first_design [--seed 0] [--episodes 300]

The models one scenario tables (``models/<name>_<method>.zip``) must share one recipe and one design
(``tools/ship.py`` refuses a mixed group), so a redesign replaces them together. Each method's model is its cell's
choice by the checkpoint rule (``tools/pick.py``: the sweep's own choice when it still holds). The team ships when
its joint validation score beats the replaced team's on the same validation episodes: the mean success over the
methods that have a rival (``--against``, ``{method}`` filled in, else the shipped ``models/<name>_<method>.zip``),
then the fewest mean steps. A method with no rival (a new one, such as ``none``) ships with its team. A rival trained
on another task is refused before any work, as in ``tools/pick.py``. Otherwise nothing is written and the exit
status is 1. Each shipped ``train.json`` adds up its chain (``tools/pick.py``'s ``chain_stages``).
"""

from __future__ import annotations

import argparse
import importlib.util
import pathlib

import numpy as np

from sb3_macd.cli import OneLineErrorParser
from sb3_macd.runs import RunDir
from sb3_macd.training import rule_key

_spec = importlib.util.spec_from_file_location("pick", pathlib.Path(__file__).with_name("pick.py"))
pick = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(pick)


def joint(scores: list[dict]) -> dict:
    """A team's score: the mean success and the mean steps of its methods' scores."""
    return {"success": float(np.mean([s["success"] for s in scores])), "steps": float(np.mean([s["steps"] for s in scores]))}


def main() -> None:
    parser = OneLineErrorParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sweep", type=pathlib.Path, help="the sweep's folder (runs/sweeps/<name>)")
    parser.add_argument("cell", help="the cell's name in the spec, e.g. pp7v4")
    parser.add_argument("name", help="models/<name>_<method>.zip, e.g. predator_prey_7v4")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--methods", nargs="+", default=["macd", "transfer", "none"])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--against", help="the replaced team's models, with {method} in the path")
    parser.add_argument("--archive", type=pathlib.Path, help="as tools/pick.py --archive")
    args = parser.parse_args()
    if args.against is not None and "{method}" not in args.against:
        parser.error(f"--against: expected a path with {{method}} in it, got {args.against}")
    if args.archive is not None and not (args.archive / "README.md").is_file():
        parser.error(f"--archive: {args.archive} has no README.md saying what the replaced models were")
    runs = {m: RunDir(args.sweep / f"{args.cell}_{m}_s{args.seed}") for m in args.methods}
    unfinished = [str(r.path) for r in runs.values() if r.sweep_cell() is None]
    if unfinished:
        parser.error(f"{unfinished[0]} is not a finished sweep cell (no sweep_cell.json): wait for the sweep")
    rivals = {}
    for method, run in runs.items():
        rival = pathlib.Path(args.against.format(method=method)) if args.against else pick.HERE / f"{args.name}_{method}.zip"
        if rival.is_file():
            other = pick._other_task(rival, run)
            if other:
                parser.error(f"{rival} was trained on another task ({other}): pass --against models of this task")
            rivals[method] = rival
    chosen = {m: pick.choose(run, args.episodes) for m, run in runs.items()}
    verdict = None
    if rivals:
        new = joint([chosen[m][0] for m in rivals])
        old = joint([pick.rival_score(rivals[m], args.episodes) for m in rivals])
        better = rule_key(new) > rule_key(old)
        verdict = (
            f"{'better' if better else 'not better'} on {args.episodes} validation episodes, the mean over "
            f"{', '.join(rivals)}: {new['success']:.1%} / {new['steps']:.2f} steps against the replaced team's "
            f"{old['success']:.1%} / {old['steps']:.2f}"
        )
        print(verdict)
        if not better:
            raise SystemExit(f"not shipped: the replaced team {args.name} stays")
    for method, run in runs.items():
        best, scores = chosen[method]
        stages = pick.chain_stages(run)
        print(pick.ship(run, f"{args.name}_{method}", best, scores, stages, args.episodes, args.archive, against=verdict))


if __name__ == "__main__":
    main()
