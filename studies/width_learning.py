"""Does MACD-RL learn navigation N=6 as well at hidden width 32 as at 64? Learning curves side by side.

    python train.py --config studies/records/width/navigation_macd_h32.yaml --out runs/nav_macd_h32
    cp runs/nav_macd_h32/evaluations.jsonl studies/records/width/navigation_macd_h32.evaluations.jsonl
    python studies/width_learning.py        # writes the "width_learning" section of benchmarks/RESULTS.md

Width 64 is the first design's N=6 model's first stage
(``benchmarks/paper/table1/first_design/navigation_n6_macd.stage1.evaluations.jsonl``); width 32 is the same config
with ``hidden_dim: 32``. Both curves are the in-training evaluations (50 episodes on the
validation seeds, deterministic), compared at equal environment steps.
"""

from __future__ import annotations

import pathlib
import sys

sys.path.insert(
    0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks")
)  # results_md (and the paper scripts) beside it
from results_md import benchmark_parser, publish  # noqa: E402

from sb3_macd.runs import read_jsonl  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
CURVES = {
    64: ROOT / "benchmarks" / "paper" / "table1" / "first_design" / "navigation_n6_macd.stage1.evaluations.jsonl",
    32: ROOT / "studies" / "records" / "width" / "navigation_macd_h32.evaluations.jsonl",
}


def read_curve(path: pathlib.Path) -> dict[int, dict]:
    if not path.is_file():
        raise SystemExit(f"{path} not found: train that run first (see python studies/width_learning.py --help)")
    return {int(row["timesteps"]): row for row in read_jsonl(path)}


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--every", type=int, default=500_000, help="table row spacing in timesteps")
    args = parser.parse_args()
    curves = {width: read_curve(path) for width, path in CURVES.items()}
    shared = sorted(set(curves[64]) & set(curves[32]))
    lines = [
        "## Hidden width 32 vs 64: learning (`studies/width_learning.py`)",
        "",
        "MACD-RL on navigation N=6 with `navigation_macd.yaml` (curriculum 3 -> 6), hidden 64 (the shipped model's",
        "first stage) and hidden 32 (`studies/records/width/navigation_macd_h32.yaml`), one seed each. In-training",
        "evaluation: 50 validation episodes, deterministic; N is the curriculum's team size at that point.",
        "",
        "| timesteps | h64: N | h64: success % | h64: steps | h32: N | h32: success % | h32: steps |",
        "|---|---|---|---|---|---|---|",
    ]
    for step in shared:
        if step % args.every:
            continue
        a, b = curves[64][step], curves[32][step]
        lines.append(
            f"| {step:,} | {a['team_size']} | {100 * a['success']:.0f} | {a['steps']:.1f} "
            f"| {b['team_size']} | {100 * b['success']:.0f} | {b['steps']:.1f} |"
        )
    publish("width_learning", lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
