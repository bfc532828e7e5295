"""The search effort each method got: trials and env-step budgets per study, read from the specs themselves.

    python studies/search_effort.py [--no-write | --check]

For every sweep spec (``sb3_macd/sweeps``, ``studies/sweeps``) and every probe folder of configs (``studies/<probe>/``),
the number of trained cells per method and their summed step budgets. A study that gave one method more trials or
budget than the other says so here (benchmarks/RESULTS.md, "search_effort"); the fairness rules ask for equal
effort, or one recipe picked for both on their joint validation score.
"""

from __future__ import annotations

import collections
import pathlib
import sys
import tempfile

import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from design_probe import PROBES  # noqa: E402
from results_md import benchmark_parser, publish  # noqa: E402

from sb3_macd.sweeps import load_sweep  # noqa: E402

PROBE_FOLDERS = tuple(PROBES)  # the probes design_probe.py reports
#: cells a chain ran and then superseded (a setting changed by a rule's follow-through), kept as records: they are
#: trials their method got, though the spec no longer names them
RECORDS = ROOT / "studies" / "records"
SUPERSEDED = {
    ROOT / "studies" / "sweeps" / "table1_current.yaml": [RECORDS / "table1_current_target40",
                                                          RECORDS / "table1_current_gate_clip",
                                                          RECORDS / "table1_current_plain_multiplier"],
    ROOT / "studies" / "sweeps" / "table2_current.yaml": [RECORDS / "table2_current_nobudget",
                                                          RECORDS / "table2_current_global_clip"],
}  # fmt: skip


def sweep_effort(path: pathlib.Path) -> dict[str, tuple[int, int]]:
    with tempfile.TemporaryDirectory() as root:
        _, cells = load_sweep(path, root=root)
    effort: dict[str, list[int]] = collections.defaultdict(lambda: [0, 0])
    for cell in cells:
        effort[cell.method][0] += 1
        effort[cell.method][1] += cell.config.total_timesteps
    for config in sorted(c for folder in SUPERSEDED.get(path, []) for c in folder.glob("*/config.yaml")):
        record = yaml.safe_load(config.read_text())
        effort[record["method"]][0] += 1
        effort[record["method"]][1] += int(record["total_timesteps"])
    return {m: (n, steps) for m, (n, steps) in effort.items()}


def probe_effort(folder: pathlib.Path) -> tuple[dict[str, tuple[int, float]], str]:
    """Cells per method and their summed time limits, or their step budgets where the probe sets no time limit;
    and which of the two it is (``min`` or ``steps``)."""
    configs = [yaml.safe_load(path.read_text()) for path in sorted(folder.glob("*.yaml"))]
    unit = "min" if any(c.get("max_minutes") for c in configs) else "steps"
    effort: dict[str, list[float]] = collections.defaultdict(lambda: [0, 0.0])
    for config in configs:
        effort[config["method"]][0] += 1
        effort[config["method"]][1] += float(config.get("max_minutes") or 0) if unit == "min" else config["total_timesteps"]
    return {m: (int(n), budget) for m, (n, budget) in effort.items()}, unit


def main() -> None:
    args = benchmark_parser(__doc__).parse_args()
    lines = [
        "## Search effort per method (`studies/search_effort.py`)",
        "",
        "Cells each method was trained in, per study, and their summed step budgets (sweeps) or time limits (probes);",
        "read from the specs, not from the runs, plus the cells a chain ran and superseded (kept as records:",
        "`studies/records/table1_current_target40/`, `studies/records/table2_current_nobudget/`). `-`: the method had",
        "no cell.",
        "",
        "| study | MACD-RL cells | MACD-RL budget | TRANSFER cells | TRANSFER budget | none cells | the same for both |",
        "|---|---|---|---|---|---|---|",
    ]
    specs = sorted((ROOT / "sb3_macd" / "sweeps").glob("*.yaml")) + sorted((ROOT / "studies" / "sweeps").glob("*.yaml"))
    for path in specs:
        if "space" in yaml.safe_load(path.read_text()):
            continue  # a --tune spec: its trials are a command-line count, the same for every method
        effort = sweep_effort(path)
        lines.append(row(str(path.relative_to(ROOT)), effort, lambda steps: f"{steps:,} steps"))
    for name in PROBE_FOLDERS:
        folder = ROOT / "studies" / name
        if folder.is_dir():
            effort, unit = probe_effort(folder)
            shown = (lambda minutes: f"{minutes:.0f} min") if unit == "min" else (lambda steps: f"{steps:,.0f} steps")
            lines.append(row(f"studies/{name}/", effort, shown))
    body = "\n".join(lines)
    publish("search_effort", [body], write=not args.no_write, check=args.check)


def row(study: str, effort: dict[str, tuple[int, float]], unit) -> str:
    def cells(method: str) -> tuple[str, str]:
        if method not in effort:
            return "-", "-"
        n, budget = effort[method]
        return str(n), unit(budget)

    macd, transfer, none = cells("macd"), cells("transfer"), cells("none")
    if ("macd" in effort) != ("transfer" in effort):
        equal = "one method (an ablation or a filter study)"
    else:
        equal = "yes" if effort.get("macd") == effort.get("transfer") else "no"
    return f"| `{study}` | {macd[0]} | {macd[1]} | {transfer[0]} | {transfer[1]} | {none[0]} | {equal} |"


if __name__ == "__main__":
    main()
