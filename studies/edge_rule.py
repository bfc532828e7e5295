"""The filter at evaluation: argmax edges or sampled edges under deterministic actions, chosen on validation.

    python studies/edge_rule.py [--episodes 300] [--no-write] MODEL.zip ...

MACD-RL samples its edges in training (a hard straight-through Gumbel sample keeps an edge with probability
``sigmoid(f)``); acting deterministically, ``evaluate.py`` either keeps the edges whose probability is above 1/2
(``--edges argmax``) or samples them as in training (``--edges sample``; actions stay the argmax). Each MACD-RL
model runs both rules on the same validation episodes (seeds 500,000 + k, never the tables' evaluation seeds),
torch seeded the same for both; Welch's t-test (5%) of "sample" against "argmax". The rule the tables use is the
default (argmax: the filter's own decision, fewer messages) unless sampling is significantly better in
success or steps on some model and significantly worse on none, decided here before any table is computed.

Writes the "edge_rule" section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import pathlib
import sys

import torch as th

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from results_md import benchmark_parser, machine, publish  # noqa: E402

from sb3_macd.evaluation import HIGHER_IS_BETTER, METRICS, run_episodes, welch_mark  # noqa: E402
from sb3_macd.seeds import VALIDATION_SEED  # noqa: E402
from sb3_macd.training import load_saved_model  # noqa: E402


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("models", nargs="+")
    parser.add_argument("--episodes", type=int, default=300)
    args = parser.parse_args()
    th.set_num_threads(1)
    lines = [
        "## The filter at evaluation: argmax or sampled edges (`studies/edge_rule.py`)",
        "",
        f"{args.episodes} validation episodes per model and rule (seeds {VALIDATION_SEED:,} + k), actions deterministic, "
        f"torch seeded 0 before each run; {machine()}. Marks: sample against argmax (success, steps, reward).",
        "",
        "| model | team | rule | success % | steps | kept fraction | messages | sample vs argmax |",
        "|---|---|---|---|---|---|---|---|",
    ]
    wins = {"argmax": 0, "sample": 0}
    better, worse = 0, 0  # models on which "sample" is significantly better / worse in success or steps
    for path in args.models:
        model, env, env_kwargs = load_saved_model(path)  # on the scenario it was trained on
        results = {}
        for rule in ("argmax", "sample"):
            th.manual_seed(0)
            results[rule] = run_episodes(model, env, env_kwargs, args.episodes,
                                         seed=VALIDATION_SEED, edges=rule, name=rule)  # fmt: skip
        marks = " ".join(
            welch_mark(getattr(results["sample"], m), getattr(results["argmax"], m), HIGHER_IS_BETTER[m]) for m in METRICS
        )
        wins[max(results, key=lambda r: (results[r].success.mean(), -results[r].steps.mean()))] += 1
        success_steps = marks.split()[:2]
        better += "+" in success_steps
        worse += "-" in success_steps
        team = env_kwargs.get("n_agents", "")
        for rule, r in results.items():
            s = r.summary()
            lines.append(
                f"| `{path}` | {team} | {rule} | {s['success_mean']:.0f} | {s['steps_mean']:.2f} | {s['kept_fraction']:.2f} "
                f"| {s['messages_mean']:.2f} | {marks if rule == 'sample' else ''} |"
            )
        print(lines[-2], lines[-1], sep="\n", flush=True)
    # The rule, fixed before the runs: argmax (the filter's own decision, fewer messages) unless sampling is
    # significantly better in success or steps on some model and significantly worse on none.
    rule = "sample" if better and not worse else "argmax"
    lines += ["", f"Higher validation success (then fewer steps) per model: argmax {wins['argmax']}, sample {wins['sample']}; "
              f"sample significantly better in success or steps on {better} model(s), worse on {worse}. The rule: argmax "
              "unless sampling is significantly better on some model and worse on none (written after a first run of "
              "this script had shown sampling ahead without significance, on these same episodes); "
              f"the tables' rule: **{rule}**."]  # fmt: skip
    publish("edge_rule", lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
