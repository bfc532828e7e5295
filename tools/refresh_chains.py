"""Keep the current design's chains in ``models/wip`` and regenerate every record that reads them, in one command.

    python tools/refresh_chains.py            # then commit models/wip, benchmarks/RESULTS.md and studies/records

For each chain this machine has (``runs/sweeps/table1_current``, ``runs/sweeps/table2_current``):
``tools/keep_wip.py`` into ``models/wip/<name>``; then ``studies/filter_drift.py --record`` over those folders,
``studies/chain_progress.py`` and ``studies/compute_trend.py``, which read ``models/wip``, and the ``--check`` of
each, so that the commit that follows passes CI's checks (a refreshed ``models/wip`` with a stale RESULTS section
does not). Safe while the drivers run: a checkpoint is renamed into place whole. Run it whenever a cell ends, and
before a session ends: a machine that stops takes the runs with it. A chain with a records folder (``RECORDS``)
keeps them there for good once it has ended and its ``models/wip/<name>`` was removed (the end of the chain,
models/wip/README.md): its records alone (``--records-only``, no model or checkpoint); the section script that tables
them from there is written and checked too.
"""

from __future__ import annotations

import argparse
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sb3_macd.cli import OneLineErrorParser  # noqa: E402

CHAINS = ("table1_current", "table2_current")
#: the studies whose records or sections read the chains' run folders or models/wip
STUDIES = ("studies/chain_progress.py", "studies/compute_trend.py")
#: where a chain's records stay for good once it ended, and the script whose section tables them from there (None:
#: only STUDIES read them)
RECORDS = {
    "table1_current": ("benchmarks/paper/table1/current", None),
    "table2_current": ("benchmarks/paper/table2/current", "benchmarks/paper/table2.py"),
}


def commands(root: pathlib.Path = ROOT) -> list[list[str]]:
    """What a refresh runs, in order, for the chains that ``root/runs/sweeps`` holds (none: nothing)."""
    sweeps = [f"runs/sweeps/{name}" for name in CHAINS if (root / "runs" / "sweeps" / name).is_dir()]
    if not sweeps:
        return []
    python = sys.executable
    keep, sections = [], []
    for sweep in sweeps:
        name = pathlib.Path(sweep).name
        wip = f"models/wip/{name}"
        if name in RECORDS:
            records, script = RECORDS[name]
            if script is not None:
                sections.append([script, "--records-only"])
            if not (root / wip).is_dir():  # ended: its records alone, for good
                keep.append([python, "tools/keep_wip.py", sweep, records, "--records-only"])
                continue
        keep.append([python, "tools/keep_wip.py", sweep, wip])
    scripts = [["studies/filter_drift.py"], *([s] for s in STUDIES), *sections]
    write = [[python, "studies/filter_drift.py", "--record", *sweeps], *([python, *s] for s in scripts[1:])]
    check = [[python, *s, "--check"] for s in scripts]
    return [*keep, *write, *check]


def main() -> None:
    parser = OneLineErrorParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.parse_args()
    todo = commands()
    if not todo:
        parser.error(f"no chain under {ROOT / 'runs' / 'sweeps'} (expected one of {', '.join(CHAINS)})")
    for command in todo:
        print("+", " ".join(command[1:]), flush=True)
        subprocess.run(command, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)


if __name__ == "__main__":
    main()
