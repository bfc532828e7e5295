"""Write one benchmark's section of benchmarks/RESULTS.md, leaving the other sections as they are."""

from __future__ import annotations

import argparse
import pathlib
import platform

import numpy as np

RESULTS = pathlib.Path(__file__).with_name("RESULTS.md")
HEADER = "# Benchmark results\n\nEvery section below is written by the script it names; rerun the script to refresh it.\n"


def machine() -> str:
    import os

    cpu = platform.processor() or platform.machine()
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}"


def benchmark_parser(doc: str | None) -> argparse.ArgumentParser:
    """The command line every benchmark shares: its docstring as help, and ``--no-write`` to print only."""
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--no-write", action="store_true", help="print the section, leave RESULTS.md as it is")
    return parser


def update_section(name: str, body: str) -> None:
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    text = RESULTS.read_text() if RESULTS.exists() else HEADER
    block = f"{start}\n{body.strip()}\n{end}"
    if start in text and end in text:
        before, rest = text.split(start, 1)
        text = before + block + rest.split(end, 1)[1]
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    RESULTS.write_text(text)


def publish(name: str, lines: list[str], write: bool = True) -> None:
    """Print a benchmark's section and, unless ``write`` is False, store it in RESULTS.md."""
    text = "\n".join(lines)
    print(text)
    if write:
        update_section(name, text)


def read_tensorboard(run_dir: pathlib.Path, keys: tuple[str, ...]) -> dict[str, list[list[float]]]:
    """``[step, value]`` pairs of each of ``keys`` in a run folder's TensorBoard logs (``tb/run_*``, in order)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    curves: dict[str, list[list[float]]] = {}
    for events in sorted((run_dir / "tb").glob("run_*")):
        acc = EventAccumulator(str(events))
        acc.Reload()
        for key in keys:
            if key in acc.Tags()["scalars"]:
                curves.setdefault(key, []).extend([e.step, round(e.value, 5)] for e in acc.Scalars(key))
    return curves
