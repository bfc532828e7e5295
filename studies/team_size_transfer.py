"""The navigation models trained at N = 6 run zero-shot at the paper's team sizes N = 6, 15, 20, 29.

    python studies/team_size_transfer.py [--episodes 100]

Both designs' N=6 pairs: the shipped one (``models/``) and, once a current-design pair replaced it, the first
design's (kept in ``benchmarks/paper/table1/first_design/`` by ``tools/pick.py --archive``). Evaluation protocol
of ``evaluate.py`` (deterministic, seeds 1,000,000 + k); MACD-RL against TRANSFER with Welch's t-test per N (marks
in the order success/steps/reward). Writes benchmarks/RESULTS.md.
"""

from __future__ import annotations

import itertools
import pathlib
import sys

import torch as th

sys.path.insert(
    0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks")
)  # results_md (and the paper scripts) beside it
from results_md import benchmark_parser, machine, publish  # noqa: E402

from sb3_macd.evaluation import EVAL_SEED, HIGHER_IS_BETTER, METRICS, welch_mark  # noqa: E402
from sb3_macd.serialization import model_design  # noqa: E402
from sb3_macd.training import evaluate_saved_model  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
#: where each design's N=6 pair is: the first design's is archived once the current design's is shipped
FOLDERS = (ROOT / "benchmarks" / "paper" / "table1" / "first_design", ROOT / "models")


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    th.set_num_threads(2)
    lines = [
        "## Team-size transfer (`studies/team_size_transfer.py`)",
        "",
        f"Navigation models trained at N=6 (each design's pair: shipped, or archived once replaced), evaluated at "
        f"other N without retraining; {args.episodes} episodes",
        f"each, deterministic, on {machine()}. Success in %, steps and reward as mean (std); messages = kept",
        "neighbours per agent per step, kept = messages / in-range candidates.",
        "",
        "| design | N | MACD-RL success | MACD-RL steps | MACD-RL reward | MACD-RL messages (kept) | TRANSFER success "
        "| TRANSFER steps | TRANSFER reward | TRANSFER messages (kept) | MACD vs TRANSFER |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    pairs = {}  # design -> the pair's zips, first design first
    for folder in FOLDERS:
        paths = [folder / f"navigation_n6_{method}.zip" for method in ("macd", "transfer")]
        if all(p.is_file() for p in paths):
            pairs.setdefault(model_design(paths[0]), paths)
    for (design, paths), n in itertools.product(pairs.items(), (6, 15, 20, 29)):
        results = {}
        for method, path in zip(("macd", "transfer"), paths):
            # on the scenario the model was trained on (its observation slots too), at team size n
            results[method] = evaluate_saved_model(path, args.episodes, EVAL_SEED, name=method, n_agents=n)[0]
        cells = []
        for method in ("macd", "transfer"):
            s = results[method].summary()
            cells += [
                f"{s[f'{m}_mean']:.1f} ({s[f'{m}_std']:.1f})"
                if m != "reward"
                else f"{s['reward_mean']:.3f} ({s['reward_std']:.3f})"
                for m in METRICS
            ]
            cells.append(f"{s['messages_mean']:.2f} ({s['kept_fraction']:.2f})")
        marks = " ".join(
            welch_mark(getattr(results["macd"], m), getattr(results["transfer"], m), HIGHER_IS_BETTER[m]) for m in METRICS
        )
        lines.append(f"| {design} | {n} | " + " | ".join(cells) + f" | {marks} |")
    publish("team_size_transfer", lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
