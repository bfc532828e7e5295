"""Keep a sweep's unfinished work past the machine: its run folders, each with the checkpoints the rule needs.

    python tools/keep_wip.py runs/sweeps/table1_current models/wip/table1_current

Copies every run folder of the sweep (config, run and training records, evaluations, best and chosen models, a
finished cell's ``sweep_cell.json`` and its evaluation-seed episodes ``sweep_eval.json`` once ``evaluate.py --sweep``
ran, and the last four checkpoints: the checkpoint rule's candidates, ``sb3_macd.training.rule_checkpoints``,
the newest of which carries the model, optimizer, reward normaliser and run state a resume continues from), without
TensorBoard logs or older checkpoints, and replaces what the destination held for those folders. A later session
continues with ``cp -r <dest>/* runs/sweeps/<name>/`` and the sweep's own command (models/wip/README.md).

``--records-only`` keeps an ended sweep's records for good, without any model or checkpoint (config, run and
training records, evaluations, ``sweep_cell.json`` and ``sweep_eval.json``): what ``benchmarks/paper/table2.py``
and ``studies/chain_progress.py`` table once the chains have ended and their models were shipped.

    python tools/keep_wip.py runs/sweeps/table2_current benchmarks/paper/table2/current --records-only
    python tools/keep_wip.py runs/sweeps/table1_current benchmarks/paper/table1/current --records-only
"""

from __future__ import annotations

import argparse
import pathlib
import shutil
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sb3_macd.cli import OneLineErrorParser  # noqa: E402
from sb3_macd.runs import RunDir  # noqa: E402
from sb3_macd.training import rule_checkpoints  # noqa: E402


def keep(run: RunDir, dest: pathlib.Path, records_only: bool = False) -> list[str]:
    """Copy what continuing ``run`` needs into ``dest`` (emptied first), or with ``records_only`` its records alone;
    return the copied names."""
    shutil.rmtree(dest, ignore_errors=True)
    dest.mkdir(parents=True)
    records = [run.run_file, run.config_file, run.training_file, run.evaluations_file, run.best_record_file,
               run.sweep_cell_file, run.sweep_eval_file]  # fmt: skip
    models = [] if records_only else [run.best_model_file, run.chosen_model_file, run.model_file]
    copied = []
    for path in records + models:
        if path.is_file():
            shutil.copy2(path, dest / path.name)
            copied.append(path.name)
    if records_only:
        return copied
    checkpoints = rule_checkpoints(run.path)  # a run resumed elsewhere still chooses among all its candidates
    if checkpoints:
        (dest / run.checkpoints_dir.name).mkdir()
    for path in checkpoints:
        shutil.copy2(path, dest / run.checkpoints_dir.name / path.name)
        copied.append(f"{run.checkpoints_dir.name}/{path.name}")
    return copied


def main() -> None:
    parser = OneLineErrorParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sweep", type=pathlib.Path, help="a sweep's folder (runs/sweeps/<name>)")
    parser.add_argument("dest", type=pathlib.Path, help="where the run folders go (models/wip/<name>)")
    parser.add_argument("--records-only", action="store_true", help="the records alone: no model, no checkpoint")
    args = parser.parse_args()
    folders = sorted(p for p in args.sweep.iterdir() if p.is_dir()) if args.sweep.is_dir() else []
    runs = [RunDir(p) for p in folders if RunDir(p).is_run()]
    if not runs:
        parser.error(f"{args.sweep} holds no run folder (a sweep's folder has one per cell, method and seed)")
    for run in runs:
        print(run.path.name, ", ".join(keep(run, args.dest / run.path.name, args.records_only)))


if __name__ == "__main__":
    main()
