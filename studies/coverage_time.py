"""Where navigation's steps go: landmarks covered against time, learned policies beside scripted controllers.

    python studies/coverage_time.py --score [--team 15] [--episodes 300]   # play the episodes, write the record
    python studies/coverage_time.py [--no-write | --check]                 # the section and figure, from it

Every controller plays the same validation episodes (seeds 500,000 + k; this reports, it chooses nothing):
- the full-information controller (``benchmarks/paper/oracle.py``: the optimal assignment at the first step,
  then straight to the landmark);
- the decentralised scripted controller with no communication (``studies/slot_controller.py``), seeing every
  entity in range, and seeing 4 slots per kind as the first design did;
- the shipped models of that team size (``models/navigation_n<N>_<method>.zip``, labelled with their design).

Per episode and step, how many landmarks are covered (matched distance below 0.1, the success test); an episode
ends when all are. ``--score`` writes ``studies/records/coverage_time/n<N>.json``: per controller the per-episode
success and steps, the first step at which ``k`` landmarks were covered (k = 1..N; -1: never) and the mean covered
fraction per step (an ended success counts as all covered). The section and ``studies/records/coverage_time.png``
come from that record alone.
"""

from __future__ import annotations

import json
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "benchmarks" / "paper"))
sys.path.insert(0, str(ROOT / "studies"))
from results_md import benchmark_parser, machine, publish, saved_figure  # noqa: E402

from sb3_macd.seeds import VALIDATION_SEED  # noqa: E402
from sb3_macd.sweeps.tables import LABELS  # noqa: E402

RECORDS = ROOT / "studies" / "records" / "coverage_time"
FIGURE = ROOT / "studies" / "records" / "coverage_time.png"
METHODS = ("macd", "transfer", "none")


class CoverageTrace:
    """Collects the covered-landmark count, each agent's matched distance and each agent's position of every
    counted episode, step by step, as ``run_episodes`` or the scripted ``drive`` call it
    (``callback(env_or_scenario, running)``); batches are numbered as they appear."""

    def __init__(self) -> None:
        #: id of the env -> per step: covered counts (B,), matched distances (B, N), agents' positions (B, N, 2)
        self.batches: dict[int, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}

    def __call__(self, env, running: np.ndarray) -> None:
        scenario = getattr(env, "scenario", env)
        counts = np.rint(scenario.coverage * scenario.n_agents).astype(int)
        distances = scenario.matched  # the step's: an ended env's positions were reset already
        agents = scenario.world.pos[:, : scenario.n_agents]
        step = (
            np.where(running, counts, -1),
            np.where(running[:, None], distances, np.nan),
            np.where(running[:, None, None], agents, np.nan),
        )
        self.batches.setdefault(id(env), []).append(step)

    def _stacked(self, part: int) -> np.ndarray:
        """One part of every step, ``(E, T, ...)``: batches stacked over steps, then concatenated over envs."""
        return np.concatenate([np.stack([step[part] for step in steps], axis=1) for steps in self.batches.values()])

    def counts(self) -> np.ndarray:
        """``(E, T)``: covered landmarks after each step of each episode; -1 once it has ended."""
        return self._stacked(0)

    def distances(self) -> np.ndarray:
        """``(E, T, N)``: each agent's distance to its landmark in the optimal matching after each step; NaN once
        the episode has ended."""
        return self._stacked(1)

    def paths(self) -> np.ndarray:
        """``(E, T, N, 2)``: each agent's position after each step; NaN once the episode has ended. At the step
        that ends an episode a VecEnv has reset the env: those positions are the next episode's."""
        return self._stacked(2)


#: the matched-distance bands of the section's second table: below 0.1 (covered), 0.1-0.2, 0.2-0.5, above
BANDS = (0.1, 0.2, 0.5)


def trace_record(name: str, kind: str, trace: CoverageTrace, n_agents: int, max_steps: int, model: str | None) -> dict:
    """One controller's record from its trace: success and steps per episode (an episode ends when every
    landmark is covered, or at ``max_steps``), first steps to ``k`` covered, mean covered fraction per step, per
    step the share of the running episodes' agents in each band of matched distance (``BANDS``), and over the
    agents of successful episodes the path walked from the first step to the last and its straightness (the
    straight distance between those positions over the path's length), up to the step before the one that ended
    the episode (a VecEnv resets an ended env's positions at once)."""
    counts, distances = trace.counts(), trace.distances()
    steps = (counts >= 0).sum(axis=1)
    success = counts[np.arange(len(steps)), steps - 1] == n_agents
    reached = counts[:, :, None] >= np.arange(1, n_agents + 1)  # (E, T, N)
    first_reach = np.where(reached.any(axis=1), reached.argmax(axis=1) + 1, -1)
    covered = np.ones((len(steps), max_steps))  # after a success every landmark stays covered
    covered[:, : counts.shape[1]] = np.where(counts >= 0, counts / n_agents, 1.0)
    return {
        "name": name,
        "kind": kind,
        "model": model,
        "success": success.tolist(),
        "steps": steps.tolist(),
        "first_reach": first_reach.tolist(),
        "covered_fraction": [round(float(x), 5) for x in covered.mean(axis=0)],
        "distance_bands": [_bands(distances[:, t]) for t in range(distances.shape[1])],
        **_path_summary(trace.paths(), success),
        "mean_matched": [
            round(float(np.nanmean(d)), 4) if (~np.isnan(d)).any() else None for d in np.moveaxis(distances, 1, 0)
        ],
    }


def _path_summary(paths: np.ndarray, success: np.ndarray) -> dict[str, float | None]:
    """The mean path length and straightness of the agents of successful episodes (positions after each step)."""
    lengths, straight = [], []
    for episode in paths[success]:
        walked = episode[~np.isnan(episode[:, 0, 0])][:-1]  # (steps - 1, N, 2): the ending step's are reset ones
        if len(walked) < 2:
            continue
        length = np.linalg.norm(np.diff(walked, axis=0), axis=-1).sum(axis=0)  # (N,)
        lengths.append(length)
        straight.append(np.linalg.norm(walked[-1] - walked[0], axis=-1) / np.maximum(length, 1e-9))
    if not lengths:
        return {"path_length": None, "straightness": None}
    return {"path_length": round(float(np.mean(lengths)), 4), "straightness": round(float(np.mean(straight)), 4)}


def _bands(distances: np.ndarray) -> list[float] | None:
    """The share of the running agents (not NaN) below ``BANDS[0]``, in each band after it, and above the last."""
    d = distances[~np.isnan(distances)]
    if not d.size:
        return None
    edges = np.digitize(d, BANDS)  # 0: below 0.1, ..., len(BANDS): above the last
    return [round(float(x), 4) for x in np.bincount(edges, minlength=len(BANDS) + 1) / d.size]


def score(team: int, episodes: int) -> None:
    """Play ``episodes`` validation episodes with every controller and write the record."""
    import oracle
    import slot_controller

    from sb3_macd.evaluation import run_episodes
    from sb3_macd.serialization import model_design
    from sb3_macd.training import load_saved_model

    max_steps = 50
    controllers = []
    horizon = oracle.choose_horizon(team)
    trace = CoverageTrace()
    oracle.run(team, episodes, VALIDATION_SEED, horizon, trace)
    name = f"full information (horizon {horizon})"
    controllers.append(trace_record(name, "scripted", trace, team, max_steps, None))
    h, explore = slot_controller.choose(team)
    for k, label in ((None, "every entity in range"), (4, "4 slots per kind")):
        trace = CoverageTrace()
        slot_controller.run(team, episodes, VALIDATION_SEED, k, h, explore, trace)
        name = f"decentralised, no communication, {label} (horizon {h}, {explore})"
        controllers.append(trace_record(name, "scripted", trace, team, max_steps, None))
        print(name, flush=True)
    shipped = [ROOT / "models" / f"navigation_n{team}_{m}.zip" for m in METHODS]
    models = [(f"shipped, {model_design(p)} design, {LABELS[m]}", p) for m, p in zip(METHODS, shipped) if p.is_file()]
    for name, path in models:
        model, env_name, env_kwargs = load_saved_model(path)
        trace = CoverageTrace()
        result = run_episodes(model, env_name, env_kwargs, episodes, VALIDATION_SEED, name=name, callback=trace)
        model_name = str(path.relative_to(ROOT))
        record = trace_record(name, "learned", trace, team, max_steps, model_name)
        assert record["steps"] == result.steps.tolist() and record["success"] == result.success.tolist()
        controllers.append(record)
        print(name, f"{100 * result.success.mean():.1f}% / {result.steps.mean():.2f}", flush=True)
    RECORDS.mkdir(parents=True, exist_ok=True)
    out = {"team": team, "episodes": episodes, "seed": VALIDATION_SEED, "machine": machine(), "controllers": controllers}
    (RECORDS / f"n{team}.json").write_text(json.dumps(out) + "\n")


def _median_step(first: np.ndarray) -> str:
    """The median of first-reach steps, never reached counting as later than any: '>50' when that is the median."""
    value = np.median(np.where(first < 0, np.inf, first))
    return ">50" if not np.isfinite(value) else f"{value:.0f}"


def section(record: dict) -> list[str]:
    n, episodes = record["team"], record["episodes"]
    lines = [
        f"## Where navigation's steps go at N={n}: landmarks covered against time (`studies/coverage_time.py`)",
        "",
        f"{episodes} validation episodes (seeds 500,000 + k, deterministic; reporting only, nothing is chosen here), "
        f"the same episodes for every controller; {record['machine']}. Covered: matched distance below 0.1 (the "
        "success test). The scripted controllers are `benchmarks/paper/oracle.py` (full information) and "
        "`studies/slot_controller.py` (decentralised, no communication, horizon and exploring rule chosen on "
        "validation episodes). Steps to k covered: the median over episodes of the first step at which k "
        "landmarks were covered (never: later than any). Endgame: over successful episodes, the median steps from "
        f"{n - 1} covered to all {n}. Curves: `studies/records/coverage_time.png`.",
        "",
        "| controller | success % | steps | covered at step 10 / 20 / 30 (%) "
        f"| steps to {n // 2} / {round(0.8 * n)} / {n} covered | endgame (steps) |",
        "|---|---|---|---|---|---|",
    ]
    for c in record["controllers"]:
        success, steps = np.array(c["success"]), np.array(c["steps"])
        first = np.array(c["first_reach"])
        covered = c["covered_fraction"]
        wins = first[success]
        endgame = f"{np.median(wins[:, n - 1] - wins[:, n - 2]):.0f}" if len(wins) and n > 1 else "-"
        reach = " / ".join(_median_step(first[:, k - 1]) for k in (n // 2, round(0.8 * n), n))
        lines.append(
            f"| {c['name']} | {100 * success.mean():.1f} | {steps.mean():.2f} | "
            f"{100 * covered[9]:.0f} / {100 * covered[19]:.0f} / {100 * covered[29]:.0f} | {reach} | {endgame} |"
        )
    lines += _band_lines(record)
    reading = [_split(c, n) for c in record["controllers"] if c["kind"] == "learned" or "every entity" in c["name"]]
    if reading:
        lines += [
            "",
            f"Successful episodes' steps split into the steps until {n - 1} landmarks were first covered and the steps "
            f"from there to all {n} (means over successful episodes; each failure counts the full 50 steps in the "
            "table's mean): " + "; ".join(reading) + ".",
        ]
    return lines


#: the steps at which the second table shows where the agents are
BAND_STEPS = (5, 10, 20)


def _band_lines(record: dict) -> list[str]:
    """Where the agents are at a few steps: the share of the running episodes' agents in each band of matched
    distance, and their mean matched distance (records scored before the bands were kept have none)."""
    controllers = [c for c in record["controllers"] if "distance_bands" in c]
    if not controllers:
        return []
    names = ["below 0.1 (covered)"] + [f"{a}-{b}" for a, b in zip(BANDS, BANDS[1:])] + [f"above {BANDS[-1]}"]
    lines = [
        "",
        "Where the agents are: at steps " + ", ".join(map(str, BAND_STEPS)) + ", over the agents of the episodes "
        "still running then, the share (%) whose distance to their landmark in the optimal matching is "
        + " / ".join(names)
        + ", and their mean matched distance; and over the agents of successful episodes, the path each walked from "
        "its position after the first step to the one before the episode's last (whose positions a VecEnv has reset "
        "already), and that path's straightness (the straight distance between the two over the path's length; 1: a "
        "straight line).",
        "",
        "| controller | "
        + " | ".join(f"step {t}: % per band; mean" for t in BAND_STEPS)
        + " | path per agent | straightness |",
        "|---|" + "---|" * (len(BAND_STEPS) + 2),
    ]
    for c in controllers:
        cells = []
        for t in BAND_STEPS:
            bands, mean = c["distance_bands"][t - 1], c["mean_matched"][t - 1]
            cells.append("-" if bands is None else " / ".join(f"{100 * x:.0f}" for x in bands) + f"; {mean:.3f}")
        cells += ["-" if c.get(k) is None else f"{c[k]:.2f}" for k in ("path_length", "straightness")]
        lines.append(f"| {c['name']} | " + " | ".join(cells) + " |")
    return lines


def _split(controller: dict, n: int) -> str:
    success = np.array(controller["success"])
    wins = np.array(controller["first_reach"])[success]
    if not len(wins):
        return f"{controller['name']}: no successful episode"
    before, last = wins[:, n - 2].mean(), (wins[:, n - 1] - wins[:, n - 2]).mean()
    return f"{controller['name']}: {before + last:.1f} = {before:.1f} + {last:.1f} ({100 * success.mean():.0f}% successful)"


def figure(record: dict) -> None:
    with saved_figure(FIGURE, 1, 2, rect=(0, 0.2, 1, 1), figsize=(11, 4.2)) as (fig, (left, right)):
        for c in record["controllers"]:
            style = "--" if c["kind"] == "scripted" else "-"
            t = np.arange(1, len(c["covered_fraction"]) + 1)
            left.plot(t, 100 * np.array(c["covered_fraction"]), style, label=c["name"])
            steps, success = np.array(c["steps"]), np.array(c["success"])
            right.plot(t, [100 * np.mean(success & (steps <= s)) for s in t], style)
        left.set(xlabel="step", ylabel="landmarks covered (%)", title=f"N={record['team']}: mean covered fraction")
        right.set(xlabel="step", ylabel="episodes with every landmark covered (%)", title="success by step")
        for ax in (left, right):
            ax.grid(alpha=0.3)
        fig.legend(loc="lower center", ncol=2, fontsize=7, frameon=False)


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--score", action="store_true", help="play the episodes and write the record first")
    parser.add_argument("--team", type=int, default=15)
    parser.add_argument("--episodes", type=int, default=300)
    args = parser.parse_args()
    if args.team < 2 or args.episodes < 1:
        parser.error(f"--team must be >= 2 and --episodes >= 1, got {args.team} and {args.episodes}")
    if args.score:
        score(args.team, args.episodes)
    path = RECORDS / f"n{args.team}.json"
    if not path.is_file():
        parser.error(f"no record {path.relative_to(ROOT)}: run with --score first")
    record = json.loads(path.read_text())
    if not (args.check or args.no_write):
        figure(record)
    publish("coverage_time", section(record), write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
