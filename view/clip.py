"""Clips of an episode: frames drawn by :mod:`view.frame`, written as a GIF (Pillow) or
an MP4 (ffmpeg, when it is installed), atomically."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator

import numpy as np

from runtime import InputError
from runtime.files import check_destination, replacing
from view.frame import COLOURS, hex_rgb, render_frame
from view.state import Episode
from world import TICK_SECONDS

FORMATS = (".gif", ".mp4")
BLENDS = (0.25, 0.5, 0.75)  # ours: how much of each colour its antialiased edges keep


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


def clip_ticks(episode: Episode, start: float, end: float | None, fps: float) -> list[int]:
    """The ticks drawn for a clip from ``start`` to ``end`` [s] at ``fps`` frames per second.

    Frame i shows simulated time start + i/fps (the tick at or before it), up to ``end`` or
    the episode's last tick.  Raises :class:`InputError` for an empty range.
    """
    last = (episode.ticks - 1) * TICK_SECONDS
    if start > last:
        raise InputError(f"--from {start:g}: past the end of the trace ({last:.3f} s)")
    stop = last if end is None else min(end, last)
    if stop < start:
        raise InputError(f"--to {end:g}: before --from {start:g}")
    count = int((stop - start) * fps + 1e-9) + 1
    return [episode.tick_at(start + i / fps) for i in range(count)]


def check_out(path: str) -> str:
    """The clip's format (``.gif`` or ``.mp4``) if ``path`` can be written; else one-line InputError."""
    extension = os.path.splitext(path)[1].lower()
    if extension not in FORMATS:
        raise InputError(f"--out {path}: expected a .gif or .mp4 file name")
    check_destination("--out", path)  # creates and removes a file there: a read-only mount is caught too
    if extension == ".mp4" and shutil.which("ffmpeg") is None:
        raise InputError(
            f"--out {path}: an MP4 needs ffmpeg, which is not installed (apt-get install ffmpeg), or write a .gif"
        )
    return extension


def frames(episode: Episode, ticks: list[int], size: tuple[int, int]) -> Iterator[np.ndarray]:
    for tick in ticks:
        yield render_frame(episode.frame_state(tick), size)


def write_clip(episode: Episode, path: str, ticks: list[int], fps: float, size: tuple[int, int]) -> None:
    """Draw ``ticks`` and write them to ``path`` (.gif or .mp4), replacing it only when complete."""
    extension = check_out(path)
    with replacing(path, suffix=".partial" + extension) as partial:  # the encoders go by the extension
        partial.stream.close()  # they open the file by its name
        if extension == ".gif":
            _write_gif(episode, partial.temporary, ticks, fps, size)
        else:
            _write_mp4(episode, partial.temporary, ticks, fps, size)


def _write_gif(episode: Episode, path: str, ticks: list[int], fps: float, size: tuple[int, int]) -> None:
    from PIL import Image

    # One palette for every frame, made of the picture's own colours and their blends with the
    # background (antialiased edges): the colours are exact, and unchanged pixels keep their
    # index from frame to frame, which the GIF's LZW compresses.
    palette = Image.new("P", (1, 1))
    palette.putpalette(gif_palette())
    images = [
        Image.fromarray(frame).quantize(palette=palette, dither=Image.Dither.NONE)
        for frame in frames(episode, ticks, size)
    ]
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=round(1000.0 / fps),
        loop=0,
        optimize=True,
        disposal=1,
    )


def _write_mp4(episode: Episode, path: str, ticks: list[int], fps: float, size: tuple[int, int]) -> None:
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
    try:
        for frame in frames(episode, ticks, size):
            process.stdin.write(frame.tobytes())
        process.stdin.close()
    except BrokenPipeError:
        pass
    error = process.stderr.read().decode("utf-8", "replace").strip() if process.stderr else ""
    if process.wait() != 0:
        raise InputError(f"ffmpeg failed writing {path}: {error.splitlines()[-1] if error else 'no message'}")
