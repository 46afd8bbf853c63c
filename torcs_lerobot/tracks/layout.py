"""Build a track's sub-segments from its TORCS XML segment list, the way TORCS's track loader does.

TORCS (src/modules/track/track3.cpp, track4.cpp) splits every XML segment into `steps`
sub-segments, chains them from the right edge at (0, 0) heading +x, and finally shifts the whole
track by the minimum x, y, z of its extent (main track, borders and sides). This module reproduces
that, keeping for each sub-segment what the sampled geometry needs: start pose of the centreline,
length, signed curvature, centreline elevation and banking at both ends and the side widths and frictions.
Index 0 is the right side and 1 the left one throughout, as in TORCS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from torcs_lerobot.tracks.params import ParamsSection

DEFAULT_FRICTION = 0.8  # what TORCS uses for a surface it cannot find
UNSET = -100000.0  # TORCS's marker for "attribute not given"
EXTENT_ARC_POINTS = 36  # TORCS tests 36 points along each arc for the track's bounding box
TURN_SIGN = {"str": 0.0, "lft": 1.0, "rgt": -1.0}


@dataclass(frozen=True)
class Layout:
    """Sub-segments of a track in its final (shifted) world frame; one row per sub-segment."""

    name: str
    category: str
    width: float
    surface_friction: float
    start_s: np.ndarray  # (m,) distance from start of each sub-segment
    length: np.ndarray  # (m,)
    curvature: np.ndarray  # (m,) 1/radius, + for left turns, 0 for straights
    x0: np.ndarray  # (m,) centreline start point
    y0: np.ndarray
    heading0: np.ndarray  # (m,) centreline heading at the start, rad, not wrapped
    z0: np.ndarray  # (m,) centreline elevation at start and end
    z1: np.ndarray
    side_width0: np.ndarray  # (m, 2) border + side width beyond each edge at start, [right, left]
    side_width1: np.ndarray  # (m, 2) same at the end
    side_friction: np.ndarray  # (m, 2) friction of each side's surface
    banking0: np.ndarray  # (m,) banking at start and end, rad: atan((z left - z right) / width), + = left edge higher
    banking1: np.ndarray

    @property
    def total_length(self) -> float:
        return float(self.length.sum())

    def pose_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Sub-segment index and centreline (x, y, unwrapped heading) at distances from start."""
        seg = np.clip(np.searchsorted(self.start_s, s, side="right") - 1, 0, len(self.length) - 1)
        return (
            seg,
            *advance_along_arc(
                self.x0[seg], self.y0[seg], self.heading0[seg], self.curvature[seg], s - self.start_s[seg]
            ),
        )

    def end_pose(self) -> tuple[float, float, float]:
        """Centreline pose after the last sub-segment; equals the start pose when the track closes."""
        _, x, y, heading = self.pose_at(np.array([self.total_length]))
        return float(x[0]), float(y[0]), float(heading[0])


def advance_along_arc(x0, y0, heading0, curvature, t):
    """Pose reached after driving t metres along an arc of constant curvature (numpy, vectorised)."""
    kt = curvature * t
    straight = np.abs(kt) < 1e-9
    safe_k = np.where(straight, 1.0, curvature)
    along = np.where(straight, t, np.sin(kt) / safe_k)
    across = np.where(straight, 0.0, (1.0 - np.cos(kt)) / safe_k)
    x = x0 + along * np.cos(heading0) - across * np.sin(heading0)
    y = y0 + along * np.sin(heading0) + across * np.cos(heading0)
    return x, y, heading0 + kt


def track_spline(p0: float, p1: float, t0: float, t1: float, t: float) -> float:
    """Cubic Hermite profile TORCS uses for elevations (TrackSpline)."""
    t2 = t * t
    t3 = t2 * t
    h1 = 3.0 * t2 - 2.0 * t3
    return (1.0 - h1) * p0 + h1 * p1 + (t3 - 2.0 * t2 + t) * t0 + (t3 - t2) * t1


def _num(section: ParamsSection | None, key: str, default: float) -> float:
    return default if section is None else section.num(key, default)


def _text(section: ParamsSection | None, key: str, default: str) -> str:
    return default if section is None else section.text(key, default)


class _Format:
    """Where a track version keeps its segments, sides and borders (v3 flat keys, v4 sections)."""

    def __init__(self, version: int):
        self.version = version
        self.segments_path = "Main Track/Track Segments" if version >= 4 else "Main Track/segments"

    def side(self, section: ParamsSection, side: int) -> tuple[ParamsSection | None, str]:
        """The section holding a side's keys and the key prefix inside it."""
        if self.version >= 4:
            return section.section(("Right Side", "Left Side")[side]), ""
        return section, ("rside ", "lside ")[side]

    def border(self, section: ParamsSection, side: int) -> tuple[ParamsSection | None, str]:
        if self.version >= 4:
            return section.section(("Right Border", "Left Border")[side]), ""
        return section, ("rborder ", "lborder ")[side]


class _SurfaceTable:
    """Friction per surface name from the track's `Surfaces` section (v3 nests it under `List`)."""

    def __init__(self, root: ParamsSection):
        surfaces = root.section("Surfaces")
        listed = surfaces.section("List") if surfaces is not None else None
        self._sections = [s for s in (listed, surfaces) if s is not None]

    def friction(self, material: str) -> float:
        for section in self._sections:
            surface = section.children.get(material)
            if surface is not None:
                return surface.num("friction", DEFAULT_FRICTION)
        return DEFAULT_FRICTION


@dataclass(frozen=True)
class _Shape:
    """A segment's plan shape: turn sign (+1 left, -1 right, 0 straight) and TORCS's length."""

    turn_sign: float
    length: float
    radius: float = 0.0
    radius_end: float = 0.0
    arc: float = 0.0

    @classmethod
    def read(cls, seg: ParamsSection, where: str) -> _Shape:
        kind = seg.text("type")
        if kind not in TURN_SIGN:
            raise ValueError(f"{where}: unknown segment type {kind!r}, expected str, lft or rgt")
        if kind == "str":
            shape = cls(0.0, seg.num("lg", 0.0))
        else:
            radius = seg.num("radius", 0.0)
            radius_end = seg.num("end radius", radius)
            arc = seg.num("arc", 0.0)
            shape = cls(TURN_SIGN[kind], (radius + radius_end) / 2.0 * arc, radius, radius_end, arc)
        if shape.length <= 0.0:
            raise ValueError(f"{where}: non-positive length {shape.length}")
        return shape

    def sub_segments(self, steps: int) -> tuple[float, np.ndarray]:
        """Length of each of the `steps` sub-segments and their radii (0 for straights)."""
        sub_length = self.length / steps
        if self.turn_sign != 0.0 and self.radius_end != self.radius and steps != 1:
            radii = self.radius + (self.radius_end - self.radius) / (steps - 1) * np.arange(steps)
            return sub_length * self.arc / float(np.sum(sub_length / radii)), radii
        return sub_length, np.full(steps, self.radius)


class _Profile:
    """Elevation of both edges, carried from segment to segment as TORCS does."""

    def __init__(self, width: float, global_step_length: float):
        self.width = width
        self.global_step_length = global_step_length
        self.zel = self.zer = 0.0
        self.etgtl = self.etgtr = 0.0
        self.grade = UNSET

    def read(self, seg: ParamsSection, length: float) -> int:
        """Take a segment's elevation, banking and profile; returns its number of sub-segments."""
        half = self.width / 2.0
        zsl = seg.num("z start left", self.zel)
        zsr = seg.num("z start right", self.zer)
        zel = seg.num("z end left", self.zel)
        zer = seg.num("z end right", self.zer)
        zs = seg.num("z start", UNSET)
        ze = seg.num("z end", UNSET)
        self.grade = seg.num("grade", self.grade)  # a grade holds until another is given
        if zs != UNSET:
            zsl = zsr = zs
        else:
            zs = (zsl + zsr) / 2.0
        if ze != UNSET:
            zel = zer = ze
        elif self.grade != UNSET:
            ze = zs + length * self.grade
        else:
            ze = (zel + zer) / 2.0
        dz_start = math.tan(seg.num("banking start", math.atan2(zsl - zsr, self.width))) * half
        dz_end = math.tan(seg.num("banking end", math.atan2(zel - zer, self.width))) * half
        self.zsl, self.zsr = zs + dz_start, zs - dz_start
        self.zel, self.zer = ze + dz_end, ze - dz_end

        stgtl, stgtr = self.etgtl, self.etgtr
        if seg.text("profil", "spline") != "spline":
            # Linear: tangents equal to the rise make the Hermite spline a straight line.
            self.etgtl, self.etgtr = (self.zel - self.zsl) / length, (self.zer - self.zsr) / length
            stgtl, stgtr, steps = self.etgtl, self.etgtr, 1
        else:
            steps = int(seg.num("profil steps", 1.0))
            if steps == 1:
                step_length = seg.num("profil steps length", self.global_step_length)
                steps = int(length / step_length) + 1 if step_length else 1
            stgtl = seg.num("profil start tangent left", stgtl)
            self.etgtl = seg.num("profil end tangent left", self.etgtl)
            stgtr = seg.num("profil start tangent right", stgtr)
            self.etgtr = seg.num("profil end tangent right", self.etgtr)
            stgt = seg.num("profil start tangent", UNSET)
            etgt = seg.num("profil end tangent", UNSET)
            if stgt != UNSET:
                stgtl = stgtr = stgt
            if etgt != UNSET:
                self.etgtl = self.etgtr = etgt
        self.tangents = (stgtl * length, self.etgtl * length, stgtr * length, self.etgtr * length)
        return steps

    def edges_at(self, t: float) -> tuple[float, float]:
        """(left, right) edge elevation at fraction t of the current segment."""
        t_sl, t_el, t_sr, t_er = self.tangents
        return (track_spline(self.zsl, self.zel, t_sl, t_el, t), track_spline(self.zsr, self.zer, t_sr, t_er, t))


class _Sides:
    """Side and border widths and surfaces, carried from segment to segment as TORCS does."""

    def __init__(self, main: ParamsSection, fmt: _Format, surfaces: _SurfaceTable):
        self.fmt = fmt
        self.surfaces = surfaces
        sides = [fmt.side(main, side) for side in range(2)]
        type_key = "banking type" if fmt.version >= 4 else "type"
        self.end_width = [_num(sec, prefix + "width", 0.0) for sec, prefix in sides]
        self.start_width = list(self.end_width)
        self.material = [_text(sec, prefix + "surface", "grass") for sec, prefix in sides]
        # "tangent" sides continue the main track's banking, "level" ones stay at the edge's height.
        self.tangent = [_text(sec, prefix + type_key, "level") == "tangent" for sec, prefix in sides]
        self.border = [
            _num(sec, prefix + "width", 0.0) for sec, prefix in (fmt.border(main, side) for side in range(2))
        ]

    def read(self, seg: ParamsSection) -> None:
        for side in range(2):
            sec, prefix = self.fmt.side(seg, side)
            start = _num(sec, prefix + "start width", self.end_width[side])
            width = _num(sec, prefix + "width", start) if self.fmt.version >= 4 else start
            self.start_width[side] = start
            self.end_width[side] = _num(sec, prefix + "end width", width)
            self.material[side] = _text(sec, prefix + "surface", self.material[side])
            border_sec, border_prefix = self.fmt.border(seg, side)
            self.border[side] = _num(border_sec, border_prefix + "width", self.border[side])
        self.friction = [self.surfaces.friction(material) for material in self.material]

    def widths(self, step: int, steps: int) -> tuple[list[float], list[float]]:
        """Side widths (border excluded) at the start and end of a sub-segment; linear ramps."""
        ramp = [(self.end_width[i] - self.start_width[i]) / steps for i in range(2)]
        return (
            [self.start_width[i] + step * ramp[i] for i in range(2)],
            [self.start_width[i] + (step + 1) * ramp[i] for i in range(2)],
        )


class _Extent:
    """Running minimum of x, y, z over the track's extent; starts at 0 like TORCS's."""

    def __init__(self):
        self.x = self.y = self.z = 0.0

    def add_points(self, xs: np.ndarray, ys: np.ndarray) -> None:
        self.x = min(self.x, float(np.min(xs)))
        self.y = min(self.y, float(np.min(ys)))

    def add_z(self, *zs: float) -> None:
        self.z = min(self.z, *zs)


def _turn_extent(
    cx: float,
    cy: float,
    radial0: float,
    turn_sign: float,
    sub_arc: float,
    radius: float,
    half: float,
    border: list[float],
    side: list[float],
    mirror_v3: bool,
):
    """Points TORCS tests along a turn's edges: main, border and side edges on both sides.

    `side` holds each side's larger width over the sub-segment, as TORCS uses.
    """
    angles = radial0 + turn_sign * sub_arc * np.arange(1, EXTENT_ARC_POINTS + 1) / EXTENT_ARC_POINTS
    cos_a, sin_a = np.cos(angles), np.sin(angles)
    outward = (turn_sign, -turn_sign)  # radius change going outwards on the right, left side
    xs, ys = [], []
    for i in range(2):
        layers = ((0.0, True), (border[i], border[i] != 0.0), (border[i] + side[i], side[i] != 0.0))
        for k, (extra, exists) in enumerate(layers):
            r = radius + outward[i] * (half + extra)
            xs.append(cx + r * cos_a)
            # TORCS's v3 loader (track3.cpp) mirrors the y of the right border and side points
            # of right turns; the world frame's offset depends on it, so do the same.
            mirrored = mirror_v3 and i == 0 and k > 0 and exists
            ys.append(cy - r * sin_a if mirrored else cy + r * sin_a)
    return np.concatenate(xs), np.concatenate(ys)


def build_layout(root: ParamsSection, name: str) -> Layout:
    """Chain the XML segments of a parsed track file into shifted sub-segments."""
    header = root.section("Header")
    main = root.section("Main Track")
    if header is None or main is None:
        raise ValueError(f"track {name!r}: missing 'Header' or 'Main Track' section")
    fmt = _Format(int(header.num("version", 3)))
    segments = root.section(fmt.segments_path)
    if segments is None or not segments.children:
        raise ValueError(f"track {name!r}: no segments under {fmt.segments_path!r}")
    surfaces = _SurfaceTable(root)
    width = main.num("width", 15.0)
    half = width / 2.0
    profile = _Profile(width, main.num("profil steps length", 0.0))
    sides = _Sides(main, fmt, surfaces)
    extent = _Extent()

    x, y, alf, s = 0.0, half, 0.0, 0.0  # centreline start: the right edge is at (0, 0)
    rows: list[tuple] = []
    for seg_name, seg in segments.children.items():
        if seg.text("type") is None:
            continue
        shape = _Shape.read(seg, f"track {name!r}, segment {seg_name!r}")
        steps = profile.read(seg, shape.length)
        extent.add_z(profile.zsl, profile.zsr)
        sides.read(seg)
        sub_length, radii = shape.sub_segments(steps)

        for step in range(steps):
            z_left, z_right = profile.edges_at(step / steps)
            z_left_end, z_right_end = profile.edges_at((step + 1) / steps)
            side_start, side_end = sides.widths(step, steps)
            outer_start = [sides.border[i] + side_start[i] for i in range(2)]
            outer_end = [sides.border[i] + side_end[i] for i in range(2)]
            bank_slope = (z_left_end - z_right_end) / width
            extent.add_z(
                z_left_end,
                z_right_end,  # TORCS reaches these through the sides' vertices
                z_right_end - sides.tangent[0] * outer_end[0] * bank_slope,
                z_left_end + sides.tangent[1] * outer_end[1] * bank_slope,
            )
            radius = radii[step]
            curvature = shape.turn_sign / radius if shape.turn_sign != 0.0 else 0.0
            rows.append(
                (
                    s,
                    sub_length,
                    curvature,
                    x,
                    y,
                    alf,
                    (z_left + z_right) / 2.0,
                    (z_left_end + z_right_end) / 2.0,
                    outer_start,
                    outer_end,
                    list(sides.friction),
                    math.atan2(z_left - z_right, width),
                    math.atan2(z_left_end - z_right_end, width),
                )
            )

            if shape.turn_sign == 0.0:
                x += sub_length * math.cos(alf)
                y += sub_length * math.sin(alf)
                offsets = np.array(
                    [
                        -half,
                        half,
                        -half - sides.border[0],
                        half + sides.border[1],
                        -half - outer_end[0],
                        half + outer_end[1],
                    ]
                )
                extent.add_points(x - offsets * math.sin(alf), y + offsets * math.cos(alf))
            else:
                sub_arc = sub_length / radius
                cx = x - shape.turn_sign * radius * math.sin(alf)  # centre, on the turn's side
                cy = y + shape.turn_sign * radius * math.cos(alf)
                radial0 = alf - shape.turn_sign * math.pi / 2.0  # direction centre -> start point
                extent.add_points(
                    *_turn_extent(
                        cx,
                        cy,
                        radial0,
                        shape.turn_sign,
                        sub_arc,
                        radius,
                        half,
                        sides.border,
                        [max(side_start[i], side_end[i]) for i in range(2)],
                        mirror_v3=fmt.version < 4 and shape.turn_sign < 0.0,
                    )
                )
                alf += shape.turn_sign * sub_arc
                x = cx + radius * math.cos(radial0 + shape.turn_sign * sub_arc)
                y = cy + radius * math.sin(radial0 + shape.turn_sign * sub_arc)
            s += sub_length

    columns = [np.asarray(column, dtype=np.float64) for column in zip(*rows)]
    start_s, length, curvature, x0, y0, heading0, z0, z1, width0, width1, friction, banking0, banking1 = columns
    return Layout(
        name=name,
        category=header.text("category", ""),
        width=width,
        surface_friction=surfaces.friction(main.text("surface", "asphalt")),
        start_s=start_s,
        length=length,
        curvature=curvature,
        x0=x0 - extent.x,
        y0=y0 - extent.y,
        heading0=heading0,
        z0=z0 - extent.z,
        z1=z1 - extent.z,
        side_width0=width0,
        side_width1=width1,
        side_friction=friction,
        banking0=banking0,
        banking1=banking1,
    )
