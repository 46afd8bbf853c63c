"""TrackGeometry: a track sampled uniformly by distance from start, with fast queries."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from torcs_lerobot.tracks import kernels
from torcs_lerobot.tracks.layout import Layout

MAX_SAMPLE_SPACING = 0.5  # m; the contract asks for <= 1 m


@dataclass(frozen=True, eq=False)
class TrackGeometry:
    """Centreline, width, sides and surfaces of a closed track, in TORCS's world frame.

    Arrays are (n,) float64 samples at s = i * ds, read-only (load_track caches and shares them).
    Barriers stand at the outer edge of each side.
    """

    name: str
    category: str
    length: float
    width: float
    ds: float
    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    left_side_width: np.ndarray
    right_side_width: np.ndarray
    surface_friction: float
    left_side_friction: np.ndarray
    right_side_friction: np.ndarray
    banking: np.ndarray | None = None  # (n,) rad, + = left edge higher (the road tilts right); None = flat
    _kernel_arrays: tuple[np.ndarray, ...] = field(init=False, repr=False)

    def __post_init__(self):
        if self.banking is None:
            object.__setattr__(self, "banking", np.zeros_like(self.s))
        half = self.width / 2.0
        normal_x, normal_y = -np.sin(self.heading), np.cos(self.heading)
        edges = (self.x + half * normal_x, self.y + half * normal_y, self.x - half * normal_x, self.y - half * normal_y)
        arrays = (self.s, self.x, self.y, self.z, self.heading, self.curvature, *edges)
        for array in (
            *arrays,
            self.left_side_width,
            self.right_side_width,
            self.left_side_friction,
            self.right_side_friction,
            self.banking,
        ):
            array.flags.writeable = False
        object.__setattr__(self, "_kernel_arrays", arrays)

    @classmethod
    def from_layout(cls, layout: Layout, max_spacing: float = MAX_SAMPLE_SPACING) -> TrackGeometry:
        """Sample a layout's sub-segments every ds <= max_spacing metres."""
        length = layout.total_length
        n = max(2, math.ceil(length / max_spacing))
        ds = length / n
        s = np.arange(n) * ds
        seg, x, y, heading = layout.pose_at(s)
        t = s - layout.start_s[seg]
        frac = t / layout.length[seg]
        z = layout.z0[seg] + (layout.z1[seg] - layout.z0[seg]) * frac
        banking = layout.banking0[seg] + (layout.banking1[seg] - layout.banking0[seg]) * frac
        side = layout.side_width0[seg] + (layout.side_width1[seg] - layout.side_width0[seg]) * frac[:, None]
        heading = np.arctan2(np.sin(heading), np.cos(heading))
        return cls(
            name=layout.name,
            category=layout.category,
            length=length,
            width=layout.width,
            ds=ds,
            s=s,
            x=x,
            y=y,
            z=z,
            heading=heading,
            curvature=layout.curvature[seg],
            left_side_width=np.ascontiguousarray(side[:, 1]),
            right_side_width=np.ascontiguousarray(side[:, 0]),
            surface_friction=layout.surface_friction,
            left_side_friction=np.ascontiguousarray(layout.side_friction[seg, 1]),
            right_side_friction=np.ascontiguousarray(layout.side_friction[seg, 0]),
            banking=banking,
        )

    @property
    def n(self) -> int:
        return self.s.shape[0]

    def arrays(self) -> tuple[np.ndarray, ...]:
        """What the kernels in `tracks.kernels` take, in `kernels.ARRAY_NAMES` order."""
        return self._kernel_arrays

    def locate(self, x: float, y: float, hint: int = -1) -> tuple[float, float, int]:
        """(distance from start in [0, length), lateral +left, sample index to pass as next hint)."""
        return kernels.locate(float(x), float(y), int(hint), *self._kernel_arrays)

    def to_world(self, s: float, lateral: float) -> tuple[float, float, float]:
        """(x, y, track heading) of the point `lateral` metres left of the centreline at `s`."""
        return kernels.to_world(float(s), float(lateral), *self._kernel_arrays)

    def heading_at(self, s: float) -> float:
        return kernels.heading_at(float(s), *self._kernel_arrays)

    def curvature_at(self, s: float) -> float:
        return kernels.curvature_at(float(s), *self._kernel_arrays)

    def z_at(self, s: float) -> float:
        """Centreline elevation at `s`, m."""
        return kernels.z_at(float(s), *self._kernel_arrays)

    def relative_heading(self, s: float, yaw: float) -> float:
        """Track heading minus yaw, wrapped to (-pi, pi] (SCR's `angle`)."""
        return kernels.wrap_angle(self.heading_at(s) - float(yaw))

    def ray_distances(
        self, x: float, y: float, directions: np.ndarray, max_range: float = 200.0, hint: int = -1
    ) -> np.ndarray:
        """Distance along each world direction (rad) to the main-track edge, capped at max_range.

        All -1 when (x, y) is off the main track, like SCR's track sensor.
        """
        directions = np.ascontiguousarray(directions, dtype=np.float64)
        return kernels.ray_distances(float(x), float(y), directions, float(max_range), int(hint), *self._kernel_arrays)
