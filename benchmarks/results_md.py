"""Write one benchmark's section of benchmarks/RESULTS.md, leaving the other sections as they are."""

from __future__ import annotations

import argparse
import contextlib
import pathlib
import platform

import numpy as np

RESULTS = pathlib.Path(__file__).with_name("RESULTS.md")
HEADER = "# Benchmark results\n\nEvery section below is written by the script it names; rerun the script to refresh it.\n"


def machine() -> str:
    import os

    cpu = platform.processor() or platform.machine()
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}"


@contextlib.contextmanager
def saved_figure(path: pathlib.Path, *grid: int, title: str | None = None, rect=None, **subplots):
    """``plt.subplots(*grid, **subplots)`` as ``(fig, axes)``, with the Agg backend; on leaving the block the figure
    gets ``title``, is laid out (inside ``rect``, to leave room for a figure legend) and saved to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(*grid, **subplots)
    try:
        yield fig, axes
        if title is not None:
            fig.suptitle(title, fontsize=9)
        fig.tight_layout(rect=rect)
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)


def benchmark_parser(doc: str | None) -> argparse.ArgumentParser:
    """The command line every benchmark shares: its docstring as help, ``--no-write`` to print only, and
    ``--check`` to regenerate the section and fail if RESULTS.md says anything else."""
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--no-write", action="store_true", help="print the section, leave RESULTS.md as it is")
    parser.add_argument("--check", action="store_true", help="exit 1 if RESULTS.md's section differs from this run's")
    return parser


def section_text(name: str) -> str | None:
    """The body of section ``name`` as RESULTS.md has it, or None."""
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    text = RESULTS.read_text() if RESULTS.exists() else ""
    if start not in text or end not in text:
        return None
    return text.split(start, 1)[1].split(end, 1)[0].strip()


def check_section(name: str, body: str) -> None:
    """Exit 1, naming the first differing line, unless RESULTS.md's section ``name`` is ``body``."""
    stored = section_text(name)
    if stored == body.strip():
        print(f"RESULTS.md section {name!r} is what its script writes")
        return
    if stored is None:
        raise SystemExit(f"RESULTS.md has no section {name!r}: run its script to write it")
    for i, (a, b) in enumerate(zip(stored.splitlines(), body.strip().splitlines())):
        if a != b:
            raise SystemExit(f"RESULTS.md section {name!r} is stale at line {i + 1}:\n  stored: {a}\n  now:    {b}")
    counts = f"{len(stored.splitlines())} lines stored, {len(body.strip().splitlines())} now"
    raise SystemExit(f"RESULTS.md section {name!r} is stale: {counts}")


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


def publish(name: str, lines: list[str], write: bool = True, check: bool = False) -> None:
    """Print a benchmark's section and store it in RESULTS.md, unless ``write`` is False; with ``check``
    (``--check``) compare it with RESULTS.md instead and exit 1 on a difference (:func:`check_section`)."""
    text = "\n".join(lines)
    print(text)
    if check:
        check_section(name, text)
    elif write:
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
