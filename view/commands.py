"""``schemabot view`` (replay a recording in the browser), ``schemabot render`` (a clip), and the
robot system's live view for ``schemabot run --view``."""

from __future__ import annotations

import argparse
import asyncio
import re
import sys
from typing import Any

from runtime import ActorSystem, Command, InputError, Scenario
from runtime.arguments import positive_float

CLIP_SIZE = (480, 480)  # [px] ours: the default clip
CLIP_FPS = 15.0  # [frames/s] ours: smooth enough for a robot at ~1 m/s, small files


def live_view(scenario: Scenario, system: ActorSystem, gate: Any, port: int | None) -> Any:
    from actors.competition import RegionCompetition
    from actors.motor import MotorActor
    from actors.region_grid import scenario_grid
    from actors.registry import modal_reward
    from runtime.runner import scenario_info
    from view.server import LIVE_WINDOW, LiveView
    from view.state import Episode

    controller = scenario.section("controller")
    info = {**scenario_info(scenario), "controller": controller.kind}
    info.pop("table")
    # The heatmap reads the region competition itself, when a page is ready for a frame: no
    # message is added to the run (a recording has the region values only with publish_region_values).
    competition = next(
        (
            listener
            for listener in system.actor("motor", MotorActor).listeners
            if isinstance(listener, RegionCompetition)
        ),
        None,
    )
    notes = [] if competition is not None else [f"the {controller.kind} controller has no region competition to show"]
    episode = Episode(
        scenario.section("world"),
        scenario_grid(scenario),
        info,
        window=LIVE_WINDOW,
        world_actor=lambda: system.actor("world"),
        reward=modal_reward(scenario.section("reward")),
    )
    return LiveView(episode, system.tracer, system.clock, gate, port=port, competition=competition, notes=notes)


# -- schemabot view -----------------------------------------------------------------------------


def _port(text: str) -> int:
    from runtime.arguments import non_negative_int

    value = non_negative_int(text)
    if value > 65535:
        raise argparse.ArgumentTypeError(f"expected a port in 0..65535, got {text!r}")
    return value


def add_view_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("trace", help="a recording (schemabot run --record FILE)")
    parser.add_argument("--port", type=_port, metavar="N", help="127.0.0.1 port (default: any free port)")


def view_main(args: argparse.Namespace) -> int:
    from view.server import ReplayView
    from view.state import read_trace

    episode = read_trace(args.trace)
    notes = (
        []
        if episode.regions_seen
        else ["no region values in this recording (record with --set controller.publish_region_values=true)"]
    )

    async def serve() -> None:
        view = ReplayView(episode, args.port, notes)
        url = await view.start()
        print(
            f"view: open {url}  ({episode.ticks - episode.first} ticks, {len(episode.moments)} moments; "
            f"Ctrl-C to stop)",
            file=sys.stderr,
            flush=True,
        )
        try:
            await asyncio.Event().wait()
        finally:
            await view.close()

    try:
        asyncio.run(serve())
    except KeyboardInterrupt:
        pass
    return 0


# -- schemabot render -------------------------------------------------------------------------


def _size(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"(\d+)x(\d+)", text.strip())
    if not match:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels (e.g. 480x480), got {text!r}")
    width, height = int(match[1]), int(match[2])
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise argparse.ArgumentTypeError(f"expected each side in 16..4096 pixels, got {text!r}")
    return width, height


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds (a number >= 0), got {text!r}") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected seconds (a number >= 0), got {text!r}")
    return value


def add_render_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("trace", help="a recording (schemabot run --record FILE)")
    parser.add_argument("--out", required=True, metavar="CLIP", help="clip.gif (Pillow) or clip.mp4 (needs ffmpeg)")
    parser.add_argument(
        "--from", dest="start", type=_seconds, default=0.0, metavar="S", help="first simulated second shown (default 0)"
    )
    parser.add_argument(
        "--to",
        dest="end",
        type=_seconds,
        default=None,
        metavar="S",
        help="last simulated second shown (default: the end of the trace)",
    )
    parser.add_argument(
        "--fps",
        type=positive_float,
        default=CLIP_FPS,
        metavar="N",
        help=f"frames per second of the clip, one frame per 1/N simulated s (default {CLIP_FPS:g})",
    )
    parser.add_argument(
        "--size",
        type=_size,
        default=CLIP_SIZE,
        metavar="WxH",
        help=f"frame size in pixels (default {CLIP_SIZE[0]}x{CLIP_SIZE[1]})",
    )


def render_main(args: argparse.Namespace) -> int:
    from view.clip import check_out, clip_ticks, write_clip
    from view.state import read_trace

    if args.fps > 100:
        raise InputError(f"--fps {args.fps:g}: at most 100 frames per second")
    check_out(args.out)  # before reading a long trace
    episode = read_trace(args.trace)
    ticks = clip_ticks(episode, args.start, args.end, args.fps)
    write_clip(episode, args.out, ticks, args.fps, args.size)
    print(
        f"render: wrote {args.out} ({len(ticks)} frames, {args.size[0]}x{args.size[1]}, {args.fps:g} fps)",
        file=sys.stderr,
    )
    return 0


VIEW_COMMANDS: list[Command] = [
    Command(
        "view",
        "replay a recorded run in the browser (timeline, speed, step, next/previous moment)",
        add_view_arguments,
        view_main,
    ),
    Command("render", "draw a recorded run as a GIF or MP4 clip", add_render_arguments, render_main),
]
