"""Pictures of a policy at work: an episode as a GIF with kept edges, and one agent's attention (paper Fig. 5)."""

from __future__ import annotations

from typing import Any

import numpy as np
from PIL import Image

from sb3_macd.envs.render import render_frame
from sb3_macd.envs.vec import make_vec_env
from sb3_macd.evaluation import EVAL_SEED


def _episode(model: Any, env_name: str, env_kwargs: dict[str, Any], seed: int):
    """Yield (scenario, observation, communication output) for every step of one deterministic episode."""
    env = make_vec_env(env_name, 1, seed=seed, **env_kwargs)
    obs = env.reset()
    while True:
        comm = model.policy.communication(obs, deterministic=True)
        yield env.scenario, obs, comm
        actions, _ = model.predict(obs, deterministic=True)
        obs, _, dones, _ = env.step(actions)
        if dones[0]:
            return


def record_episode(
    model: Any, env_name: str, env_kwargs: dict[str, Any], path: str, seed: int = EVAL_SEED, fps: int = 8
) -> int:
    """Write one episode to ``path`` as an animated GIF (kept communication edges in orange); return its length."""
    frames = []
    for scenario, _, comm in _episode(model, env_name, env_kwargs, seed):
        edges = comm.edges[0].cpu().numpy()
        frames.append(Image.fromarray(render_frame(scenario, 0, kept_edges=edges)))
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return len(frames)


def attention_plot(
    model: Any, env_name: str, env_kwargs: dict[str, Any], path: str, agent: int = 0, seed: int = EVAL_SEED
) -> np.ndarray:
    """Plot ``agent``'s last-hop attention (mean over heads) over all agents, at the episode step where it has
    the most agents in communication range; kept neighbours are coloured. Return the attention row."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    best = None
    for scenario, obs, comm in _episode(model, env_name, env_kwargs, seed):
        if not 0 <= agent < scenario.n_agents:
            raise ValueError(f"--agent must be in 0..{scenario.n_agents - 1}, got {agent}")
        in_range = int(obs["comm"][0, agent].sum())
        if best is None or in_range > best[0]:
            frame = render_frame(scenario, 0, kept_edges=comm.edges[0].cpu().numpy())
            best = (in_range, comm, frame, int(scenario.t[0]))
    _, comm, frame, step = best
    if comm.attention:
        attention = comm.attention[-1][0].mean(0)[agent].cpu().numpy()
    else:  # no hops: all weight on itself
        attention = np.eye(comm.edges.shape[-1])[agent]
    kept = comm.edges[0, agent].cpu().numpy() > 0
    fig, (ax_scene, ax_bar) = plt.subplots(1, 2, figsize=(10, 4.5))
    ax_scene.imshow(frame)
    ax_scene.set_axis_off()
    ax_scene.set_title(f"step {step}: kept edges in orange")
    labels = [str(i) for i in range(len(attention))]
    ax_bar.bar(labels, attention, color=np.where(kept, "tab:orange", "lightgrey"))
    ax_bar.set_xlabel("agent")
    ax_bar.set_ylabel("attention (last hop, mean over heads)")
    ax_bar.set_title(f"attention of agent {agent}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return attention
