"""Evaluation as in the paper (IV-B) and TRANSFER: episodes on unseen seeds, success / steps / reward tables, t-tests.

Per episode, acting deterministically:

- **success**: the scenario's success (navigation: every agent within 0.1 of its matched landmark;
  predator-prey: every prey captured), 1 or 0;
- **steps**: episode length, i.e. steps until success, or the time limit;
- **reward**: the team's mean per-agent reward per step, averaged over the episode's steps;
- **messages**: kept neighbours per agent per step (self excluded), the paper's amount of communication;
- **candidates**: agents within communication range per agent per step (self excluded), what TRANSFER keeps.

A row reports mean and standard deviation over episodes. Episode ``k`` of an evaluation runs on seed
``EVAL_SEED + k``; training seeds env ``i`` with ``seed + i`` for small seeds, so the two never meet.
Methods are compared with Welch's two-tailed t-test at 5%: ``+`` significantly better than the baseline,
``-`` significantly worse, ``=`` no significant difference.
"""

from __future__ import annotations

import csv
import io
import json
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch as th
from scipy import stats

from sb3_macd.envs import scenario_class
from sb3_macd.envs.vec import make_vec_env
from sb3_macd.policies import MACDPolicy
from sb3_macd.seeds import EDGE_RULES, EVAL_SEED

METRICS = ("success", "steps", "reward")
#: Communication volume per agent per step; NaN for a model whose edges cannot be read (not a MACDPolicy).
VOLUME = ("messages", "candidates")
# Which direction is better, for the t-test marks.
HIGHER_IS_BETTER = {"success": True, "steps": False, "reward": True}
_MAX_BATCH = 100


@dataclass
class EpisodeResults:
    """Per-episode metrics of one model on one scenario."""

    name: str
    success: np.ndarray
    steps: np.ndarray
    reward: np.ndarray
    messages: np.ndarray | None = None
    candidates: np.ndarray | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    #: the team the episodes ran with, as the scenario labels it (``"6"``, ``"5v2"``), when known
    team: str | None = None

    def __post_init__(self) -> None:
        for name in VOLUME:
            if getattr(self, name) is None:
                setattr(self, name, np.full(len(self.success), np.nan))

    def summary(self) -> dict[str, float]:
        """Mean and (population) standard deviation of every metric; success as a percentage. Also the kept
        fraction: all messages over all candidates (NaN without candidates)."""
        out: dict[str, float] = {"episodes": len(self.success)}
        for metric in METRICS + VOLUME:
            values = getattr(self, metric).astype(float) * (100.0 if metric == "success" else 1.0)
            out[f"{metric}_mean"] = float(values.mean())
            out[f"{metric}_std"] = float(values.std())
        weights = self.steps.astype(float)
        candidates = float((self.candidates * weights).sum())
        out["kept_fraction"] = float((self.messages * weights).sum()) / candidates if candidates > 0 else float("nan")
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            **self.extra,
            "summary": self.summary(),
            "episodes": {m: getattr(self, m).tolist() for m in METRICS + VOLUME},
        }

    @classmethod
    def from_json(cls, record: dict[str, Any], name: str | None = None) -> EpisodeResults:
        """The per-episode results back from :meth:`to_json` (one entry of ``evaluate.py --format json``)."""
        arrays = {m: np.array(v, dtype=bool if m == "success" else float) for m, v in record["episodes"].items()}
        return cls(name or record["name"], **arrays)


def run_episodes(
    model: Any,
    env_name: str,
    env_kwargs: dict[str, Any] | None = None,
    episodes: int = 100,
    seed: int = EVAL_SEED,
    deterministic: bool = True,
    name: str = "model",
    edges: str = "argmax",
    callback: Callable[[Any, np.ndarray], None] | None = None,
) -> EpisodeResults:
    """Run ``episodes`` episodes of ``model`` (anything with SB3's ``predict``) on seeds ``seed + k``.

    Episodes run side by side in one batched VecEnv (up to 100 at a time); each env's first episode counts.

    :param edges: a MACD-RL model acting deterministically keeps its ``"argmax"`` edges (the tables' rule) or
        ``"sample"`` edges as in training (its actions and cognitions stay deterministic)
    :param callback: called after every step with the VecEnv and a mask of its envs whose counted episode was
        still running before that step (as SB3's ``evaluate_policy`` calls its ``callback``): to watch episodes.
        An env whose episode ended at that step has been reset already, so ``env.scenario``'s positions are its
        next episode's; what the step recorded (navigation's ``coverage``, ``covered``, ``matched``) is the step's
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if edges not in EDGE_RULES:
        raise ValueError(f"edges must be one of {EDGE_RULES}, got {edges!r}")
    cdn = getattr(getattr(getattr(model, "policy", None), "features_extractor", None), "cdn", None)
    previous = getattr(cdn, "deterministic_edges", None)
    if cdn is not None:
        cdn.deterministic_edges = edges
    try:
        return _run_episodes(model, env_name, dict(env_kwargs or {}), episodes, seed, deterministic, name, callback)
    finally:
        if cdn is not None:
            cdn.deterministic_edges = previous


def _run_episodes(
    model: Any,
    env_name: str,
    env_kwargs: dict[str, Any],
    episodes: int,
    seed: int,
    deterministic: bool,
    name: str,
    callback: Callable[[Any, np.ndarray], None] | None = None,
) -> EpisodeResults:
    columns: dict[str, list[float]] = {key: [] for key in ("success", "steps", "reward", "messages", "candidates")}
    for start in range(0, episodes, _MAX_BATCH):
        n = min(_MAX_BATCH, episodes - start)
        env = make_vec_env(env_name, n, seed=seed + start, **env_kwargs)
        obs = env.reset()
        finished: dict[int, dict] = {}
        kept_total, candidates_total = np.zeros(n), np.zeros(n)
        while len(finished) < n:
            actions, kept, candidates = _act(model, obs, deterministic)
            running = np.array([b not in finished for b in range(n)])
            kept_total += kept * running
            candidates_total += candidates * running
            obs, _, dones, infos = env.step(actions)
            if callback is not None:
                callback(env, running)
            for b in np.flatnonzero(dones):
                finished.setdefault(int(b), infos[b])
        n_agents = obs["obs"].shape[1]
        for b in range(n):
            info = finished[b]
            columns["success"].append(info["success"])
            columns["steps"].append(info["steps"])
            columns["reward"].append(info["mean_reward"])
            columns["messages"].append(kept_total[b] / (n_agents * info["steps"]))
            columns["candidates"].append(candidates_total[b] / (n_agents * info["steps"]))
    arrays = {key: np.array(values, dtype=bool if key == "success" else float) for key, values in columns.items()}
    arrays["steps"] = np.array(columns["steps"])
    return EpisodeResults(name, **arrays, team=scenario_class(env_name).team_label(env_kwargs))


def policy_pass(model: Any, obs: dict[str, np.ndarray], deterministic: bool) -> tuple[np.ndarray, Any]:
    """Actions ``(B, N)`` and, for a MACDPolicy, the ``CommOutput`` of the same forward pass (else None)."""

    policy = getattr(model, "policy", None)
    batch = obs["obs"].shape[0]
    if not isinstance(policy, MACDPolicy):
        actions, _ = model.predict(obs, deterministic=deterministic)
        return np.asarray(actions).reshape(batch, -1), None
    policy.set_training_mode(False)
    with th.no_grad(), policy.at_team_size(obs["obs"].shape[1]):
        obs_tensor, _ = policy.obs_to_tensor(obs)
        distribution, comm = policy.distribution_and_communication(obs_tensor, deterministic)
        actions = distribution.get_actions(deterministic=deterministic).cpu().numpy()
    return actions.reshape(batch, -1), comm


def _act(model: Any, obs: dict[str, np.ndarray], deterministic: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Actions, and per env the kept and in-range edges summed over agents (self excluded), from one pass.

    The edges come from the policy's own forward pass (a MACDPolicy); for any other model they are NaN.
    """
    off_diagonal = 1.0 - np.eye(obs["obs"].shape[1])
    candidates = (obs["comm"] * off_diagonal).sum(axis=(1, 2))
    actions, comm = policy_pass(model, obs, deterministic)
    if comm is None:
        return actions, np.full(len(candidates), np.nan), candidates
    kept = (comm.edges.cpu().numpy() * off_diagonal).sum(axis=(1, 2))
    return actions, kept, candidates


def welch_mark(sample: np.ndarray, baseline: np.ndarray, higher_is_better: bool, alpha: float = 0.05) -> str:
    """``+``/``=``/``-``: is ``sample`` significantly better / not different / worse than ``baseline``?"""
    sample, baseline = np.asarray(sample, dtype=float), np.asarray(baseline, dtype=float)
    if np.array_equal(sample, baseline) or (sample.std() == 0 and baseline.std() == 0 and sample.mean() == baseline.mean()):
        return "="
    if sample.std() == 0 and baseline.std() == 0:  # constant but different: the difference is certain
        p_value = 0.0
    else:
        with warnings.catch_warnings():  # nearly constant samples: scipy warns, the p-value is still right
            warnings.simplefilter("ignore", RuntimeWarning)
            p_value = stats.ttest_ind(sample, baseline, equal_var=False).pvalue
    if not p_value < alpha:
        return "="
    better = sample.mean() > baseline.mean()
    return "+" if better == higher_is_better else "-"


def _number(value: float) -> float | None:
    """Rounded for tables; NaN (not measured) becomes None: empty in CSV and markdown, null in JSON."""
    return None if not np.isfinite(value) else round(float(value), 3)


def results_table(results: list[EpisodeResults], baseline: EpisodeResults | None = None, fmt: str = "markdown") -> str:
    """The paper's table: one row per model, mean and std of success (%), steps and reward, t-test marks."""
    teams = any(result.team is not None for result in results)
    header = ["model", *(["team"] if teams else []), "episodes"]
    for metric in METRICS:
        header += [f"{metric} mean", f"{metric} std"]
    header += ["messages", "candidates", "kept fraction"]
    if baseline is not None:
        header += [f"t-test vs {baseline.name} ({'/'.join(METRICS)})"]
    rows = []
    for result in results:
        s = result.summary()
        row: list[Any] = [result.name, *([result.team] if teams else []), int(s["episodes"])]
        for metric in METRICS:
            row += [round(s[f"{metric}_mean"], 3), round(s[f"{metric}_std"], 3)]
        row += [_number(s["messages_mean"]), _number(s["candidates_mean"]), _number(s["kept_fraction"])]
        if baseline is not None:
            row.append(
                " ".join(
                    "base" if result is baseline else welch_mark(getattr(result, m), getattr(baseline, m), HIGHER_IS_BETTER[m])
                    for m in METRICS
                )
            )
        rows.append(row)
    if fmt == "json":
        return json.dumps([dict(zip(header, row)) for row in rows], indent=2)
    if fmt == "csv":
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        writer.writerow(header)
        writer.writerows(rows)
        return buffer.getvalue()
    if fmt != "markdown":
        raise ValueError(f"format must be markdown, csv or json, got {fmt!r}")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join("" if c is None else str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)
