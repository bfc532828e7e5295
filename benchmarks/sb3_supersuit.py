"""The SB3 + SuperSuit baseline: what an SB3 user trains today, on our scenarios, with our validation and budget.

    python benchmarks/sb3_supersuit.py run --team 6 [--truncation kept|dropped] [--seed 0] [--timesteps 1000000]
    python benchmarks/sb3_supersuit.py evaluate runs/sb3_supersuit/navigation_6_kept_s0/model.zip

SB3's PettingZoo tutorial route: SuperSuit's ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1`` make every
agent of ``n_copies`` teams its own SB3 env, and plain ``PPO("MlpPolicy")`` trains one network shared by all agents
on each agent's own observation and reward: no communication, no joint observation. ``--truncation kept`` restores
``TimeLimit.truncated`` (:func:`sb3_macd.supersuit_compat.agents_vec_env`), ``dropped`` is SuperSuit's own wrapper,
so that the cost of SuperSuit's behaviour is measured. The run folder is ours: validation every ``--eval-freq``
team steps on the validation seeds (``evaluations.jsonl``, the minutes that produced the model), checkpoints,
``training.json``; ``--timesteps`` counts team steps, as ``train.py`` does (SB3 counts agent steps: N times more).
The checkpoint rule and the tables read these runs like ours (the team acts through :class:`AgentsAsTeam`).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import numpy as np

from sb3_macd.evaluation import run_episodes
from sb3_macd.seeds import EVAL_SEED, VALIDATION_SEED

ROOT = pathlib.Path(__file__).resolve().parents[1]

RUNS = ROOT / "runs" / "sb3_supersuit"
#: SB3's PettingZoo tutorial settings where they apply; the rest SB3's defaults
PPO_SETTINGS = {"n_steps": 256, "batch_size": 256, "learning_rate": 1e-3, "gamma": 0.99, "ent_coef": 0.01}


class AgentsAsTeam:
    """A per-agent SB3 model acting for a whole team: ``predict`` on the joint ``Dict(obs=(B, N, D), comm)``
    observation runs the shared network on each agent's own ``D`` features (what SuperSuit's route trains)."""

    def __init__(self, model) -> None:
        self.model = model

    def predict(self, obs: dict[str, np.ndarray], deterministic: bool = True):
        batch, n, width = obs["obs"].shape
        actions, _ = self.model.predict(obs["obs"].reshape(batch * n, width), deterministic=deterministic)
        return np.asarray(actions).reshape(batch, n), None


def make_env(env: str, team: dict[str, int], n_copies: int, truncation: str, max_steps: int | None = None):
    from sb3_macd import parallel_env
    from sb3_macd.supersuit_compat import agents_vec_env

    kwargs = {**team, **({"max_steps": max_steps} if max_steps else {})}
    return agents_vec_env(parallel_env(env, **kwargs), n_copies, restore_truncation=truncation == "kept")


def train(args: argparse.Namespace) -> pathlib.Path:
    """One run into ``args.out``: PPO("MlpPolicy") on SuperSuit's agent-per-env VecEnv, validated as ours are."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    team = {"n_agents": args.team}
    venv = make_env(args.env, team, args.n_copies, args.truncation, args.max_steps)
    n_agents = venv.num_envs // args.n_copies
    out = pathlib.Path(args.out)
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    settings = {**PPO_SETTINGS, **({"n_steps": args.n_steps, "batch_size": args.batch_size} if args.n_steps else {})}
    # No seed=: SB3 would call the VecEnv's seed(), which SuperSuit's ConcatVecEnv lacks; the network and SB3's
    # sampling are seeded here, the teams' episodes are SuperSuit's to seed (unseeded)
    from stable_baselines3.common.utils import set_random_seed

    set_random_seed(args.seed)
    model = PPO("MlpPolicy", venv, verbose=0, **settings)
    start = time.time()
    evaluations = out / "evaluations.jsonl"
    evaluations.write_text("")

    class Validate(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next = args.eval_freq

        def _on_step(self) -> bool:
            team_steps = self.model.num_timesteps // n_agents
            if team_steps < self.next:
                return True
            self.next += args.eval_freq
            minutes = (time.time() - start) / 60
            result = run_episodes(AgentsAsTeam(self.model), args.env, team, args.eval_episodes, seed=VALIDATION_SEED)
            row = {"timesteps": team_steps, "wall_time": round(60 * minutes, 1), "wall_time_min": round(minutes, 2),
                   "team_size": args.team, "success": float(result.success.mean()), "steps": float(result.steps.mean()),
                   "reward": float(result.reward.mean())}  # fmt: skip
            with open(evaluations, "a") as f:
                f.write(json.dumps(row) + "\n")
            self.model.save(out / "checkpoints" / f"ckpt_{team_steps}.zip")
            return not (args.max_minutes and minutes >= args.max_minutes)

    model.learn(args.timesteps * n_agents, callback=Validate())
    model.save(out / "model.zip")
    record = {"timesteps": model.num_timesteps // n_agents, "wall_time_min": round((time.time() - start) / 60, 2),
              "truncation": args.truncation, "ppo": settings, "n_copies": args.n_copies}  # fmt: skip
    (out / "training.json").write_text(json.dumps(record, indent=1) + "\n")
    return out / "model.zip"


def evaluate(path: str, env: str, team: int, episodes: int, seed: int) -> dict[str, float]:
    """Success (%), steps and reward of a saved per-agent model acting for teams of ``team`` agents."""
    from stable_baselines3 import PPO

    result = run_episodes(AgentsAsTeam(PPO.load(path)), env, {"n_agents": team}, episodes, seed=seed)
    summary = result.summary()
    return {"success": summary["success_mean"], "steps": summary["steps_mean"], "reward": summary["reward_mean"]}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="train one run")
    run.add_argument("--env", default="navigation", choices=["navigation"])
    run.add_argument("--team", type=int, default=6)
    run.add_argument("--truncation", choices=["kept", "dropped"], default="kept")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--timesteps", type=int, default=1_000_000, help="team steps")
    run.add_argument("--n-copies", type=int, default=32, help="teams stepped together (SuperSuit's copies)")
    run.add_argument("--n-steps", type=int, help="PPO's n_steps per agent env (and batch_size with --batch-size)")
    run.add_argument("--batch-size", type=int, default=256)
    run.add_argument("--eval-freq", type=int, default=100_000, help="team steps between validations")
    run.add_argument("--eval-episodes", type=int, default=50)
    run.add_argument("--max-steps", type=int, help="the scenario's time limit (default its own)")
    run.add_argument("--max-minutes", type=float)
    run.add_argument("--out", help="run folder (default runs/sb3_supersuit/<env>_<team>_<truncation>_s<seed>)")
    ev = sub.add_parser("evaluate", help="a saved model on the evaluation seeds")
    ev.add_argument("model")
    ev.add_argument("--team", type=int, default=6)
    ev.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args(argv)
    if args.command == "run":
        args.out = args.out or str(RUNS / f"{args.env}_{args.team}_{args.truncation}_s{args.seed}")
        print(f"saved {train(args)}")
    else:
        print(json.dumps(evaluate(args.model, "navigation", args.team, args.episodes, EVAL_SEED)))


if __name__ == "__main__":
    main()
