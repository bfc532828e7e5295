"""The command lines' parsers, torch-free: ``--help`` and ``--version`` answer before the library loads."""

from __future__ import annotations

import argparse

from sb3_macd.cli.common import OneLineErrorParser, add_team_flags, add_version_flag, positive_count, positive_int
from sb3_macd.methods import REGISTRY
from sb3_macd.seeds import EDGE_RULES, EVAL_SEED


def train_parser() -> argparse.ArgumentParser:
    p = OneLineErrorParser(
        description="Train MACD-RL (or a baseline) with MACDPPO. With no argument: MACD-RL on cooperative "
        "navigation, N=6, from sb3_macd/configs/navigation_macd.yaml.",
    )
    add_version_flag(p)
    p.add_argument("--env", choices=["navigation", "predator_prey"], help="scenario (default: the config's, or navigation)")
    add_team_flags(p)
    p.add_argument("--method", choices=list(REGISTRY), help="macd = MACD-RL, transfer = TRANSFER baseline (sb3_macd.methods)")
    p.add_argument("--timesteps", type=positive_count, help="total environment steps (team steps)")
    p.add_argument("--seed", type=int)
    p.add_argument("--n-envs", type=positive_int, help="teams stepped together")
    p.add_argument("--config", help="YAML config (default: sb3_macd/configs/<env>_<method>.yaml)")
    p.add_argument("--out", help="run folder (default: runs/<env>_<team>_<method>_s<seed>)")
    p.add_argument("--resume", help="checkpoint to continue (timesteps, optimizer, schedules, curriculum stage)")
    p.add_argument("--init-from", help="model to warm-start from (any team size)")
    p.add_argument("--curriculum", help="team sizes to train through, e.g. 3,6,10")
    p.add_argument("--threads", type=positive_int, help="torch threads (default: min(2, cores))")
    p.add_argument("--overwrite", action="store_true", help="replace a run already in the --out folder")
    p.add_argument(
        "--change-config",
        action="store_true",
        help="with --resume: let the flags change the run's config (recorded in training.json); refused otherwise",
    )
    p.add_argument("--eval-freq", type=positive_int, help="evaluate every this many steps (default: the config's)")
    p.add_argument("--eval-episodes", type=positive_int, help="episodes per evaluation during training")
    p.add_argument("--save-freq", type=positive_int, help="write a checkpoint every this many steps (config: checkpoint_freq)")
    p.add_argument("--stop-success", type=float, help="end once evaluation success at the last stage reaches this")
    p.add_argument("--stop-steps", type=float, help="with --stop-success: and episodes of at most this many steps")
    p.add_argument("--max-minutes", type=float, help="end once this many minutes of wall-clock produced the model")
    p.add_argument("--env-kwargs", nargs="+", metavar="KEY=VALUE", help="scenario arguments, e.g. max_steps=30 arena_size=1.5")
    p.add_argument("--device", default="cpu", help="torch device (default cpu; 'auto' picks CUDA when present)")
    p.add_argument("--verbose", type=int, choices=[0, 1, 2], default=0, help="SB3 verbosity (1: the training log table)")
    p.add_argument("--seeds", type=int, nargs="+", help="train one run per seed, one after the other (overrides --seed)")
    p.add_argument(
        "--trust-model", action="store_true", help="load --resume/--init-from with SB3's unpickling (see README, Security)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    grid = p.add_argument_group("experiment grids and hyperparameter search on Ray Tune (see docs/guide.md, Sweeps)")
    grid.add_argument(
        "--sweep", metavar="SPEC.yaml", help="train every cell of a sweep spec (e.g. sb3_macd/sweeps/paper.yaml)"
    )
    grid.add_argument(
        "--tune", metavar="SPACE.yaml", help="hyperparameter search (Optuna + ASHA), e.g. sb3_macd/sweeps/tune_navigation.yaml"
    )
    grid.add_argument("--trials", type=positive_int, help="--tune: number of trials (default 16)")
    grid.add_argument("--workers", type=positive_int, help="trials at once (default 1; torch threads split between them)")
    grid.add_argument("--address", metavar="HOST:PORT", help="join a running Ray cluster instead of starting one here")
    grid.add_argument(
        "--status", action="store_true", help="--sweep: print where each cell stands (from its run folder) and start nothing"
    )
    return p


EVALUATE_HELP = """\
Columns (per model, over --episodes episodes on seeds that training never uses, acting deterministically):
  success  percentage of episodes that succeeded: navigation, every agent within 0.1 of its optimally
           matched landmark; predator-prey, every prey captured
  steps    episode length: steps until success, or the time limit
  reward   the team's mean per-agent reward per step, averaged over the episode's steps
  messages     kept neighbours per agent per step (self excluded), mean over episodes: how much the
               agents communicate (MACD-RL keeps a subset of the candidates, TRANSFER keeps them all)
  candidates   agents within communication range per agent per step (self excluded), mean over episodes
  kept fraction  all messages over all candidates
  mean/std over episodes; t-test: Welch's two-tailed t-test at 5% of each model against --baseline,
  '+' significantly better, '=' no significant difference, '-' significantly worse
  (in the order success/steps/reward).
"""


def evaluate_parser() -> argparse.ArgumentParser:
    p = OneLineErrorParser(
        description="Evaluate MACD-RL models: the success / steps / reward table of the paper.",
        epilog=EVALUATE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_version_flag(p)
    p.add_argument("models", nargs="*", help="model zips (saved by train.py or MACDPPO.save)")
    p.add_argument("--sweep", metavar="DIR", help="a sweep folder (train.py --sweep): the paper's Tables I and II")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--baseline", help="model zip to compare against with the t-test (may be one of the models)")
    p.add_argument(
        "--env", choices=["navigation", "predator_prey"], help="scenario (default: the one the model was trained on)"
    )
    add_team_flags(p)
    p.add_argument("--seed", type=int, default=EVAL_SEED, help=f"episode k runs on seed SEED + k (default {EVAL_SEED})")
    p.add_argument("--stochastic", action="store_true", help="sample actions and edges instead of acting deterministically")
    p.add_argument(
        "--edges",
        choices=EDGE_RULES,
        default="argmax",
        help="MACD-RL acting deterministically: keep the argmax edges (default, the tables' rule) or sample them",
    )
    p.add_argument("--format", choices=["markdown", "csv", "json"], default="markdown")
    p.add_argument("--out", help="also write the table (or, with --format json, the per-episode results) to this file")
    p.add_argument(
        "--render", metavar="FILE.gif|FILE.mp4", help="record one episode of the first model: kept edges bold, dropped dashed"
    )
    p.add_argument("--show-comm-range", action="store_true", help="--render: draw each agent's communication range")
    p.add_argument("--attention", metavar="FILE.png", help="plot one agent's attention over its neighbours (paper Fig. 5)")
    p.add_argument("--agent", type=int, default=0, help="agent whose attention --attention plots")
    p.add_argument("--plot", metavar="FILE.png", help="learning curves of the models' runs (their evaluations.jsonl)")
    p.add_argument("--threads", type=positive_int)
    p.add_argument("--trust-model", action="store_true", help="load with SB3's unpickling (see README, Security)")
    return p
