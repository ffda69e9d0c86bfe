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


def region_competition(system: ActorSystem) -> Any:
    """The run's region competition (the schemas' blackboard, a listener of the motor), or None."""
    from actors.competition import RegionCompetition
    from actors.motor import MotorActor

    return next(
        (
            listener
            for listener in system.actor("motor", MotorActor).listeners
            if isinstance(listener, RegionCompetition)
        ),
        None,
    )


def recording_notes(scenario: Scenario, system: ActorSystem, note: Any) -> Any:
    """The robot's lines for a recording: each tick's region values (view/record.py), when
    the controller has a region competition and ``record_region_values`` is on (and the exact
    values are not published already)."""
    from view.record import RegionNotes

    settings = scenario.section("controller")
    if not getattr(settings, "record_region_values", False) or getattr(settings, "publish_region_values", False):
        return None
    if "motor" not in system.children:
        return None
    competition = region_competition(system)
    return None if competition is None else RegionNotes(competition, note, system)


def live_view(scenario: Scenario, system: ActorSystem, gate: Any, port: int | None) -> Any:
    from actors.learning import scenario_learning
    from actors.region_grid import scenario_grid
    from actors.registry import modal_reward
    from runtime.runner import scenario_info
    from view.server import LIVE_WINDOW, LiveView
    from view.state import Episode

    controller = scenario.section("controller")
    info = {**scenario_info(scenario), "controller": controller.kind}
    info.pop("table")
    # The heatmap reads the region competition itself, when a page is ready for a frame: no
    # message is added to the run (a recording notes the values itself: recording_notes).
    competition = region_competition(system)
    notes = [] if competition is not None else [f"the {controller.kind} controller has no region competition to show"]
    episode = Episode(
        scenario.section("world"),
        scenario_grid(scenario),
        info,
        window=LIVE_WINDOW,
        world_actor=lambda: system.actor("world"),
        reward=modal_reward(scenario.section("reward")),
        learning=scenario_learning(scenario),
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
        else [
            "no region values in this recording (its controller has no region competition, or it was recorded "
            "with controller.record_region_values=false)"
        ]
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
    parser.add_argument(
        "--camera",
        choices=("fit", "follow", "region"),
        default="fit",
        help="fit: the central region and the robot, wherever it goes (default); follow: centred on the robot; "
        "region: the central region only (off-screen robot and predators are marked at the edge)",
    )


def render_main(args: argparse.Namespace) -> int:
    from view.clip import check_out, write_clip

    if args.fps > 100:
        raise InputError(f"--fps {args.fps:g}: at most 100 frames per second")
    check_out(args.out, args.fps)  # before reading a long trace
    count = write_clip(args.trace, args.out, args.start, args.end, args.fps, args.size, args.camera)
    print(
        f"render: wrote {args.out} ({count} frames, {args.size[0]}x{args.size[1]}, {args.fps:g} fps)",
        file=sys.stderr,
    )
    return 0


# -- schemabot export -------------------------------------------------------------------------


def add_export_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("trace", help="a recording (schemabot run --record FILE)")
    parser.add_argument("--out", required=True, metavar="FILE.mcap", help="the MCAP file to write (Foxglove opens it)")


def export_main(args: argparse.Namespace) -> int:
    from view.export import check_out, export_mcap

    check_out(args.out)  # before reading a long trace
    counts = export_mcap(args.trace, args.out)
    print(f"export: wrote {args.out} ({counts['messages']} messages on {counts['channels']} topics)", file=sys.stderr)
    return 0


VIEW_COMMANDS: list[Command] = [
    Command(
        "view",
        "replay a recorded run in the browser (timeline, speed, step, next/previous moment)",
        add_view_arguments,
        view_main,
    ),
    Command("render", "draw a recorded run as a GIF or MP4 clip", add_render_arguments, render_main),
    Command(
        "export",
        "write a recorded run as an MCAP file (one JSON channel per topic; Foxglove opens it)",
        add_export_arguments,
        export_main,
    ),
]
