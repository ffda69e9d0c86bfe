"""One frame of the robot's world, drawn with matplotlib (Agg): a pure function of a frame state.

:class:`FrameState` is plain data — walls, the robot's pose and its rays' hit points, prey,
predators, the recent trail and the events of the moment — built from a live
:class:`~world.World` (:meth:`FrameState.from_world`, e.g. a Gymnasium ``rgb_array``
render) or from a recorded trace (:mod:`view.state`).  :func:`render_frame` draws it
as an ``(H, W, 3)`` ``uint8`` array; :func:`world_to_pixel` says where a world point lands,
so a test (or a caption) can find the robot in a frame.

The colours are shared with the browser page (``static/view.js`` is sent them), so the page
and the clips show the same picture.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from world import World, WorldParams

# Colours (hex RGB) of the picture, the page's too.
COLOURS = {
    "background": "#f7f7f2",
    "region": "#d9d9d0",  # the outline of the central region [-s, s]²
    "wall": "#3b3b3b",
    "robot": "#1f5fbf",
    "heading": "#ffffff",
    "ray": "#9fb7e0",
    "hit": "#e07b00",
    "prey": "#2a9d3a",
    "predator": "#c62828",
    "trail": "#7fa6e6",
    "eaten": "#2a9d3a",  # a prey eaten: a ring where it was
    "catch": "#c62828",  # a predator's catch: a ring around the robot
    "contact": "#e07b00",  # a wall contact: a ring around the robot
    "text": "#222222",
}
VIEW_MARGIN = 0.5  # [m] ours: drawn beyond the central region, so border walls show whole


@dataclass(frozen=True, slots=True)
class FrameEvent:
    """Something that happened at (x, y) [m]: ``kind`` is "eaten", "catch" or "contact"."""

    kind: str
    x: float
    y: float


@dataclass(frozen=True, slots=True)
class FrameState:
    """What one frame shows, in the world frame (SI units).

    ``rays`` are the rim-to-wall distances [m] of the robot's rays, ray i at 2πi/len(rays)
    counter-clockwise from the heading (as ``raw.obstacles`` carries them); a ray reading
    ``ray_range`` met nothing.  ``prey`` and ``predators`` are (x, y) [m]; ``trail`` is the
    robot's recent positions [m], oldest first.
    """

    region_half_size: float  # [m]
    walls: tuple[tuple[float, float, float, float], ...]  # [m] segments (x1, y1, x2, y2)
    wall_radius: float  # [m]
    robot: tuple[float, float, float]  # (x [m], y [m], heading [rad])
    robot_radius: float  # [m]
    rays: tuple[float, ...]  # [m]
    ray_range: float  # [m]
    prey: tuple[tuple[float, float], ...] = ()
    prey_radius: float = 0.25  # [m]
    predators: tuple[tuple[float, float], ...] = ()
    predator_radius: float = 0.4  # [m]
    trail: tuple[tuple[float, float], ...] = ()
    events: tuple[FrameEvent, ...] = ()
    t: float | None = None  # [s] simulated, shown in the corner
    caption: str = ""  # a second line in the corner (e.g. the accumulated reward)

    @classmethod
    def of(
        cls,
        params: WorldParams,
        robot: Sequence[float],
        rays: Sequence[float],
        prey: Sequence[Sequence[float]] = (),
        predators: Sequence[Sequence[float]] = (),
        **extra,
    ) -> FrameState:
        """A state with the world's geometry from ``params``; creatures as (x, y, ...) tuples."""
        return cls(
            region_half_size=params.region_half_size,
            walls=tuple(params.walls),
            wall_radius=params.wall_radius,
            robot=(robot[0], robot[1], robot[2]),
            robot_radius=params.robot_radius,
            rays=tuple(rays),
            ray_range=params.ray_range,
            prey=tuple((c[0], c[1]) for c in prey),
            prey_radius=params.prey_radius,
            predators=tuple((c[0], c[1]) for c in predators),
            predator_radius=params.predator_radius,
            **extra,
        )

    @classmethod
    def from_world(
        cls,
        world: World,
        trail: Sequence[tuple[float, float]] = (),
        events: Sequence[FrameEvent] = (),
        caption: str = "",
    ) -> FrameState:
        """The state of a live (reset) world now; reads only, changes nothing."""
        return cls.of(
            world.params,
            world.robot_pose(),
            world.ray_distances(),
            world.prey_states(),
            world.predator_states(),
            trail=tuple(trail),
            events=tuple(events),
            t=world.time,
            caption=caption,
        )

    def ray_hits(self) -> list[tuple[float, float, bool]]:
        """Each ray's end (x, y) [m] in the world frame, and whether it met a wall there."""
        x, y, heading = self.robot
        count = len(self.rays)
        hits = []
        for i, distance in enumerate(self.rays):
            angle = heading + 2.0 * math.pi * i / count
            reach = self.robot_radius + distance
            hits.append((x + reach * math.cos(angle), y + reach * math.sin(angle), distance < self.ray_range))
        return hits


def view_box(region_half_size: float, size: tuple[int, int]) -> tuple[float, float]:
    """Half-width and half-height [m] of the drawn area, centred on the origin, fitting ``size``.

    The central region plus ``VIEW_MARGIN`` fits in the shorter side; the longer side shows
    more, so a metre is as many pixels across as up.
    """
    width, height = size
    half = region_half_size + VIEW_MARGIN
    if width >= height:
        return half * width / height, half
    return half, half * height / width


def world_to_pixel(state: FrameState, size: tuple[int, int], x: float, y: float) -> tuple[float, float]:
    """Where world point (x, y) [m] lands in a frame of ``size`` = (W, H): (column, row) [px]."""
    width, height = size
    hx, hy = view_box(state.region_half_size, size)
    return (x + hx) / (2.0 * hx) * width, (hy - y) / (2.0 * hy) * height


def render_frame(state: FrameState, size: tuple[int, int] = (480, 480)) -> np.ndarray:
    """Draw ``state`` as an (H, W, 3) uint8 RGB array of ``size`` = (W, H) pixels.

    Long on purpose: one drawing, read top to bottom in the order it is painted (the region, walls,
    rays, creatures, robot, trail, events, caption), each layer a few lines.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    width, height = size
    if width < 16 or height < 16:
        raise ValueError(f"a frame must be at least 16x16 pixels, got {width}x{height}")
    dpi = 100
    figure = Figure(figsize=(width / dpi, height / dpi), dpi=dpi, facecolor=COLOURS["background"])
    axes = figure.add_axes((0.0, 0.0, 1.0, 1.0))
    axes.set_axis_off()
    hx, hy = view_box(state.region_half_size, size)
    axes.set_xlim(-hx, hx)
    axes.set_ylim(-hy, hy)
    px_per_m = width / (2.0 * hx)
    points_per_m = px_per_m * 72.0 / dpi  # line widths are in points
    s = state.region_half_size
    axes.plot([-s, s, s, -s, -s], [-s, -s, s, s, -s], color=COLOURS["region"], linewidth=1.0, zorder=1)
    if state.walls:
        axes.add_collection(
            LineCollection(
                [((x1, y1), (x2, y2)) for x1, y1, x2, y2 in state.walls],
                colors=COLOURS["wall"],
                linewidths=max(1.0, 2.0 * state.wall_radius * points_per_m),
                capstyle="round",
                zorder=2,
            )
        )
    if len(state.trail) > 1:
        axes.add_collection(LineCollection([state.trail], colors=COLOURS["trail"], linewidths=1.5, alpha=0.8, zorder=3))
    x, y, heading = state.robot
    hits = state.ray_hits()
    rim = [
        (
            x + state.robot_radius * math.cos(heading + 2.0 * math.pi * i / len(hits)),
            y + state.robot_radius * math.sin(heading + 2.0 * math.pi * i / len(hits)),
        )
        for i in range(len(hits))
    ]
    if hits:
        segments = [(start, (hx_, hy_)) for start, (hx_, hy_, _) in zip(rim, hits, strict=True)]
        axes.add_collection(LineCollection(segments, colors=COLOURS["ray"], linewidths=0.8, zorder=4))
        met = [(hx_, hy_) for hx_, hy_, hit in hits if hit]
        if met:
            xs, ys = zip(*met, strict=True)
            axes.scatter(
                xs,
                ys,
                s=max(5.0, 0.2 * points_per_m) ** 2,
                color=COLOURS["hit"],
                zorder=5,
                linewidths=0,
            )
    for px, py in state.prey:
        axes.add_patch(Circle((px, py), state.prey_radius, color=COLOURS["prey"], zorder=6))
    for px, py in state.predators:
        axes.add_patch(Circle((px, py), state.predator_radius, color=COLOURS["predator"], zorder=6))
    for event in state.events:
        ring = Circle(
            (event.x, event.y),
            2.2 * state.robot_radius,
            fill=False,
            linewidth=2.0,
            edgecolor=COLOURS.get(event.kind, COLOURS["text"]),
            zorder=7,
        )
        axes.add_patch(ring)
    axes.add_patch(Circle((x, y), state.robot_radius, color=COLOURS["robot"], zorder=8))
    # The heading: a short white bar from half the radius to the rim (the centre stays robot-coloured).
    c, n = math.cos(heading), math.sin(heading)
    axes.plot(
        [x + 0.45 * state.robot_radius * c, x + state.robot_radius * c],
        [y + 0.45 * state.robot_radius * n, y + state.robot_radius * n],
        color=COLOURS["heading"],
        linewidth=max(1.0, 0.12 * points_per_m),
        solid_capstyle="butt",
        zorder=9,
    )
    lines = []
    if state.t is not None:
        lines.append(f"t = {state.t:6.2f} s")
    if state.caption:
        lines.append(state.caption)
    if lines:
        axes.text(
            0.015,
            0.985,
            "\n".join(lines),
            transform=axes.transAxes,
            va="top",
            ha="left",
            fontsize=max(6.0, min(11.0, height / 48.0)),
            family="monospace",
            color=COLOURS["text"],
            zorder=10,
        )
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    return np.ascontiguousarray(rgba[:, :, :3])


def hex_rgb(colour: str) -> tuple[int, int, int]:
    """'#1f5fbf' -> (31, 95, 191)."""
    return int(colour[1:3], 16), int(colour[3:5], 16), int(colour[5:7], 16)
