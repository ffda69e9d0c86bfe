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
# Cameras: "fit" (the default) frames the central region and the robot with FIT_MARGIN around it,
# however far it went (the robot wins by keeping away from the centre: in the default run it is
# outside the region for ~470 of 600 s); "follow" centres the robot at the region's scale;
# "region" shows the central region only.  The page (static/view.js) has the same three, and zoom.
CAMERAS = ("fit", "follow", "region")
FIT_MARGIN = 2.0  # [m] ours: what a fitted view shows around the robot, its rays' reach by default
MARKER_INSET = 0.06  # ours: an off-screen marker sits this fraction of the half-width inside the edge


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
    camera: str = "fit"  # one of CAMERAS: what part of the world is drawn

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


def view_box(state: FrameState, size: tuple[int, int]) -> tuple[float, float, float, float]:
    """(centre x, centre y, half-width, half-height) [m] of the area ``state.camera`` draws in a
    frame of ``size`` = (W, H): the shorter side spans the box the camera wants, the longer side
    shows more, so a metre is as many pixels across as up.

    ``region``: the central region plus ``VIEW_MARGIN``, centred on the origin; ``follow``: the
    same size, centred on the robot; ``fit``: the smallest box holding both the region plus
    ``VIEW_MARGIN`` and the robot plus ``FIT_MARGIN`` (the region's box while the robot is inside).
    """
    if state.camera not in CAMERAS:
        raise ValueError(f"camera {state.camera!r}: expected one of {', '.join(CAMERAS)}")
    width, height = size
    half = state.region_half_size + VIEW_MARGIN
    x, y, _ = state.robot
    if state.camera == "region":
        cx, cy, hx, hy = 0.0, 0.0, half, half
    elif state.camera == "follow":
        cx, cy, hx, hy = x, y, half, half
    else:
        reach = state.robot_radius + FIT_MARGIN
        left, right = min(-half, x - reach), max(half, x + reach)
        bottom, top = min(-half, y - reach), max(half, y + reach)
        cx, cy, hx, hy = (left + right) / 2, (bottom + top) / 2, (right - left) / 2, (top - bottom) / 2
    if hx * height < hy * width:  # the frame is wider than the box: show more across
        hx = hy * width / height
    else:
        hy = hx * height / width
    return cx, cy, hx, hy


def world_to_pixel(state: FrameState, size: tuple[int, int], x: float, y: float) -> tuple[float, float]:
    """Where world point (x, y) [m] lands in a frame of ``size`` = (W, H): (column, row) [px]."""
    width, height = size
    cx, cy, hx, hy = view_box(state, size)
    return (x - cx + hx) / (2.0 * hx) * width, (cy + hy - y) / (2.0 * hy) * height


def offscreen_markers(state: FrameState, size: tuple[int, int]) -> list[tuple[str, float, float, float, float]]:
    """What the frame cannot show: the robot and each predator outside the drawn area, as
    (kind, x, y, angle [rad], distance [m]): a marker's place just inside the edge, towards it, and
    how far beyond the edge it is."""
    cx, cy, hx, hy = view_box(state, size)
    found = []
    for kind, (px, py) in [("robot", state.robot[:2]), *(("predator", p) for p in state.predators)]:
        dx, dy = px - cx, py - cy
        if abs(dx) <= hx and abs(dy) <= hy:
            continue
        scale = min(
            (hx * (1 - MARKER_INSET)) / abs(dx) if dx else math.inf,
            (hy * (1 - MARKER_INSET)) / abs(dy) if dy else math.inf,
        )
        mx, my = cx + dx * scale, cy + dy * scale
        beyond = math.hypot(dx, dy) * (1 - min(hx / abs(dx) if dx else math.inf, hy / abs(dy) if dy else math.inf))
        found.append((kind, mx, my, math.atan2(dy, dx), beyond))
    return found


def render_frame(state: FrameState, size: tuple[int, int] = (480, 480)) -> np.ndarray:
    """Draw ``state`` as an (H, W, 3) uint8 RGB array of ``size`` = (W, H) pixels.

    Long on purpose: one drawing, read top to bottom in the order it is painted (the region, walls,
    rays, creatures, robot, trail, events, caption), each layer a few lines.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Polygon

    width, height = size
    if width < 16 or height < 16:
        raise ValueError(f"a frame must be at least 16x16 pixels, got {width}x{height}")
    dpi = 100
    figure = Figure(figsize=(width / dpi, height / dpi), dpi=dpi, facecolor=COLOURS["background"])
    axes = figure.add_axes((0.0, 0.0, 1.0, 1.0))
    axes.set_axis_off()
    cx, cy, hx, hy = view_box(state, size)
    axes.set_xlim(cx - hx, cx + hx)
    axes.set_ylim(cy - hy, cy + hy)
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
    for kind, mx, my, angle, beyond in offscreen_markers(state, size):  # what is out of the picture, and where
        tip = 0.035 * hx
        points = [
            (mx + tip * math.cos(angle), my + tip * math.sin(angle)),
            (mx + tip * math.cos(angle + 2.5), my + tip * math.sin(angle + 2.5)),
            (mx + tip * math.cos(angle - 2.5), my + tip * math.sin(angle - 2.5)),
        ]
        axes.add_patch(Polygon(points, closed=True, color=COLOURS[kind], zorder=11))
        axes.text(
            mx - 2.2 * tip * math.cos(angle),
            my - 2.2 * tip * math.sin(angle),
            f"{beyond:.0f} m",
            ha="center",
            va="center",
            fontsize=max(6.0, min(9.0, height / 60.0)),
            color=COLOURS[kind],
            zorder=11,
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
