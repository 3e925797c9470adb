"""Drawing one world of a batched env as an RGB frame, and saving episodes as GIF."""

from __future__ import annotations

import colorsys
from pathlib import Path
from typing import Sequence

import numpy as np
import torch
from PIL import Image, ImageDraw

from . import geometry

_BACKGROUND = (250, 250, 245)
_GRID = (225, 225, 220)
_OBSTACLE = (70, 70, 75)
_PREY = (220, 30, 40)
_TEXT = (20, 20, 20)


def predator_colours(n: int) -> list[tuple[int, int, int]]:
    """n distinct colours for predators, away from the prey's red."""
    out = []
    for i in range(n):
        h = 0.12 + 0.8 * i / max(n, 1)
        r, g, b = colorsys.hsv_to_rgb(h, 0.75, 0.85)
        out.append((int(r * 255), int(g * 255), int(b * 255)))
    return out


def render_frame(
    env,
    world: int = 0,
    cell: int = 20,
    show_views: bool = False,
    predator_actions: torch.Tensor | None = None,
    caption: str | None = None,
) -> np.ndarray:
    """An RGB frame (height*cell [+ caption], width*cell, 3) uint8 of world ``world``.

    ``predator_actions`` (E, N), when given, draws each attack of the step as a
    line from the attacker to the cells it hits. ``show_views`` outlines each
    predator's visible cells.
    """
    cfg = env.config
    H, W, s = cfg.height, cfg.width, cfg.predator_size
    top = 18 if caption else 0
    img = Image.new("RGB", (W * cell, H * cell + top), _BACKGROUND)
    draw = ImageDraw.Draw(img, "RGBA")
    for r in range(H + 1):
        draw.line([(0, top + r * cell), (W * cell, top + r * cell)], fill=_GRID)
    for c in range(W + 1):
        draw.line([(c * cell, top), (c * cell, top + H * cell)], fill=_GRID)

    def box(r, c, h=1, w=1, inset=0):
        return [c * cell + inset, top + r * cell + inset, (c + w) * cell - inset - 1, top + (r + h) * cell - inset - 1]

    for r, c in env.obstacles[world].nonzero().tolist():
        draw.rectangle(box(r, c), fill=_OBSTACLE)
    colours = predator_colours(cfg.num_predators)
    ppos = env.predator_pos[world].tolist()
    if show_views:
        mask = geometry.view_mask(cfg.predator_view_radius, s)
        R = cfg.predator_view_radius
        for i, (r, c) in enumerate(ppos):
            for dr, dc in mask.nonzero().tolist():
                rr, cc = r - R + dr, c - R + dc
                if 0 <= rr < H and 0 <= cc < W:
                    draw.rectangle(box(rr, cc), fill=colours[i] + (28,))
    for i, (r, c) in enumerate(ppos):
        draw.rectangle(box(r, c, s, s, inset=2), fill=colours[i], outline=(0, 0, 0))
    for j, (r, c) in enumerate(env.prey_pos[world].tolist()):
        if bool(env.prey_alive[world, j]):
            draw.ellipse(box(r, c, inset=3), fill=_PREY, outline=(0, 0, 0))
    if predator_actions is not None:
        off = geometry.attack_offsets(s)
        for i, a in enumerate(predator_actions[world].tolist()):
            if a >= 9:
                r, c = ppos[i]
                start = ((c + s / 2) * cell, top + (r + s / 2) * cell)
                for dr, dc in {tuple(x) for x in off[a - 9].tolist()}:
                    end = ((c + dc + 0.5) * cell, top + (r + dr + 0.5) * cell)
                    draw.line([start, end], fill=colours[i], width=max(2, cell // 6))
    if caption:
        draw.text((4, 3), caption, fill=_TEXT)
    return np.asarray(img)


def save_gif(frames: Sequence[np.ndarray], path: str | Path, fps: int = 8) -> Path:
    """Write frames as an animated GIF (parent folders created); returns the path."""
    if not frames:
        raise ValueError("save_gif needs at least one frame")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(f) for f in frames]
    tmp = path.with_name(path.name + ".tmp")
    images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    tmp.replace(path)
    return path
