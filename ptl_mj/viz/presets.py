"""Render presets: camera, size, fps and overlays as plain TOML in ``render/`` (validated on load).

A preset file sets any of the keys of :data:`FIELDS`; the others keep their defaults. Files are
read with :func:`ptl_mj.files.read_toml`. Unknown keys, wrong types, out-of-range values and
malformed TOML raise ``ValueError`` (:class:`ptl_mj.files.InputError` for the file itself)
naming the key and the file.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ptl_mj.files import read_toml

OVERLAYS = ("panel", "text", "none")


@dataclasses.dataclass(frozen=True)
class Preset:
    """How a video looks; see ``render/default.toml`` for each key's meaning."""

    name: str = "default"
    camera: str = "side"
    width: int = 640
    height: int = 480
    fps: float = 30.0
    overlay: str = "panel"
    panel_width: int = 320
    columns: int = 2
    ghost: bool = True
    target_path: bool = True
    hand_trail: bool = True
    tendon_width: float = 0.007
    shadows: bool = False
    samples: int = 4
    qp: int = 26

    def tile_size(self) -> tuple[int, int]:
        """(height, width) of one run's picture: the 3D view plus its panel."""
        return self.height, self.width + (self.panel_width if self.overlay == "panel" else 0)


# key -> (type, check, what the check demands)
_EVEN = (lambda v: v % 2 == 0 and 16 <= v <= 4096, "an even number of pixels in [16, 4096] (H.264 needs even sizes)")
FIELDS = {
    "camera": (str, lambda v: bool(v), "a camera name of models/arm.xml"),
    "width": (int, *_EVEN),
    "height": (int, *_EVEN),
    "fps": (float, lambda v: 1 <= v <= 240, "frames per second in [1, 240]"),
    "overlay": (str, lambda v: v in OVERLAYS, "one of " + ", ".join(map(repr, OVERLAYS))),
    "panel_width": (int, lambda v: v % 2 == 0 and 160 <= v <= 2000, "an even number of pixels in [160, 2000]"),
    "columns": (int, lambda v: 1 <= v <= 16, "tiles per row in [1, 16]"),
    "ghost": (bool, lambda v: True, "true or false"),
    "target_path": (bool, lambda v: True, "true or false"),
    "hand_trail": (bool, lambda v: True, "true or false"),
    "tendon_width": (float, lambda v: 0 < v <= 0.05, "a width in m in (0, 0.05]"),
    "shadows": (bool, lambda v: True, "true or false"),
    "samples": (int, lambda v: 0 <= v <= 16, "multisamples in [0, 16]"),
    "qp": (int, lambda v: 0 <= v <= 51, "an H.264 quantizer in [0, 51]"),
}


def presets_dir() -> Path:
    """The bundled presets: the installed ``ptl_mj/render_presets`` or a checkout's ``render/``."""
    here = Path(__file__).resolve().parent.parent  # the ptl_mj package
    installed = here / "render_presets"
    return installed if installed.is_dir() else here.parent / "render"


def available() -> list[str]:
    """Names of the presets in :func:`presets_dir`."""
    return sorted(p.stem for p in presets_dir().glob("*.toml"))


def from_dict(values: dict, name: str = "custom", where: str = "preset") -> Preset:
    """Validate ``values`` (a subset of :data:`FIELDS`) into a :class:`Preset`."""
    unknown = sorted(set(values) - set(FIELDS))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
                         f"valid keys: {', '.join(FIELDS)}")
    clean = {}
    for key, value in values.items():
        kind, ok, demand = FIELDS[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not kind or not ok(value):
            raise ValueError(f"{where}: {key} = {value!r} must be {demand}")
        clean[key] = value
    return Preset(name=name, **clean)


def load(name_or_path: str | Path = "default") -> Preset:
    """A preset by name (``render/NAME.toml``) or by path to a ``.toml`` file."""
    text = str(name_or_path)
    if text.endswith(".toml") or "/" in text or "\\" in text:
        path = Path(text)
        if not path.is_file():
            raise ValueError(f"preset file not found: {path}")
    else:
        path = presets_dir() / f"{text}.toml"
        if not path.is_file():
            if text == "default":  # installed without the source checkout's render/
                return Preset()
            names = available()
            raise ValueError(f"unknown preset {text!r}; available: {', '.join(names) or 'none'} "
                             f"(in {presets_dir()}), or give a path to a .toml file")
    return from_dict(read_toml(path), name=path.stem, where=str(path))
