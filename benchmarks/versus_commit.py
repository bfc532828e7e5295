"""Training throughput of this tree against an older commit, side by side in one run (the throughput issue's target).

    python benchmarks/versus_commit.py [--commit d408d66] [--repeats 5] [--no-write]

The commit's source is exported (``git archive``) to a temporary folder. For each team size, one child process per
version builds MACD-RL with that version's own default network (each design as its code defines it; this tree also
with the first design's observation and critic, the commit's network on today's code) and the same
PPO settings (``PPO_SETTINGS``: navigation, 32 envs (8 at N=29) x 128 steps, minibatch 1024, 4 epochs, 2 torch
threads), runs one warm-up iteration, then times one iteration (rollout and update, ``learn()``) each time it is
asked. The two versions take turns, one at a time, so the machine's other load falls on both alike; each figure is
the median env-steps per second over ``--repeats`` turns. Writes the "versus_commit" section of RESULTS.md.
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import tempfile

import numpy as np
from results_md import benchmark_parser, machine, publish

ROOT = pathlib.Path(__file__).resolve().parents[1]
TEAMS = {6: 32, 29: 8}  # N -> envs, as benchmarks/train_throughput.py
PPO_SETTINGS = {"n_steps": 128, "batch_size": 1024, "n_epochs": 4, "learning_rate": 3e-4}
THREADS = 2

#: the child: builds the model with its tree's sb3_macd, then times one PPO iteration per line read from stdin
CHILD = """
import json, sys, time
import torch as th
th.set_num_threads({threads})
import sb3_macd
from sb3_macd import MACDPPO, make_vec_env
env = make_vec_env("navigation", {n_envs}, seed=0, n_agents={n}, **json.loads({env_kwargs!r}))
extra = {{"policy_kwargs": json.loads({policy_kwargs!r})}} if json.loads({policy_kwargs!r}) else {{}}
model = MACDPPO("MACDPolicy", env, seed=0, **json.loads({settings!r}), **extra)
steps = model.n_envs * model.n_steps
model.learn(steps)  # warm-up
print(json.dumps({{"ready": sb3_macd.__file__}}), flush=True)
for _ in sys.stdin:
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    print(json.dumps({{"fps": steps / (time.perf_counter() - start)}}), flush=True)
"""


#: the first design's observation and critic (scenario and policy arguments), run with this tree's code beside
#: the commit's, whose defaults they were
FIRST_DESIGN = ({"k_agents": 4, "k_landmarks": 4}, {"obs_layout": None, "critic": "team"})


def start_child(tree: pathlib.Path, n: int, env_kwargs: dict, policy_kwargs: dict) -> subprocess.Popen:
    code = CHILD.format(
        threads=THREADS, n_envs=TEAMS[n], n=n, settings=json.dumps(PPO_SETTINGS),
        env_kwargs=json.dumps(env_kwargs), policy_kwargs=json.dumps(policy_kwargs),
    )  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(tree)}
    child = subprocess.Popen([sys.executable, "-c", code], cwd=tree, env=env, text=True,
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE)  # fmt: skip
    ready = json.loads(child.stdout.readline() or "{}")
    if not str(ready.get("ready", "")).startswith(str(tree)):
        child.kill()
        raise SystemExit(f"the child for {tree} imported sb3_macd from {ready.get('ready')!r}, not from that tree")
    return child


def timed(child: subprocess.Popen) -> float:
    child.stdin.write("go\n")
    child.stdin.flush()
    return float(json.loads(child.stdout.readline())["fps"])


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--commit", default="d408d66")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    sha = subprocess.run(["git", "rev-parse", "--short", args.commit], cwd=ROOT, capture_output=True, text=True)
    if sha.returncode != 0:
        parser.error(f"--commit {args.commit}: not a commit of this repository")
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        old = pathlib.Path(tmp) / "old"
        old.mkdir()
        archive = subprocess.run(["git", "archive", args.commit], cwd=ROOT, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        for n in TEAMS:
            children = {
                "old": start_child(old, n, {}, {}),
                "this": start_child(ROOT, n, {}, {}),
                "this, first design": start_child(ROOT, n, *FIRST_DESIGN),
            }
            fps = {name: [] for name in children}
            try:
                for _ in range(args.repeats):
                    for name, child in children.items():
                        fps[name].append(timed(child))
            finally:
                for child in children.values():
                    child.kill()
            median = {name: float(np.median(v)) for name, v in fps.items()}
            rows.append((n, median["old"], median["this"], median["this, first design"]))
            print(n, median, flush=True)
    load = os.getloadavg()[0]
    lines = [
        "## Training throughput against an older commit (`benchmarks/versus_commit.py`)",
        "",
        f"MACD-RL env-steps per second of one PPO iteration (rollout and update), commit {sha.stdout.strip()} against "
        f"this tree ({head}), each with its own default network and the same PPO settings ({TEAMS[6]} envs, "
        f"{TEAMS[29]} at N=29, x {PPO_SETTINGS['n_steps']} steps, minibatch {PPO_SETTINGS['batch_size']}, "
        f"{PPO_SETTINGS['n_epochs']} epochs, constant learning rate), {THREADS} torch threads; the versions take turns "
        f"in one run, median of {args.repeats} turns each, on {machine()}; load average {load:.1f} at the end.",
        "",
        f"`{sha.stdout.strip()}`: that commit's default network (the first design: the nearest 4 agents and 4 "
        "landmarks, one pooled team value). `this tree`: today's default (the current design: every entity in range, a "
        "value per agent). `first design`: this tree's code with the first design's observation and critic "
        f"({FIRST_DESIGN[0]}, {FIRST_DESIGN[1]}), the same network as the commit's.",
        "",
        f"| N | {sha.stdout.strip()} | this tree | this tree, first design | this / {sha.stdout.strip()} "
        f"| first design / {sha.stdout.strip()} |",
        "|---|---|---|---|---|---|",
        *(f"| {n} | {a:,.0f} | {b:,.0f} | {c:,.0f} | {b / a:.2f}x | {c / a:.2f}x |" for n, a, b, c in rows),
    ]
    publish("versus_commit", lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
