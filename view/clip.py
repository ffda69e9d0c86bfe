"""Clips of a recording: frames drawn by :mod:`view.frame` as the recording is read, and
written as they are drawn — a GIF (Pillow) or an MP4 (ffmpeg, when it is installed) — atomically.

Memory does not grow with the clip: the recording is read in one pass keeping a few seconds of
ticks (:func:`view.state.iter_trace` with a window), each frame is drawn when its tick is
whole, and the encoder takes it at once.  A GIF is written frame by frame with Pillow's GIF
encoder (``GifImagePlugin.getheader`` / ``getdata``): one palette of the picture's own colours
for the whole clip, each frame cropped to what changed since the previous one (an unchanged
frame lengthens the previous one's delay).  A GIF's delays are whole hundredths of a second:
frame i lasts round((i + 1)·100/fps) − round(i·100/fps) of them (7, 6, 7, 7, 6, 7, … at 15 fps),
so the clip's clock never drifts from the recording's.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
from collections.abc import Iterator
from typing import BinaryIO

import numpy as np

from runtime import InputError
from runtime.files import check_destination, replacing
from view.frame import COLOURS, hex_rgb, render_frame
from view.state import iter_trace
from world import TICK_HZ, TICK_SECONDS

FORMATS = (".gif", ".mp4")
BLENDS = (0.25, 0.5, 0.75)  # ours: how much of each colour its antialiased edges keep
CLIP_WINDOW = 600  # [ticks] kept while a clip is drawn: the trail (4 s) and the rings (0.6 s) need less
GIF_MAX_FPS = 50.0  # [frames/s] a GIF's delays are hundredths of a second, and browsers slow those under 2 down
CENTISECONDS = 100  # a GIF delay's unit, per second


def gif_palette() -> list[int]:
    """RGB triples, flattened: the frame's colours, their blends with the background, black."""
    background = np.array(hex_rgb(COLOURS["background"]), dtype=float)
    colours: list[tuple[int, int, int]] = []
    for colour in dict.fromkeys(COLOURS.values()):
        rgb = np.array(hex_rgb(colour), dtype=float)
        for share in (1.0, *BLENDS):
            red, green, blue = (int(round(v)) for v in share * rgb + (1.0 - share) * background)
            colours.append((red, green, blue))
    colours.append((0, 0, 0))
    unique = list(dict.fromkeys(colours))
    return [v for rgb in unique for v in rgb]


def gif_delays(count: int, fps: float) -> list[int]:
    """The delays [1/100 s] of ``count`` frames at ``fps``: each frame ends at the hundredth nearest
    to its end in the recording's time, so the sum of the first n is round(n·100/fps)."""
    return [_delay(index, fps) for index in range(1, count + 1)]


def check_out(path: str, fps: float | None = None) -> str:
    """The clip's format (``.gif`` or ``.mp4``) if ``path`` can be written; else one-line InputError."""
    extension = os.path.splitext(path)[1].lower()
    if extension not in FORMATS:
        raise InputError(f"--out {path}: expected a .gif or .mp4 file name")
    if extension == ".gif" and fps is not None and fps > GIF_MAX_FPS:
        raise InputError(
            f"--fps {fps:g}: a GIF shows at most {GIF_MAX_FPS:g} frames per second (its delays are hundredths "
            "of a second, and browsers slow down those under two); write an .mp4 for more"
        )
    check_destination("--out", path)  # creates and removes a file there: a read-only mount is caught too
    if extension == ".mp4" and shutil.which("ffmpeg") is None:
        raise InputError(
            f"--out {path}: an MP4 needs ffmpeg, which is not installed (apt-get install ffmpeg), or write a .gif"
        )
    return extension


def clip_frames(
    recording: str | os.PathLike[str],
    start: float,
    end: float | None,
    fps: float,
    size: tuple[int, int],
    camera: str = "fit",
) -> Iterator[np.ndarray]:
    """The frames of a clip of ``recording`` from ``start`` to ``end`` [s] at ``fps``, drawn while
    it is read: frame i shows simulated time start + i/fps (the tick at or before it), up to
    ``end`` or the recording's last tick.  InputError for an empty range (raised before the
    first frame if ``end`` < ``start``, at the end of the recording if ``start`` is past it)."""
    if end is not None and end < start:
        raise InputError(f"--to {end:g}: before --from {start:g}")
    drawn = 0
    episode = None
    for episode, tick in iter_trace(recording, window=CLIP_WINDOW):
        while True:
            t = start + drawn / fps
            if end is not None and t > end + 1e-9:
                return  # the rest of the recording is not needed
            wanted = max(math.floor(t * TICK_HZ + 1e-9), episode.first)
            if wanted > tick:
                break
            yield render_frame(episode.frame_state(wanted, camera=camera), size)
            drawn += 1
    if drawn == 0 and episode is not None:
        last = (episode.ticks - 1) * TICK_SECONDS
        raise InputError(f"--from {start:g}: past the end of the trace ({last:.3f} s)")


def write_clip(
    recording: str | os.PathLike[str],
    path: str,
    start: float,
    end: float | None,
    fps: float,
    size: tuple[int, int],
    camera: str = "fit",
) -> int:
    """Draw the clip through ``camera`` and write it to ``path`` (.gif or .mp4), replacing it only
    when complete; returns the number of frames."""
    extension = check_out(path, fps)
    frames = clip_frames(recording, start, end, fps, size, camera)
    with replacing(path, suffix=".partial" + extension) as partial:  # the encoders go by the extension
        if extension == ".gif":
            return write_gif(partial.stream, frames, fps)
        partial.stream.close()  # ffmpeg opens the file by its name
        return _write_mp4(partial.temporary, frames, fps, size)


def write_gif(stream: BinaryIO, frames: Iterator[np.ndarray], fps: float) -> int:
    """Encode ``frames`` (RGB arrays of one size) as a looping GIF on ``stream``, one at a time;
    returns how many frames came (an unchanged frame lengthens the previous one instead)."""
    from PIL import GifImagePlugin, Image

    palette = Image.new("P", (1, 1))
    palette.putpalette(gif_palette())
    count = 0
    previous: np.ndarray | None = None  # the last frame's palette indices
    pending: tuple[Image.Image, tuple[int, int], int] | None = None  # (image, offset, delay [1/100 s])
    for count, frame in enumerate(frames, start=1):
        delay = _delay(count, fps)
        image = Image.fromarray(frame).quantize(palette=palette, dither=Image.Dither.NONE)
        indices = np.asarray(image)
        if previous is None:
            header, _ = GifImagePlugin.getheader(image, info={"loop": 0})
            stream.write(b"".join(header))
            pending = (image, (0, 0), delay)
        else:
            assert pending is not None
            changed = indices != previous
            if not changed.any():  # the same picture: the previous frame lasts longer
                pending = (pending[0], pending[1], pending[2] + delay)
            else:
                _write_gif_frame(stream, *pending)
                rows, columns = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
                box = (int(columns[0]), int(rows[0]), int(columns[-1]) + 1, int(rows[-1]) + 1)
                pending = (image.crop(box), box[:2], delay)
        previous = indices
    if pending is None:
        raise InputError("the clip has no frame")
    _write_gif_frame(stream, *pending)
    stream.write(b";")  # the GIF trailer
    return count


def _delay(index: int, fps: float) -> int:
    """The delay [1/100 s] of frame ``index`` (counted from 1) at ``fps`` (see :func:`gif_delays`)."""
    return round(index * CENTISECONDS / fps) - round((index - 1) * CENTISECONDS / fps)


def _write_gif_frame(stream: BinaryIO, image, offset: tuple[int, int], delay: int) -> None:
    from PIL import GifImagePlugin

    # disposal 1: the next frame is drawn over this one (it holds only what changed).
    for chunk in GifImagePlugin.getdata(image, offset, duration=10 * delay, disposal=1):
        stream.write(chunk)


def _write_mp4(path: str, frames: Iterator[np.ndarray], fps: float, size: tuple[int, int]) -> int:
    width, height = size
    command = [
        "ffmpeg",
        "-loglevel",
        "error",
        "-y",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
        "-s",
        f"{width}x{height}",
        "-r",
        f"{fps:g}",
        "-i",
        "-",
        "-vf",
        "pad=ceil(iw/2)*2:ceil(ih/2)*2",
        "-pix_fmt",
        "yuv420p",
        "-f",
        "mp4",
        path,
    ]
    process = subprocess.Popen(command, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    assert process.stdin is not None
    count = 0
    try:
        for frame in frames:
            process.stdin.write(frame.tobytes())
            count += 1
        process.stdin.close()
    except BrokenPipeError:
        pass
    except BaseException:
        process.kill()
        process.wait()
        raise
    error = process.stderr.read().decode("utf-8", "replace").strip() if process.stderr else ""
    if process.wait() != 0:
        raise InputError(f"ffmpeg failed writing {path}: {error.splitlines()[-1] if error else 'no message'}")
    if count == 0:
        raise InputError("the clip has no frame")
    return count
