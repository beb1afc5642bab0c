"""What an eval video prints on its frames: episode time and, for velocity policies, each commanded
velocity against the measured one, as numbers and as a bar gauge.

Drawn straight into the RGB numpy frame with a 5x7 bitmap font, because MuJoCo's own overlay text
needs an on-screen context that headless renderers do not all have. numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# 5x7 glyphs, one string per row, "#" lit. Lower case only: the HUD's words are ours.
_GLYPHS = {
    " ": ".....|.....|.....|.....|.....|.....|.....",
    "0": ".###.|#...#|#..##|#.#.#|##..#|#...#|.###.",
    "1": "..#..|.##..|..#..|..#..|..#..|..#..|.###.",
    "2": ".###.|#...#|....#|...#.|..#..|.#...|#####",
    "3": "#####|...#.|..#..|...#.|....#|#...#|.###.",
    "4": "...#.|..##.|.#.#.|#..#.|#####|...#.|...#.",
    "5": "#####|#....|####.|....#|....#|#...#|.###.",
    "6": "..##.|.#...|#....|####.|#...#|#...#|.###.",
    "7": "#####|....#|...#.|..#..|.#...|.#...|.#...",
    "8": ".###.|#...#|#...#|.###.|#...#|#...#|.###.",
    "9": ".###.|#...#|#...#|.####|....#|...#.|.##..",
    ".": ".....|.....|.....|.....|.....|.##..|.##..",
    "-": ".....|.....|.....|#####|.....|.....|.....",
    "+": ".....|..#..|..#..|#####|..#..|..#..|.....",
    ":": ".....|.##..|.##..|.....|.##..|.##..|.....",
    "/": ".....|....#|...#.|..#..|.#...|#....|.....",
    "=": ".....|.....|#####|.....|#####|.....|.....",
    "a": ".....|.....|.###.|....#|.####|#...#|.####",
    "b": "#....|#....|#.##.|##..#|#...#|#...#|####.",
    "c": ".....|.....|.###.|#....|#....|#...#|.###.",
    "d": "....#|....#|.##.#|#..##|#...#|#...#|.####",
    "e": ".....|.....|.###.|#...#|#####|#....|.###.",
    "f": "..##.|.#..#|.#...|###..|.#...|.#...|.#...",
    "g": ".....|.....|.####|#...#|.####|....#|.###.",
    "h": "#....|#....|#.##.|##..#|#...#|#...#|#...#",
    "i": "..#..|.....|.##..|..#..|..#..|..#..|.###.",
    "j": "...#.|.....|..##.|...#.|...#.|#..#.|.##..",
    "k": "#....|#....|#..#.|#.#..|##...|#.#..|#..#.",
    "l": ".##..|..#..|..#..|..#..|..#..|..#..|.###.",
    "m": ".....|.....|##.#.|#.#.#|#.#.#|#...#|#...#",
    "n": ".....|.....|#.##.|##..#|#...#|#...#|#...#",
    "o": ".....|.....|.###.|#...#|#...#|#...#|.###.",
    "p": ".....|.....|####.|#...#|####.|#....|#....",
    "q": ".....|.....|.##.#|#..##|.####|....#|....#",
    "r": ".....|.....|#.##.|##..#|#....|#....|#....",
    "s": ".....|.....|.###.|#....|.###.|....#|####.",
    "t": ".#...|.#...|###..|.#...|.#...|.#..#|..##.",
    "u": ".....|.....|#...#|#...#|#...#|#..##|.##.#",
    "v": ".....|.....|#...#|#...#|#...#|.#.#.|..#..",
    "w": ".....|.....|#...#|#...#|#.#.#|#.#.#|.#.#.",
    "x": ".....|.....|#...#|.#.#.|..#..|.#.#.|#...#",
    "y": ".....|.....|#...#|#...#|.####|....#|.###.",
    "z": ".....|.....|#####|...#.|..#..|.#...|#####",
}
FONT = {ch: np.array([[c == "#" for c in row] for row in rows.split("|")]) for ch, rows in _GLYPHS.items()}
GLYPH_W, GLYPH_H = 5, 7

WHITE = (240, 240, 240)
COMMAND_COLOR = (255, 205, 40)
MEASURED_COLOR = (70, 215, 255)
TRACK_COLOR = (110, 110, 110)
AXIS_LABELS = ("vx m/s", "vy m/s", "yaw rad/s")


@dataclass(frozen=True)
class HudLayout:
    """Sizes of the HUD in pixels at `scale` (a glyph pixel is `scale` frame pixels)."""

    scale: int = 2
    margin: int = 8
    padding: int = 6
    gauge_width: int = 120

    @property
    def cell_w(self) -> int:
        return (GLYPH_W + 1) * self.scale

    @property
    def line_h(self) -> int:
        return (GLYPH_H + 3) * self.scale


def text_width(text: str, scale: int) -> int:
    return len(text) * (GLYPH_W + 1) * scale


def draw_text(frame: np.ndarray, text: str, x: int, y: int, color=WHITE, scale: int = 2) -> None:
    """Write `text` with its top-left corner at pixel (x, y); pixels off the frame are dropped."""
    for k, ch in enumerate(text):
        glyph = FONT.get(ch)
        if glyph is None:
            raise ValueError(f"the HUD font has no glyph for {ch!r}")
        mask = np.kron(glyph, np.ones((scale, scale), dtype=bool))
        _paint(frame, mask, x + k * (GLYPH_W + 1) * scale, y, color)


def _paint(frame: np.ndarray, mask: np.ndarray, x: int, y: int, color) -> None:
    h, w = frame.shape[:2]
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + mask.shape[1], w), min(y + mask.shape[0], h)
    if x0 < x1 and y0 < y1:
        frame[y0:y1, x0:x1][mask[y0 - y : y1 - y, x0 - x : x1 - x]] = color


def fill_rect(frame: np.ndarray, x0: int, y0: int, x1: int, y1: int, color) -> None:
    h, w = frame.shape[:2]
    frame[max(y0, 0) : min(y1, h), max(x0, 0) : min(x1, w)] = color


def shade_rect(frame: np.ndarray, x0: int, y0: int, x1: int, y1: int, alpha: float = 0.55) -> None:
    """Darken a rectangle so white text stays readable on a bright floor or sky."""
    h, w = frame.shape[:2]
    region = frame[max(y0, 0) : min(y1, h), max(x0, 0) : min(x1, w)]
    region[:] = (region * (1.0 - alpha)).astype(frame.dtype)


def signed(value: float) -> str:
    """Two decimals with a sign; a value that rounds to zero prints "+0.00", never "-0.00"."""
    return f"{round(float(value), 2) + 0.0:+5.2f}"


def draw_gauge(
    frame: np.ndarray, x: int, y: int, width: int, height: int, command: float, measured: float, limit: float
) -> None:
    """A bar from the centre (zero) to the measured value, and a tick at the command; both clipped
    to ±limit."""
    centre = x + width // 2

    def to_px(value: float) -> int:
        return centre + int(round(np.clip(value / limit, -1.0, 1.0) * (width // 2)))

    mid = y + height // 2
    fill_rect(frame, x, mid - 1, x + width, mid + 1, TRACK_COLOR)
    fill_rect(frame, centre - 1, y, centre + 1, y + height, TRACK_COLOR)
    m = to_px(measured)
    fill_rect(frame, min(centre, m), y + 3, max(centre, m) + 1, y + height - 3, MEASURED_COLOR)
    c = to_px(command)
    fill_rect(frame, c - 2, y, c + 2, y + height, COMMAND_COLOR)


def draw_velocity_hud(
    frame: np.ndarray,
    time_s: float,
    command: np.ndarray,
    measured: np.ndarray,
    limits: np.ndarray,
    layout: HudLayout | None = None,
) -> None:
    """Episode time, then one row per axis (vx, vy, yaw rate): label, command, measured, gauge."""
    lay = layout or HudLayout()
    label_w = max(len(label) for label in AXIS_LABELS) + 1
    value_w = 6  # "+0.00 "
    left = lay.margin + lay.padding
    cmd_x = left + lay.cell_w * label_w
    meas_x = cmd_x + lay.cell_w * value_w
    gauge_x = meas_x + lay.cell_w * value_w
    top = lay.margin + lay.padding
    shade_rect(frame, lay.margin, lay.margin, gauge_x + lay.gauge_width + lay.padding, top + lay.line_h * 5)
    draw_text(frame, f"t {time_s:.2f} s", left, top, scale=lay.scale)
    draw_text(frame, "cmd", cmd_x, top + lay.line_h, COMMAND_COLOR, lay.scale)
    draw_text(frame, "meas", meas_x, top + lay.line_h, MEASURED_COLOR, lay.scale)
    for k, label in enumerate(AXIS_LABELS):
        y = top + lay.line_h * (k + 2)
        draw_text(frame, label, left, y, scale=lay.scale)
        draw_text(frame, signed(command[k]), cmd_x, y, COMMAND_COLOR, lay.scale)
        draw_text(frame, signed(measured[k]), meas_x, y, MEASURED_COLOR, lay.scale)
        height = GLYPH_H * lay.scale
        draw_gauge(frame, gauge_x, y, lay.gauge_width, height, command[k], measured[k], limits[k])


def draw_time_hud(frame: np.ndarray, time_s: float, note: str = "", layout: HudLayout | None = None) -> None:
    """Episode time (and a short note, e.g. what the translucent robot is) in the top-left corner."""
    lay = layout or HudLayout()
    text = f"t {time_s:.2f} s" + (f"   {note}" if note else "")
    right = lay.margin + 2 * lay.padding + text_width(text, lay.scale)
    shade_rect(frame, lay.margin, lay.margin, right, lay.margin + 2 * lay.padding + GLYPH_H * lay.scale)
    draw_text(frame, text, lay.margin + lay.padding, lay.margin + lay.padding, scale=lay.scale)
