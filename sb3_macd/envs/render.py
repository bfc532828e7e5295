"""``rgb_array`` frames of a scenario: entities, ranges, kept and dropped communication edges, step and success.

What a frame shows (the legend strip at the bottom says the same):

- learning agents on top, numbered: blue (navigation) or red (predators); preys green, landmarks grey
  squares, obstacles black;
- communication between agents in range: kept edges bold orange, in-range edges the filter dropped dashed grey;
- optionally each agent's detection range (grey circle) and communication range (orange circle);
- the step counter, and a green "success" banner once the episode has succeeded.
"""

from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from sb3_macd.envs.base import Scenario

_AGENT = (45, 95, 215)
_PREDATOR = (205, 50, 50)
_PREY = (60, 170, 75)
_LANDMARK = (150, 150, 150)
_OBSTACLE = (35, 35, 35)
_DETECTION = (215, 215, 230)
_COMM_RANGE = (240, 200, 160)
_DROPPED = (150, 150, 150)
_KEPT = (240, 130, 20)
_SUCCESS = (30, 150, 60)
_LEGEND_HEIGHT = 44


def _font(size: int) -> ImageFont.ImageFont:
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: one bitmap size
        return ImageFont.load_default()


def _dashed_line(draw: ImageDraw.ImageDraw, a: tuple[float, float], b: tuple[float, float], dash: float = 6.0, **kw) -> None:
    length = math.dist(a, b)
    if length == 0:
        return
    steps = max(1, int(length // dash))
    for k in range(0, steps, 2):
        t0, t1 = k / steps, min(1.0, (k + 1) / steps)
        draw.line(
            [(a[0] + (b[0] - a[0]) * t0, a[1] + (b[1] - a[1]) * t0), (a[0] + (b[0] - a[0]) * t1, a[1] + (b[1] - a[1]) * t1)],
            **kw,
        )


def render_frame(
    scenario: Scenario,
    env_index: int = 0,
    kept_edges: np.ndarray | None = None,
    size: int = 480,
    show_detection: bool = True,
    show_comm_range: bool = False,
    success: bool = False,
    legend: bool = False,
    highlight: int | None = None,
) -> np.ndarray:
    """Draw env ``env_index`` of ``scenario`` as a ``(size + legend, size, 3)`` uint8 image.

    :param kept_edges: N x N 0/1 mask of the edges the policy kept (None: every in-range edge is drawn kept)
    :param show_detection: draw each agent's detection range
    :param show_comm_range: draw each agent's communication range
    :param success: draw the "success" banner
    :param legend: add the legend strip under the arena (episode videos and figures do; env.render() does not)
    :param highlight: an agent to ring (the focus agent of an attention plot)
    """
    half = 1.5 * scenario.arena_size
    scale = size / (2 * half)

    def px(p: np.ndarray) -> tuple[float, float]:
        return (float((p[0] + half) * scale), float((half - p[1]) * scale))

    image = Image.new("RGB", (size, size + (_LEGEND_HEIGHT if legend else 0)), (255, 255, 255))
    draw = ImageDraw.Draw(image)
    a = scenario.arena_size
    draw.rectangle([px(np.array([-a, a])), px(np.array([a, -a]))], outline=(210, 210, 210))
    _draw_ranges(draw, scenario, env_index, px, scale, show_detection, show_comm_range)
    # Landmarks, preys and obstacles first, then the edges, then the agents on top.
    _draw_entities(draw, scenario, env_index, px, scale)
    _draw_edges(draw, scenario, env_index, px, kept_edges)
    _draw_agents(draw, scenario, env_index, px, scale, _font(max(10, int(size / 40))), highlight)
    header = _font(max(12, int(size / 30)))
    draw.text((8, 6), f"step {int(scenario.t[env_index])}", fill=(0, 0, 0), font=header)
    if success:
        draw.rectangle([size - 108, 4, size - 6, 30], fill=_SUCCESS)
        draw.text((size - 57, 17), "success", fill=(255, 255, 255), font=header, anchor="mm")
    if legend:
        _draw_legend(draw, size, scenario.name == "predator_prey")
    return np.asarray(image)


def _draw_ranges(draw: ImageDraw.ImageDraw, scenario: Scenario, b: int, px, scale: float, detection: bool, comm: bool) -> None:
    """Each agent's detection range and communication range, as asked."""
    for i in range(scenario.n_agents):
        x, y = px(scenario.world.pos[b, i])
        for shown, radius, colour in (
            (detection, scenario.detection_range, _DETECTION),
            (comm, scenario.comm_range, _COMM_RANGE),
        ):
            if shown:
                r = radius * scale
                draw.ellipse([x - r, y - r, x + r, y + r], outline=colour)


def _draw_entities(draw: ImageDraw.ImageDraw, scenario: Scenario, b: int, px, scale: float) -> None:
    """Landmarks (squares), or preys and obstacles (discs), of env ``b``."""
    w, predator = scenario.world, scenario.name == "predator_prey"
    for e in range(scenario.n_agents, w.n_entities):
        if not w.active[b, e]:
            continue
        x, y = px(w.pos[b, e])
        r = max(float(w.size[e] * scale), 3.0)
        if predator and w.movable[e]:
            draw.ellipse([x - r, y - r, x + r, y + r], fill=_PREY, outline=(20, 90, 30), width=2)
        elif predator:
            draw.ellipse([x - r, y - r, x + r, y + r], fill=_OBSTACLE)
        else:
            draw.rectangle([x - r, y - r, x + r, y + r], fill=_LANDMARK)


def _draw_edges(draw: ImageDraw.ImageDraw, scenario: Scenario, b: int, px, kept_edges: np.ndarray | None) -> None:
    """Every in-range pair: bold when kept (either direction; all when ``kept_edges`` is None), dashed when dropped."""
    pos, n = scenario.world.pos[b], scenario.n_agents
    comm = scenario.communication(np.array([b]))[0]
    for i in range(n):
        for j in range(i + 1, n):
            if not comm[i, j]:
                continue
            if kept_edges is None or bool(kept_edges[i, j] or kept_edges[j, i]):
                draw.line([px(pos[i]), px(pos[j])], fill=_KEPT, width=4)
            else:
                _dashed_line(draw, px(pos[i]), px(pos[j]), fill=_DROPPED, width=2)


def _draw_agents(draw: ImageDraw.ImageDraw, scenario: Scenario, b: int, px, scale: float, font, highlight: int | None) -> None:
    """The learning agents on top, numbered; ``highlight`` ringed."""
    w = scenario.world
    fill = _PREDATOR if scenario.name == "predator_prey" else _AGENT
    for i in range(scenario.n_agents):
        if not w.active[b, i]:
            continue
        x, y = px(w.pos[b, i])
        r = max(float(w.size[i] * scale), 6.0)
        draw.ellipse([x - r, y - r, x + r, y + r], fill=fill, outline=(255, 255, 255), width=1)
        if highlight == i:
            draw.ellipse([x - r - 5, y - r - 5, x + r + 5, y + r + 5], outline=(0, 0, 0), width=3)
        draw.text((x, y), str(i), fill=(255, 255, 255), font=font, anchor="mm")


def _draw_legend(draw: ImageDraw.ImageDraw, size: int, predator: bool) -> None:
    font = _font(max(10, int(size / 42)))
    y0 = size + 6
    draw.line([(0, size), (size, size)], fill=(220, 220, 220))
    x = 8
    items = [("predator" if predator else "agent", "agent"), ("prey" if predator else "landmark", "target")]
    if predator:
        items.append(("obstacle", "obstacle"))
    items += [("kept edge", "kept"), ("dropped (in range)", "dropped")]
    for label, kind in items:
        cy = y0 + 8
        if kind == "agent":
            draw.ellipse([x, cy - 6, x + 12, cy + 6], fill=_PREDATOR if predator else _AGENT)
        elif kind == "target" and predator:
            draw.ellipse([x, cy - 6, x + 12, cy + 6], fill=_PREY)
        elif kind == "target":
            draw.rectangle([x, cy - 6, x + 12, cy + 6], fill=_LANDMARK)
        elif kind == "obstacle":
            draw.ellipse([x, cy - 6, x + 12, cy + 6], fill=_OBSTACLE)
        elif kind == "kept":
            draw.line([(x, cy), (x + 22, cy)], fill=_KEPT, width=4)
        else:
            _dashed_line(draw, (x, cy), (x + 22, cy), dash=4, fill=_DROPPED, width=2)
        x += 28 if kind in ("kept", "dropped") else 16
        draw.text((x, cy), label, fill=(40, 40, 40), font=font, anchor="lm")
        x += int(draw.textlength(label, font=font)) + 14
    note = "grey circles: detection range; orange circles: communication range (when shown)"
    draw.text((8, y0 + 26), note, fill=(120, 120, 120), font=font, anchor="lm")
