"""Video files: which ffmpeg encodes them, and an encoder per file type.

MP4 is H.264 (``qp`` sets the quality, ``+faststart`` so browsers play it while loading), GIF is
GIF; both through mediapy, which runs ffmpeg: the one on the PATH, else the one the Python
package ``imageio-ffmpeg`` ships (:func:`use_ffmpeg`). Frames go in one at a time, so a long
video never sits in memory.
"""

from __future__ import annotations

import shutil
from pathlib import Path

VIDEO_SUFFIXES = (".mp4", ".gif")


def use_ffmpeg() -> str:
    """Point mediapy at an ffmpeg and return its path: the PATH's, else imageio-ffmpeg's.

    Raises ``RuntimeError`` naming what to install when there is neither.
    """
    import mediapy

    found = shutil.which("ffmpeg")
    if found:
        mediapy.set_ffmpeg(found)
        return found
    try:
        import imageio_ffmpeg

        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError) as err:
        raise RuntimeError(f"no ffmpeg to encode the video ({err}); install the Debian package ffmpeg "
                           "or the Python package imageio-ffmpeg") from None
    mediapy.set_ffmpeg(exe)
    return exe


def writer(path, height: int, width: int, fps: float, qp: int = 26):
    """A ``mediapy.VideoWriter`` for ``path`` (its suffix, one of :data:`VIDEO_SUFFIXES`, picks the
    codec); use it as a context manager and ``add_image`` each (height, width, 3) uint8 frame."""
    import mediapy

    use_ffmpeg()
    if Path(path).suffix.lower() == ".gif":
        options = {"codec": "gif"}
    else:
        options = {"codec": "h264", "qp": qp, "ffmpeg_args": ["-movflags", "+faststart"]}
    return mediapy.VideoWriter(path, (height, width), fps=fps, **options)


def write_image(path, image) -> None:
    """One (height, width, 3) uint8 frame as a PNG."""
    import mediapy

    mediapy.write_image(path, image)
