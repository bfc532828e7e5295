"""``rgb_array`` frames of a scenario: entities, detection and communication ranges, kept edges."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from sb3_macd.envs.base import Scenario

_AGENT = (60, 110, 220)
_PREY = (70, 180, 80)
_LANDMARK = (120, 120, 120)
_OBSTACLE = (40, 40, 40)
_RANGE = (225, 225, 235)
_COMM = (200, 200, 200)
_KEPT = (240, 140, 30)


def render_frame(scenario: Scenario, env_index: int = 0, kept_edges: np.ndarray | None = None, size: int = 480) -> np.ndarray:
    """Draw env ``env_index`` of ``scenario`` as an ``(size, size, 3)`` uint8 image.

    Learning agents are blue (predators red-rimmed), preys green, landmarks grey, obstacles black; the faint
    circle around each agent is its detection range. Grey lines join agents in communication range;
    orange lines are ``kept_edges`` (an N x N 0/1 mask, e.g. the CDN's selection) when given.
    """
    w = scenario.world
    half = 1.5 * scenario.arena_size
    scale = size / (2 * half)

    def px(p: np.ndarray) -> tuple[float, float]:
        return (float((p[0] + half) * scale), float((half - p[1]) * scale))

    image = Image.new("RGB", (size, size), (255, 255, 255))
    draw = ImageDraw.Draw(image)
    a = scenario.arena_size
    draw.rectangle([px(np.array([-a, a])), px(np.array([a, -a]))], outline=(210, 210, 210))
    n = scenario.n_agents
    pos = w.pos[env_index]
    for i in range(n):
        x, y = px(pos[i])
        r = scenario.detection_range * scale
        draw.ellipse([x - r, y - r, x + r, y + r], outline=_RANGE)
    comm = scenario.communication(np.array([env_index]))[0]
    for i in range(n):
        for j in range(i + 1, n):
            if comm[i, j]:
                kept = kept_edges is not None and (kept_edges[i, j] or kept_edges[j, i])
                draw.line([px(pos[i]), px(pos[j])], fill=_KEPT if kept else _COMM, width=3 if kept else 1)
    predator = scenario.name == "predator_prey"
    for e in range(w.n_entities):
        if not w.active[env_index, e]:
            continue
        if e < n:
            color, outline = _AGENT, ((200, 40, 40) if predator else None)
        elif predator:
            color, outline = (_PREY, None) if w.movable[e] else (_OBSTACLE, None)
        else:
            color, outline = _LANDMARK, None
        x, y = px(pos[e])
        r = max(float(w.size[e] * scale), 2.0)
        draw.ellipse([x - r, y - r, x + r, y + r], fill=color, outline=outline, width=2)
    return np.asarray(image)
