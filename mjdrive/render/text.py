"""Text burnt into frames: lines rasterised by Pillow's FreeType, cached per line.

Pillow comes with imageio, a core dependency, so an env-only install (no matplotlib) burns
text too. The font is Pillow's bundled default at the asked size; a HUD line is cheap once
its bitmap is cached (docs/RENDERING.md, "Overlay and text"; docs/benchmarks/render_speed.txt).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["burn_text", "text_lines"]


@functools.lru_cache(maxsize=4)
def _font(px: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=px)


@functools.lru_cache(maxsize=512)
def _line_mask(line: str, px: int) -> np.ndarray:
    """Antialiased coverage (H, W) float32 in [0, 1] of one line of text.

    Every line of one size has the same height (the font's ascent + descent), so lines stack
    evenly whatever letters they hold.
    """
    from PIL import Image, ImageDraw

    font = _font(px)
    ascent, descent = font.getmetrics()
    left, _, right, _ = font.getbbox(line or " ")
    img = Image.new("L", (max(1, right - min(left, 0)), ascent + descent), 0)
    ImageDraw.Draw(img).text((-min(left, 0), 0), line, fill=255, font=font)
    return np.asarray(img, dtype=np.float32) / 255.0


def text_lines(text: str | Mapping[str, Any] | Sequence[str]) -> list[str]:
    """The lines :func:`burn_text` draws for ``text``.

    Args:
        text: a string (newlines split lines), a ``{label: value}`` dict (floats printed
            with one decimal) or a list of lines.

    Returns:
        One string per line.
    """
    if isinstance(text, str):
        return text.splitlines() or [""]
    if isinstance(text, Mapping):
        lines = []
        for key, value in text.items():
            if isinstance(value, float | np.floating):
                value = f"{value:.1f}"
            lines.append(f"{key}: {value}")
        return lines
    return [str(line) for line in text]


def burn_text(
    frame: np.ndarray,
    text: str | Mapping[str, Any] | Sequence[str],
    *,
    px: int | None = None,
    origin: tuple[int, int] = (4, 4),
    color: tuple[int, int, int] = (255, 255, 255),
) -> np.ndarray:
    """Draw text onto a frame in place, white on a translucent dark box.

    Args:
        frame: ``(H, W, 3)`` uint8 image, modified in place.
        text: a string (newlines split lines), a ``{label: value}`` dict (floats printed
            with one decimal) or a list of lines.
        px: font size in pixels; defaults to ``H / 24`` (10 px at 240 rows).
        origin: top-left corner ``(x, y)`` of the text box.
        color: text colour.

    Returns:
        The same ``frame``.
    """
    h, w = frame.shape[:2]
    px = px or max(8, round(h / 24))
    masks = [_line_mask(line, px) for line in text_lines(text)]
    if not masks:
        return frame
    pad = max(2, px // 4)
    line_h = max(m.shape[0] for m in masks)
    box_w = max(m.shape[1] for m in masks) + 2 * pad
    box_h = line_h * len(masks) + 2 * pad
    x0, y0 = origin
    x1, y1 = min(w, x0 + box_w), min(h, y0 + box_h)
    if x1 <= x0 or y1 <= y0:
        return frame
    region = frame[y0:y1, x0:x1].astype(np.float32) * 0.45  # darken the box
    ink = np.asarray(color, dtype=np.float32)
    for i, mask in enumerate(masks):
        top = pad + i * line_h
        mh = min(mask.shape[0], region.shape[0] - top)
        mw = min(mask.shape[1], region.shape[1] - pad)
        if mh <= 0 or mw <= 0:
            continue
        a = mask[:mh, :mw, None]
        sub = region[top : top + mh, pad : pad + mw]
        sub[:] = sub * (1.0 - a) + ink * a
    frame[y0:y1, x0:x1] = region.astype(np.uint8)
    return frame
