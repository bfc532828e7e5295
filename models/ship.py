"""Evaluate every shipped model and refresh models/*.eval.json and the README's table.

    python models/ship.py [--episodes 100]

For each scenario with shipped models, the TRANSFER model is the t-test baseline. Each ``<name>.eval.json``
is ``evaluate.py <name>.zip --episodes N --format json`` (per-episode results on seeds 1,000,000 + k).
``<name>.yaml`` beside each zip is the config ``train.py`` trained it with, and ``<name>.train.json`` its
training record (timesteps, wall-clock time, evaluation during training).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys

HERE = pathlib.Path(__file__).parent
README = HERE.parent / "README.md"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    groups: dict[str, list[pathlib.Path]] = {}
    for zip_path in sorted(HERE.glob("*.zip")):
        scenario = zip_path.stem.rsplit("_", 1)[0]  # navigation_n6_macd -> navigation_n6
        groups.setdefault(scenario, []).append(zip_path)
    sections = []
    for scenario, paths in groups.items():
        baseline = next((p for p in paths if p.stem.endswith("_transfer")), None)
        for path in paths:
            out = path.with_suffix(".eval.json")
            cmd = [
                sys.executable,
                str(HERE.parent / "evaluate.py"),
                str(path),
                "--episodes",
                str(args.episodes),
                "--format",
                "json",
                "--out",
                str(out),
            ]
            subprocess.run(cmd, check=True, capture_output=True)
        cmd = [sys.executable, str(HERE.parent / "evaluate.py"), *map(str, paths), "--episodes", str(args.episodes)]
        if baseline is not None:
            cmd += ["--baseline", str(baseline)]
        table = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip()
        times = []
        for path in paths:
            record = path.with_suffix(".train.json")
            if record.exists():
                info = json.loads(record.read_text())
                times.append(f"`{path.stem}`: {info['timesteps']:,} steps in {info['wall_time_min']:.0f} min")
        sections.append(f"**{scenario}** (`{' '.join(p.name for p in paths)}`)\n\n{table}\n\nTraining: " + "; ".join(times))
    body = (
        f"Measured by `python models/ship.py` ({args.episodes} episodes per model on evaluation seeds, deterministic; "
        "t-test marks against the TRANSFER model, order success/steps/reward).\n\n" + "\n\n".join(sections)
    )
    text = README.read_text()
    start, end = "<!-- models:start -->", "<!-- models:end -->"
    before, rest = text.split(start, 1)
    README.write_text(before + start + "\n" + body + "\n" + end + rest.split(end, 1)[1])
    print(body)


if __name__ == "__main__":
    main()
