"""Pictures of a policy at work: an episode as GIF or mp4, one agent's attention (paper Fig. 5), learning curves."""

from __future__ import annotations

import pathlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from PIL import Image

from sb3_macd.envs import make_scenario
from sb3_macd.envs.base import Scenario
from sb3_macd.envs.render import render_frame
from sb3_macd.evaluation import EVAL_SEED, policy_pass
from sb3_macd.extras import require
from sb3_macd.runs import RunDir, read_jsonl

#: what --render and --attention accept
VIDEO_SUFFIXES = (".gif", ".mp4")
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg")


@dataclass
class Step:
    """One state of an episode and what the policy did with it."""

    scenario: Scenario
    comm_in_range: np.ndarray  #: (N, N) 0/1, agents within communication range
    edges: np.ndarray | None  #: (N, N) kept edges of the policy's pass (None for non-MACD policies)
    attention: list[np.ndarray]  #: per hop, (N, N) attention averaged over heads
    success: bool  #: the episode has succeeded (final state only)
    final: bool


def episode(model: Any, env_name: str, env_kwargs: dict[str, Any], seed: int, deterministic: bool = True) -> Iterator[Step]:
    """Every state of one episode, the final one included, with the edges and attention the policy used there.

    Actions and edges come from one forward pass, so a stochastic policy's pictures show the edges it sampled.
    """
    scenario = make_scenario(env_name, n_envs=1, seed=seed, **env_kwargs)
    obs = {"obs": scenario.reset(), "comm": scenario.communication()}
    while True:
        actions, comm = policy_pass(model, obs, deterministic)
        edges = None if comm is None else comm.edges[0].cpu().numpy()
        attention = [] if comm is None else [hop[0].mean(0).cpu().numpy() for hop in comm.attention]
        yield Step(scenario, obs["comm"][0], edges, attention, success=False, final=False)
        result = scenario.step(actions)
        obs = {"obs": result.obs, "comm": result.comm}
        if result.terminated[0] or result.truncated[0]:
            _, comm = policy_pass(model, obs, deterministic)
            edges = None if comm is None else comm.edges[0].cpu().numpy()
            attention = [] if comm is None else [hop[0].mean(0).cpu().numpy() for hop in comm.attention]
            yield Step(scenario, obs["comm"][0], edges, attention, success=bool(result.terminated[0]), final=True)
            return


def check_output(path: str | pathlib.Path, suffixes: tuple[str, ...], what: str) -> pathlib.Path:
    """Fail before any work when ``path`` cannot be written as ``what`` (suffix, folder)."""
    path = pathlib.Path(path)
    if path.suffix.lower() not in suffixes:
        raise ValueError(f"{what} must end in {' or '.join(suffixes)}, got {path}")
    if not path.parent.is_dir():
        raise ValueError(f"{what}: folder {path.parent} does not exist")
    if path.suffix.lower() == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise ValueError("mp4 output needs imageio-ffmpeg: pip install imageio imageio-ffmpeg (or use .gif)") from None
    return path


def record_episode(
    model: Any,
    env_name: str,
    env_kwargs: dict[str, Any],
    path: str | pathlib.Path,
    seed: int = EVAL_SEED,
    fps: int = 8,
    deterministic: bool = True,
    show_comm_range: bool = False,
    show_detection: bool = True,
    hold_seconds: float = 1.5,
) -> int:
    """Write one episode to ``path`` (``.gif`` or ``.mp4``); the final frame is held. Return the episode's length."""
    path = check_output(path, VIDEO_SUFFIXES, "--render")
    frames = []
    for step in episode(model, env_name, env_kwargs, seed, deterministic):
        frames.append(
            render_frame(
                step.scenario,
                0,
                kept_edges=step.edges,
                success=step.success,
                show_comm_range=show_comm_range,
                show_detection=show_detection,
                legend=True,
            )
        )
    length = len(frames) - 1
    frames += [frames[-1]] * max(1, int(hold_seconds * fps))
    if path.suffix.lower() == ".gif":
        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    else:
        imageio = require("imageio.v2", "viz")

        # H.264 wants even sides; the frames are 480 x 524.
        with imageio.get_writer(path, fps=fps, codec="libx264", macro_block_size=4, quality=8) as writer:
            for frame in frames:
                writer.append_data(frame)
    return length


def _category_colours(kept: np.ndarray, in_range: np.ndarray, focus: int) -> tuple[list[str], list[str]]:
    colours, hatches = [], []
    for j in range(len(kept)):
        if j == focus:
            colours.append("black")
            hatches.append("")
        elif kept[j]:
            colours.append("tab:orange")
            hatches.append("")
        elif in_range[j]:
            colours.append("lightgrey")
            hatches.append("//")
        else:
            colours.append("white")
            hatches.append("..")
    return colours, hatches


def attention_plot(
    model: Any,
    env_name: str,
    env_kwargs: dict[str, Any],
    path: str | pathlib.Path,
    agent: int = 0,
    seed: int = EVAL_SEED,
    deterministic: bool = True,
    over_episode: bool = True,
) -> np.ndarray:
    """``agent``'s attention at the step where it has the most agents in range: the scene (focus agent ringed),
    one panel per hop (heads averaged) with kept, dropped and out-of-range agents told apart and, with
    ``over_episode``, the distribution of its last-hop attention per agent over the whole episode (Fig. 5).
    Return the last-hop attention row at the chosen step."""
    matplotlib = require("matplotlib", "viz")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = check_output(path, FIGURE_SUFFIXES, "--attention")
    best = None
    history: list[tuple[np.ndarray, np.ndarray]] = []  # (last-hop attention row, kept row) per step
    for step in episode(model, env_name, env_kwargs, seed, deterministic):
        n = step.scenario.n_agents
        if not 0 <= agent < n:
            raise ValueError(f"--agent must be in 0..{n - 1}, got {agent}")
        if step.edges is None:
            raise ValueError("the attention figure needs a MACDPolicy model (MACD-RL or a baseline built with it)")
        rows = [hop[agent] for hop in step.attention] or [np.eye(n)[agent]]
        history.append((rows[-1], step.edges[agent] > 0))
        in_range = int(step.comm_in_range[agent].sum())
        if best is None or in_range > best[0]:
            frame = render_frame(step.scenario, 0, kept_edges=step.edges, success=step.success, highlight=agent, legend=True)
            best = (in_range, rows, step.edges[agent] > 0, step.comm_in_range[agent] > 0, frame, int(step.scenario.t[0]))
    _, rows, kept, in_range, frame, t = best
    n_panels = 1 + len(rows) + (1 if over_episode else 0)
    fig, axes = plt.subplots(1, n_panels, figsize=(4.6 * n_panels, 4.8))
    axes[0].imshow(frame)
    axes[0].set_axis_off()
    axes[0].set_title(f"step {t}: agent {agent} ringed")
    colours, hatches = _category_colours(kept, in_range, agent)
    for hop, (ax, row) in enumerate(zip(axes[1 : 1 + len(rows)], rows)):
        _hop_panel(ax, row, colours, hatches)
        ax.set_title(f"agent {agent}, hop {hop + 1} of {len(rows)}")
    if over_episode:
        _episode_panel(axes[-1], history, agent)
    fig.legend(handles=_legend_handles(agent), loc="lower center", ncol=4, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return rows[-1]


def _hop_panel(ax: Any, row: np.ndarray, colours: list, hatches: list) -> None:
    """One hop's attention row as bars, with a marker under every agent telling kept, dropped and out of range."""
    labels = [str(j) for j in range(len(row))]
    ax.bar(labels, row, color=colours, hatch=hatches, edgecolor="dimgrey")
    # A marker under every agent, so that those with no attention still show what they were.
    style = {"black": ("s", "black"), "tab:orange": ("s", "tab:orange"), "lightgrey": ("x", "dimgrey")}
    for j in range(len(row)):
        marker, colour = style.get(colours[j], ("o", "dimgrey"))
        if marker == "o":
            ax.scatter([j], [-0.035], marker="o", s=28, facecolors="none", edgecolors=colour, clip_on=False)
        else:
            ax.scatter([j], [-0.035], marker=marker, s=28, c=colour, linewidths=1.2, clip_on=False)
    ax.axhline(0, color="dimgrey", linewidth=0.6)
    ax.set_ylim(-0.07, 1)
    ax.set_xlabel("agent")
    ax.set_ylabel("attention (mean over heads)")


def _episode_panel(ax: Any, history: list[tuple[np.ndarray, np.ndarray]], agent: int) -> None:
    """The last hop's attention to each agent over the episode, on the steps it was kept, and the share kept."""
    attention = np.stack([h[0] for h in history])
    kept_history = np.stack([h[1] for h in history])
    data = [attention[kept_history[:, j], j] for j in range(attention.shape[1])]
    ax.boxplot([d if len(d) else [np.nan] for d in data], tick_labels=[str(j) for j in range(attention.shape[1])])
    for j, fraction in enumerate(kept_history.mean(0)):
        ax.text(j + 1, 1.02, f"{fraction:.0%}", ha="center", va="bottom", fontsize=7, color="tab:orange", rotation=90)
    ax.set_ylim(0, 1.2)
    ax.set_xlabel("agent (orange: share of steps kept)")
    ax.set_title(f"agent {agent}'s last-hop attention over {len(history)} steps")


def _legend_handles(agent: int) -> list:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    return [
        Patch(color="black", label=f"agent {agent} itself"),
        Patch(color="tab:orange", label="kept neighbour"),
        Line2D([], [], marker="x", color="dimgrey", linestyle="none", label="in range, dropped (no attention)"),
        Line2D([], [], marker="o", markerfacecolor="none", color="dimgrey", linestyle="none", label="out of range"),
    ]


def read_evaluations(model_path: str | pathlib.Path) -> list[dict[str, Any]]:
    """The ``evaluations.jsonl`` of the run a model belongs to (beside it, or one folder up for checkpoints)."""
    model_path = pathlib.Path(model_path)
    for folder in (model_path.parent, model_path.parent.parent):
        candidate = RunDir(folder).evaluations_file
        if candidate.is_file():
            return read_jsonl(candidate)
    sibling = model_path.with_name(model_path.stem + ".evaluations.jsonl")  # models/<name>.evaluations.jsonl
    if sibling.is_file():
        return read_jsonl(sibling)
    raise ValueError(f"no evaluations.jsonl found for {model_path}: --plot needs a run folder made by train.py")


def learning_curves_plot(curves: dict[str, list[dict[str, Any]]], path: str | pathlib.Path) -> None:
    """Evaluation success and steps against timesteps, one line per run (labels are the keys)."""
    matplotlib = require("matplotlib", "viz")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = check_output(path, FIGURE_SUFFIXES, "--plot")
    from matplotlib.ticker import EngFormatter, MaxNLocator

    fig, (ax_success, ax_steps) = plt.subplots(1, 2, figsize=(11, 4.2))
    for label, rows in curves.items():
        steps = [r["timesteps"] for r in rows]
        ax_success.plot(steps, [100 * r["success"] for r in rows], marker=".", label=label)
        ax_steps.plot(steps, [r["steps"] for r in rows], marker=".", label=label)
        # each team size (a curriculum stage) is marked where its evaluations start, with its N
        for before, row in zip([None, *rows[:-1]], rows):
            if row.get("team_size") is not None and (before is None or before.get("team_size") != row["team_size"]):
                for ax in (ax_success, ax_steps):
                    ax.axvline(row["timesteps"], color="0.8", lw=0.8, zorder=0)
                ax_success.annotate(f"N={row['team_size']}", (row["timesteps"], 100), fontsize=7, color="0.4",
                                    xytext=(2, -10), textcoords="offset points")  # fmt: skip
    ax_success.set_ylabel("evaluation success (%)")
    ax_steps.set_ylabel("evaluation episode length (steps)")
    for ax in (ax_success, ax_steps):
        ax.set_xlabel("timesteps")
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 1.5M, not 1500000 running into its neighbours
        ax.xaxis.set_major_locator(MaxNLocator(6))
        ax.grid(alpha=0.3)
    ax_success.set_ylim(-2, 102)
    ax_success.legend(fontsize=8)
    fig.suptitle("evaluation during training (validation seeds, deterministic; N: the team size evaluated)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
