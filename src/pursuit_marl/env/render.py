"""Drawing one world of a batched env as an RGB frame, showing frames in a window, and saving episodes as
animated GIF or PNG."""

from __future__ import annotations

import colorsys
import contextlib
import os
import sys
import warnings
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import torch
from PIL import Image, ImageDraw

from ..errors import ConfigError
from ..deprecations import module_getattr
from . import geometry

_BACKGROUND = (250, 250, 245)
_GRID = (225, 225, 220)
_OBSTACLE = (70, 70, 75)
_PREY = (220, 30, 40)
_TEXT = (20, 20, 20)
_CAPTURE = (255, 190, 0)
_ONE_LINE_WIDTH = 240  # pixels a caption of step, return and captures needs on one line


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
    captured: torch.Tensor | None = None,
) -> np.ndarray:
    """An RGB frame (height*cell [+ caption], width*cell, 3) uint8 of world ``world``.

    ``env`` is anything with the env's ``config``, ``obstacles``, ``predator_pos``,
    ``prey_pos`` and ``prey_alive`` (a :class:`PursuitEnv`, or a snapshot of one).
    ``predator_actions`` (E, N), when given, draws each attack of the step as a
    line from the attacker to the cells it hits; ``captured`` (E, M) bool rings
    the prey those attacks capture. ``show_views`` shades each predator's
    visible cells.
    """
    check_render_options(cell=cell)
    cfg = env.config
    H, W, s = cfg.height, cfg.width, cfg.predator_size
    # narrow frames get a two-line caption, decided by the width alone so that every frame of a world
    # has the same size (an animation's frames must)
    two_lines = W * cell < _ONE_LINE_WIDTH
    top = (30 if two_lines else 18) if caption else 0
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
        _shade_views(draw, box, cfg, ppos, colours)
    for i, (r, c) in enumerate(ppos):
        draw.rectangle(box(r, c, s, s, inset=2), fill=colours[i], outline=(0, 0, 0))
    for j, (r, c) in enumerate(env.prey_pos[world].tolist()):
        if bool(env.prey_alive[world, j]):
            draw.ellipse(box(r, c, inset=3), fill=_PREY, outline=(0, 0, 0))
    if predator_actions is not None:
        _draw_attacks(draw, s, ppos, predator_actions[world].tolist(), colours, cell, top)
    if captured is not None:
        for j in captured[world].nonzero().flatten().tolist():
            r, c = env.prey_pos[world, j].tolist()
            for k, colour in enumerate((_CAPTURE, _TEXT)):  # a thick gold ring, outlined so it shows on any cell
                draw.ellipse(box(r, c, inset=-cell // 4 - k), outline=colour, width=max(2, cell // 5) if k == 0 else 1)
    if caption:
        draw.text((4, 3), _wrap(caption, two_lines), fill=_TEXT, spacing=2)
    return np.asarray(img)


def _shade_views(draw: ImageDraw.ImageDraw, box, cfg, ppos: list, colours: list) -> None:
    """Shade each predator's visible cells (at positions ``ppos``) in its colour; ``box(r, c)``: a cell's pixels."""
    mask = geometry.view_mask(cfg.predator_view_radius, cfg.predator_size)
    R = cfg.predator_view_radius
    for i, (r, c) in enumerate(ppos):
        for dr, dc in mask.nonzero().tolist():
            rr, cc = r - R + dr, c - R + dc
            if 0 <= rr < cfg.height and 0 <= cc < cfg.width:
                draw.rectangle(box(rr, cc), fill=colours[i] + (28,))


def _draw_attacks(draw: ImageDraw.ImageDraw, s: int, ppos: list, actions: list, colours: list, cell: int,
                  top: int) -> None:
    """Each attack among the predators' ``actions`` as lines from the attacker (size ``s``) to the cells it hits."""
    off = geometry.attack_offsets(s)
    for i, a in enumerate(actions):
        if a >= 9:
            r, c = ppos[i]
            start = ((c + s / 2) * cell, top + (r + s / 2) * cell)
            for dr, dc in {tuple(x) for x in off[a - 9].tolist()}:
                end = ((c + dc + 0.5) * cell, top + (r + dr + 0.5) * cell)
                draw.line([start, end], fill=colours[i], width=max(2, cell // 6))


def _wrap(caption: str, two_lines: bool) -> str:
    """The caption's parts (separated by two spaces) on one line, or split over two."""
    parts = caption.split("  ")
    if not two_lines or len(parts) < 2:
        return caption
    half = (len(parts) + 1) // 2
    return "  ".join(parts[:half]) + "\n" + "  ".join(parts[half:])


#: matplotlib's built-in backends that draw to files or memory, never to a window.
_NON_INTERACTIVE = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}
#: Backends of X11/Wayland toolkits: on Linux they need a display to open a window.
_NEEDS_DISPLAY = ("tk", "qt", "gtk", "wx")


def no_window_reason(backend: str, environ: Mapping[str, str], platform: str) -> str | None:
    """Why matplotlib's ``backend`` cannot open a window here (None where it can try), in a few words."""
    name = backend.lower()
    headless = platform.startswith("linux") and not (environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"))
    no_display = "there is no display (DISPLAY and WAYLAND_DISPLAY are not set)"
    if name in _NON_INTERACTIVE or "inline" in name:  # "inline": Jupyter's backend draws into the notebook
        return (f"matplotlib's backend is {backend!r}, which opens no windows, and {no_display}" if headless else
                f"matplotlib's backend is {backend!r}, which opens no windows (matplotlib falls back to it where it "
                "cannot use the display; MPLBACKEND names another, such as TkAgg or QtAgg)")
    if headless and name.startswith(_NEEDS_DISPLAY):
        return f"{no_display} for matplotlib's {backend!r} backend"
    return None


class FrameWindow:
    """Frames shown one after another in a matplotlib window: what ``render_mode="human"`` draws in.

    matplotlib's pyplot is imported at the first frame, so envs that never show one do not pay for it. Where
    no window can open (a backend that draws none, such as Agg; no display; the GUI toolkit failing to
    start), the first frame warns once, in one line, and the frames after it are dropped: a headless run
    goes on as it would without ``render_mode``.
    """

    def __init__(self, title: str, fps: int):
        self.title, self.fps = title, fps
        self.unavailable = False
        self._figure = self._image = None

    def show(self, frame: np.ndarray) -> None:
        """Draw ``frame`` (an RGB array) in the window, opening it first, and wait 1/fps seconds."""
        if self.unavailable:
            return
        import matplotlib.pyplot as plt

        if self._figure is None or not plt.fignum_exists(self._figure.number):  # first frame, or closed by hand
            if not self._open(plt, frame):
                return
        else:
            self._image.set_data(frame)
            self._figure.canvas.draw_idle()
        # runs the toolkit's events (so the window repaints and answers) and paces the game at fps
        self._figure.canvas.start_event_loop(1 / self.fps)

    def close(self) -> None:
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = self._image = None

    def _open(self, plt, frame: np.ndarray) -> bool:
        reason = no_window_reason(plt.get_backend(), os.environ, sys.platform)
        if reason is None:
            try:
                figure = plt.figure(self.title, figsize=(frame.shape[1] / 100, frame.shape[0] / 100), dpi=100)
                axes = figure.add_axes((0, 0, 1, 1))
                axes.set_axis_off()
                self._image = axes.imshow(frame, interpolation="nearest")
                figure.show()
            except Exception as err:  # each toolkit fails in its own way (TclError, ImportError, RuntimeError)
                message = str(err).splitlines()[0] if str(err) else ""
                reason = f"the window did not open ({type(err).__name__}{': ' + message if message else ''})"
            else:
                self._figure = figure
                return True
        self.unavailable = True
        # stacklevel 4: the warning points at the caller of env.render() / env.step() / env.reset()
        warnings.warn(f"render_mode='human' shows no window here: {reason}; the game goes on without one",
                      stacklevel=4)
        return False


#: File suffixes an episode can be saved as, and the format written: PNG is an animated PNG (APNG),
#: which browsers and most viewers play like a GIF, with exact colours.
ANIMATION_FORMATS = {".gif": "GIF", ".png": "PNG"}
#: Frame rates a GIF can show: its frame delays are counted in 10 ms, and viewers slow delays under 20 ms down.
FPS_RANGE = (1, 50)
CELL_RANGE = (4, 100)
HOLD = 4


def check_render_options(path: str | Path | None = None, fps: int | None = None, cell: int | None = None) -> None:
    """Raise a ConfigError naming a bad output name, frame rate or cell size (checked before an episode is played)."""
    if path is not None and Path(path).suffix.lower() not in ANIMATION_FORMATS:
        raise ConfigError(f"cannot save an episode as {Path(path).name!r}: the name must end in "
                          f"{' or '.join(ANIMATION_FORMATS)} (an animated PNG)")
    for name, value, (lo, hi) in (("fps", fps, FPS_RANGE), ("cell", cell, CELL_RANGE)):
        if value is not None and not (isinstance(value, int) and lo <= value <= hi):
            raise ConfigError(f"{name} must be an integer from {lo} to {hi}, got {value!r}")


def save_animation(frames: Sequence[np.ndarray], path: str | Path, fps: int = 8, hold: Sequence[int] = ()) -> Path:
    """Write frames as an animated GIF or PNG, by the path's suffix (parent folders created); returns the path.

    The frames at the indices ``hold`` (a capture, say) stay on screen :data:`HOLD` times longer.
    Written to a temporary sibling and renamed, so a failed write leaves no partial file.
    """
    if not frames:
        raise ValueError("save_animation needs at least one frame")
    check_render_options(path, fps)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(f) for f in frames]
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        held = set(hold)
        durations = [round(1000 / fps) * (HOLD if i in held else 1) for i in range(len(images))]
        images[0].save(tmp, format=ANIMATION_FORMATS[path.suffix.lower()], save_all=True, append_images=images[1:],
                       duration=durations, loop=0)
        tmp.replace(path)
    except BaseException as err:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        if isinstance(err, OSError):  # name the file asked for, not the temporary one
            raise OSError(err.errno, err.strerror, str(path)) from None
        raise
    return path


__getattr__ = module_getattr(__name__, {"save_gif": ("save_animation", save_animation)})  # the older name
