"""Numbers drawn onto the rendered pictures with Pillow: time, phase d, current error, activations.

Two layouts: :class:`Panel`, a side panel beside the 3D view (the run's label and task, time,
d, the tracking error θ_T − θ per joint, the hand's distance to the target posture and to the
precise path, one bar per muscle in its tendon's colour, the error over the whole episode with a
cursor, and the colour scale); and :func:`text_box`, the same numbers in brief over the view
(for side-by-side comparisons). A motion is anything with :class:`ptl_mj.viz.render.Motion`'s fields.
"""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ptl_mj.viz.scene import activation_rgb


def short_names(muscles) -> tuple[str, ...]:
    """The model's muscle names in a few letters each: the initials of a name of several words (the
    paper arm's ``shoulder_flexor`` … ``elbow_extensor``: SF, SE, EF, EE), else its first four
    letters (Arm26's BIClong: BICl), one more at a time while two of them are alike (TRIlo, TRIla)."""
    muscles = tuple(muscles)

    def short(name, size):
        words = [w for w in name.split("_") if w]
        return "".join(w[0] for w in words).upper() if len(words) > 1 else name[:size]

    sizes = [4] * len(muscles)
    out = [short(n, 4) for n in muscles]
    while True:
        grow = [i for i, s in enumerate(out) if out.count(s) > 1 and sizes[i] < len(muscles[i])
                and short(muscles[i], sizes[i] + 1) != s]
        if not grow:
            return tuple(out)
        for i in grow:
            sizes[i] += 1
            out[i] = short(muscles[i], sizes[i])
_INK, _MUTED, _PAPER, _GRID = (25, 25, 30), (95, 95, 105), (248, 248, 250), (215, 215, 222)
_ASCII = str.maketrans({"θ": "theta", "−": "-", "·": "."})


def activation_rgb255(a) -> tuple[int, int, int]:
    """The tendon colour of activation ``a`` as 8-bit RGB (blue at 0, red at 1)."""
    return tuple(int(round(255 * c)) for c in activation_rgb(float(a)))


def _font_file(bold: bool) -> str | None:
    name = "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"
    try:
        ImageFont.truetype(name, 10)  # found by Pillow on the system's font path
        return name
    except OSError:
        pass
    spec = importlib.util.find_spec("matplotlib")  # matplotlib (a mediapy dependency) ships DejaVu
    for root in (spec.submodule_search_locations or []) if spec else []:
        path = Path(root) / "mpl-data" / "fonts" / "ttf" / name
        if path.is_file():
            return str(path)
    return None


@functools.lru_cache(maxsize=32)
def font(size: int, bold: bool = False):
    """DejaVu Sans at ``size`` px (at least 6), else Pillow's built-in font (then text is kept ASCII)."""
    size = max(6, int(size))
    path = _font_file(bold)
    if path:
        return ImageFont.truetype(path, size)
    return ImageFont.load_default(size=size)


def _text(draw, xy, s, fnt, fill=_INK, anchor="la"):
    if "DejaVu" not in " ".join(getattr(fnt, "getname", lambda: ("",))()):
        s = s.translate(_ASCII)
    draw.text(xy, s, font=fnt, fill=fill, anchor=anchor)


def _now(motion, k) -> dict:
    e = motion.error_deg[k]
    return {"t": motion.t[k], "errors": e, "e": float(np.linalg.norm(e)),
            "hand": motion.hand_error_cm[k], "path": motion.path_error_cm[k], "a": motion.activation[k]}


class Panel:
    """The side panel of one motion, ``height`` × ``width`` pixels; :meth:`draw` gives sample k's."""

    def __init__(self, motion, width: int, height: int):
        self.motion, self.width, self.height = motion, width, height
        s = height / 480
        self.s = s
        self.f_title, self.f_body, self.f_small = font(round(19 * s), True), font(round(15 * s)), font(round(12 * s))
        self._background = self._static()

    def _y(self, v):
        return round(v * self.s)

    def _static(self) -> Image.Image:
        m, w, y = self.motion, self.width, self._y
        img = Image.new("RGB", (w, self.height), _PAPER)
        d = ImageDraw.Draw(img)
        d.line([(0, 0), (0, self.height)], fill=_GRID, width=2)
        pad = y(14)
        _text(d, (pad, y(10)), _fit(d, m.label, self.f_title, w - 2 * pad), self.f_title)
        _text(d, (pad, y(36)), f"{m.task or 'task ?'} · d = {m.d} steps", self.f_small, _MUTED)
        _text(d, (pad, y(112)), "tracking error θT − θ", self.f_small, _MUTED)
        _text(d, (pad, y(180)), "activation", self.f_small, _MUTED)
        # the error over the episode, |θT − θ| in degrees
        x0, x1, y0, y1 = pad + y(26), w - pad, y(330), y(420)
        self._plot = (x0, x1, y0, y1)
        e = np.linalg.norm(m.error_deg, axis=1)
        self._top = top = max(1.0, float(np.nanmax(e)) * 1.05)
        d.rectangle([x0, y0, x1, y1], outline=_GRID)
        _text(d, (pad, y(312)), "|θT − θ| over the episode (deg)", self.f_small, _MUTED)
        _text(d, (x0 - y(4), y0), f"{top:.0f}", self.f_small, _MUTED, "ra")
        _text(d, (x0 - y(4), y1), "0", self.f_small, _MUTED, "rd")
        _text(d, (x0, y1 + y(3)), f"{m.t[0]:g}", self.f_small, _MUTED, "la")
        _text(d, (x1, y1 + y(3)), f"{m.t[-1]:g} s", self.f_small, _MUTED, "ra")
        idx = np.linspace(0, len(e) - 1, min(len(e), 2 * (x1 - x0))).round().astype(int)
        d.line([self._to_plot(m.t[i], e[i]) for i in idx], fill=(60, 60, 70), width=max(1, y(1.5)))
        # the colour scale
        gx0, gx1, gy = pad + y(90), w - pad - y(30), y(450)
        for x in range(gx0, gx1):
            d.line([(x, gy), (x, gy + y(10))], fill=activation_rgb255((x - gx0) / max(1, gx1 - gx0 - 1)))
        _text(d, (pad, gy + y(5)), "activation", self.f_small, _MUTED, "lm")
        _text(d, (gx0 - y(4), gy + y(5)), "0", self.f_small, _MUTED, "rm")
        _text(d, (gx1 + y(4), gy + y(5)), "1", self.f_small, _MUTED, "lm")
        return img

    def _to_plot(self, t, e):
        x0, x1, y0, y1 = self._plot
        t0, t1 = float(self.motion.t[0]), float(self.motion.t[-1])
        u = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
        return x0 + u * (x1 - x0), y1 - min(e / self._top, 1.0) * (y1 - y0)

    def draw(self, k: int) -> np.ndarray:
        """The panel at sample ``k`` (uint8, height × width × 3)."""
        m, y, now = self.motion, self._y, _now(self.motion, k)
        img = self._background.copy()
        d = ImageDraw.Draw(img)
        pad = y(14)
        _text(d, (pad, y(62)), f"t = {now['t']:5.2f} s  of {m.t[-1]:.2f} s", self.f_body)
        errors = "   ".join(f"{name} {e:+6.2f}°" for name, e in zip(m.joints, now["errors"]))
        if d.textlength(errors, font=self.f_body) > self.width - 2 * pad:  # long joint names: θ1, θ2, …
            errors = "   ".join(f"θ{j + 1} {e:+6.2f}°" for j, e in enumerate(now["errors"]))
        _text(d, (pad, y(130)), _fit(d, errors, self.f_body, self.width - 2 * pad), self.f_body)
        _text(d, (pad, y(152)), f"hand {now['hand']:5.2f} cm to target, {now['path']:5.2f} cm to path",
              self.f_small)
        bar0, bar1 = pad + y(120), self.width - pad - y(40)
        step = min(26.0, 104.0 / max(1, len(m.muscles)))  # N bars between y = 198 and 302
        bar = min(16.0, step - 3)
        for i, (name, a) in enumerate(zip(m.muscles, now["a"])):
            top = y(198 + step * i)
            _text(d, (pad, top + y(bar / 2)), name.replace("_", " "), self.f_small, anchor="lm")
            d.rectangle([bar0, top, bar1, top + y(bar)], outline=_GRID, fill=(255, 255, 255))
            d.rectangle([bar0, top, bar0 + a * (bar1 - bar0), top + y(bar)], fill=activation_rgb255(a))
            _text(d, (bar1 + y(4), top + y(bar / 2)), f"{a:.2f}", self.f_small, anchor="lm")
        x, yy = self._to_plot(now["t"], now["e"])
        x0, x1, y0, y1 = self._plot
        d.line([(x, y0), (x, y1)], fill=(200, 60, 50), width=max(1, y(1)))
        r = max(2, y(3))
        d.ellipse([x - r, yy - r, x + r, yy + r], fill=(200, 60, 50))
        return np.asarray(img)


def _fit(draw, s: str, fnt, width: int) -> str:
    """``s`` shortened with an ellipsis to fit ``width`` pixels."""
    if draw.textlength(s, font=fnt) <= width:
        return s
    while s and draw.textlength(s + "…", font=fnt) > width:
        s = s[:-1]
    return s + "…"


def text_box(image: np.ndarray, motion, k: int) -> np.ndarray:
    """``image`` with the label, time, d, error and activations of sample ``k`` in its top-left corner."""
    h = image.shape[0]
    s = h / 360
    f_title, f_body = font(round(15 * s), True), font(round(12 * s))
    now = _now(motion, k)
    img = Image.fromarray(image)
    d = ImageDraw.Draw(img, "RGBA")
    pad, line = round(8 * s), round(17 * s)
    lines = [f"t = {now['t']:5.2f} s   d = {motion.d}",
             f"error {now['e']:5.2f}°   hand {now['hand']:5.2f} cm"]
    width = max([d.textlength(x, font=f_body) for x in lines] + [d.textlength(motion.label, font=f_title)])
    width = max(width, len(motion.muscles) * round(34 * s))
    box = [pad // 2, pad // 2, pad + width + pad, pad + line * 3 + round(20 * s) + pad // 2]
    d.rectangle(box, fill=(255, 255, 255, 190))
    _text(d, (pad, pad), _fit(d, motion.label, f_title, image.shape[1] - 2 * pad), f_title)
    for i, x in enumerate(lines):
        _text(d, (pad, pad + line * (i + 1)), x, f_body)
    top = pad + line * 3 + round(2 * s)
    for i, (name, a) in enumerate(zip(short_names(motion.muscles), now["a"])):
        x = pad + i * round(34 * s)
        d.rectangle([x, top, x + round(30 * s), top + round(14 * s)], fill=activation_rgb255(a))
        _text(d, (x + round(15 * s), top + round(7 * s)), name, font(round(9 * s), True), (255, 255, 255), "mm")
    return np.asarray(img)
