"""Top-down view for videos: track area, edges, cars as oriented rectangles, optional trail.

The track outlines are built once in world coordinates; each frame maps their points through one
affine transform (whole track north-up, or following the ego car heading-up) and fills the quads
between them that fall inside the image with OpenCV.
"""

import math

import cv2
import numpy as np

from torcs_lerobot.render import palette

_SUBPIXEL_BITS = 2  # OpenCV fixed-point vertices: quarter-pixel precision
EGO_COLOUR = (30, 200, 60)
TRAIL_COLOUR = (255, 140, 0)
BARRIER_LINE = (60, 60, 60)
MIN_CAR_PIXELS = 8.0
OUTLINES = ("left_outer", "left_edge", "right_edge", "right_outer")  # what the view draws


def track_outlines(track) -> dict[str, np.ndarray]:
    """(n, 2) world xy of the outer side edges, the road edges and the centreline, closed loops."""
    normal = np.stack([-np.sin(track.heading), np.cos(track.heading)], axis=1)
    centre = np.stack([track.x, track.y], axis=1)
    half = 0.5 * track.width
    return {
        "left_outer": centre + normal * (half + np.asarray(track.left_side_width))[:, None],
        "left_edge": centre + normal * half,
        "centre": centre,
        "right_edge": centre - normal * half,
        "right_outer": centre - normal * (half + np.asarray(track.right_side_width))[:, None],
    }


def quads_between(inner: np.ndarray, outer: np.ndarray) -> np.ndarray:
    """(n, 4, ...) quads between consecutive samples of two closed polylines (points or point indices)."""
    return np.stack([inner, np.roll(inner, -1, axis=0), np.roll(outer, -1, axis=0), outer], axis=1)


class TopDownRenderer:
    """`size` is (height, width) in pixels. follow=True centres the ego car, heading up, at
    `metres_per_pixel` (default 0.25); follow=False shows the whole track north-up."""

    def __init__(self, track, size=(400, 400), follow: bool = True, metres_per_pixel: float | None = None):
        height, width = size
        if height < 16 or width < 16:
            raise ValueError(f"size must be (height, width) of at least 16 pixels each, got {size}")
        self.track = track
        self.size = (int(height), int(width))
        self.follow = follow
        lines = track_outlines(track)
        n = len(track.x)
        self._points = np.concatenate([lines[name] for name in OUTLINES])
        self._outline = {name: np.arange(k * n, (k + 1) * n) for k, name in enumerate(OUTLINES)}
        self._layers = []  # (quads as (m, 4) indices into self._points, RGB) in drawing order
        for edge, outer, friction in (
            ("left_edge", "left_outer", track.left_side_friction),
            ("right_edge", "right_outer", track.right_side_friction),
        ):
            quads = quads_between(self._outline[edge], self._outline[outer])
            colours = palette.side_colours(friction)
            for colour in np.unique(colours, axis=0):
                self._layers.append((quads[(colours == colour).all(axis=1)], tuple(int(c) for c in colour)))
        road = quads_between(self._outline["right_edge"], self._outline["left_edge"])
        self._layers.append((road, palette.road_colour(track.surface_friction)))
        low, high = self._points.min(axis=0), self._points.max(axis=0)
        self._centre = 0.5 * (low + high)
        if metres_per_pixel is None:
            metres_per_pixel = 0.25 if follow else 1.05 * float(np.max((high - low) / np.array([width, height])))
        self.metres_per_pixel = metres_per_pixel
        self._background = np.empty((height, width, 3), dtype=np.uint8)
        self._background[:] = palette.terrain_colour(track)

    def render(self, poses: np.ndarray, dims: np.ndarray, ego: int = 0, trail: np.ndarray | None = None) -> np.ndarray:
        """(height, width, 3) uint8 RGB; `trail` is an optional (m, 2) world xy path drawn as a line."""
        poses = np.asarray(poses, dtype=np.float64)
        dims = np.asarray(dims, dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] != 4 or dims.shape != (poses.shape[0], 3):
            raise ValueError(f"poses must be (n, 4) x, y, z, yaw and dims (n, 3); got {poses.shape} and {dims.shape}")
        if not 0 <= ego < poses.shape[0]:
            raise ValueError(f"ego must index one of the {poses.shape[0]} cars, got {ego}")
        transform = self._transform(poses[ego])
        pixels = self._to_pixels(self._points, transform)
        inside = self._inside(pixels)
        image = self._background.copy()
        for quads, colour in self._layers:
            visible = quads[inside[quads].any(axis=1)]
            if len(visible):
                cv2.fillPoly(image, pixels[visible], colour, cv2.LINE_8, _SUBPIXEL_BITS)  # AA would seam quads
        for name, colour in (
            ("left_edge", palette.LINE),
            ("right_edge", palette.LINE),
            ("left_outer", BARRIER_LINE),
            ("right_outer", BARRIER_LINE),
        ):
            cv2.polylines(image, [pixels[self._outline[name]]], True, colour, 1, cv2.LINE_AA, _SUBPIXEL_BITS)
        if trail is not None and len(trail) > 1:
            trail_pixels = self._to_pixels(np.asarray(trail, dtype=np.float64)[:, :2], transform)
            cv2.polylines(image, [trail_pixels], False, TRAIL_COLOUR, 2, cv2.LINE_AA, _SUBPIXEL_BITS)
        for car in range(poses.shape[0]):
            colour = EGO_COLOUR if car == ego else palette.car_colour(car)
            self._draw_car(image, poses[car], dims[car], transform, colour)
        return image

    def _transform(self, ego_pose: np.ndarray) -> np.ndarray:
        """2x3 affine world xy -> pixel (x right, y down)."""
        height, width = self.size
        scale = 1.0 / self.metres_per_pixel
        if self.follow:
            centre, angle = ego_pose[:2], math.pi / 2 - ego_pose[3]  # ego yaw points up
        else:
            centre, angle = self._centre, 0.0
        cos_a, sin_a = math.cos(angle), math.sin(angle)
        linear = scale * np.array([[cos_a, -sin_a], [-sin_a, -cos_a]])
        offset = np.array([0.5 * width, 0.5 * height]) - linear @ centre
        return np.concatenate([linear, offset[:, None]], axis=1)

    @staticmethod
    def _to_pixels(points: np.ndarray, transform: np.ndarray) -> np.ndarray:
        """(m, 2) world xy -> (m, 2) int32 fixed-point pixel coordinates."""
        pixels = points @ transform[:, :2].T + transform[:, 2]
        return np.round(pixels * (1 << _SUBPIXEL_BITS)).astype(np.int32)

    def _inside(self, pixels: np.ndarray) -> np.ndarray:
        """Which points fall in the image (with a margin), so following the car stays cheap."""
        height, width = self.size
        margin = 50 << _SUBPIXEL_BITS
        x, y = pixels[:, 0], pixels[:, 1]
        return (
            (x > -margin)
            & (x < (width << _SUBPIXEL_BITS) + margin)
            & (y > -margin)
            & (y < (height << _SUBPIXEL_BITS) + margin)
        )

    def _draw_car(self, image: np.ndarray, pose: np.ndarray, dim: np.ndarray, transform: np.ndarray, colour) -> None:
        """Oriented rectangle with a dark nose stripe so the heading reads at a glance; at least
        MIN_CAR_PIXELS long so cars stay visible in the whole-track view."""
        x, y, yaw = pose[0], pose[1], pose[3]
        dim = dim * max(1.0, MIN_CAR_PIXELS * self.metres_per_pixel / dim[0])
        forward = np.array([math.cos(yaw), math.sin(yaw)])
        left = np.array([-forward[1], forward[0]])
        half_length, half_width = 0.5 * dim[0], 0.5 * dim[1]
        centre = np.array([x, y])

        def corners(front: float, back: float) -> np.ndarray:
            return np.array(
                [
                    centre + along * half_length * forward + side * half_width * left
                    for along, side in ((front, 1), (front, -1), (back, -1), (back, 1))
                ]
            )

        cv2.fillConvexPoly(image, self._to_pixels(corners(1.0, -1.0), transform), colour, cv2.LINE_AA, _SUBPIXEL_BITS)
        cv2.fillConvexPoly(
            image, self._to_pixels(corners(1.0, 0.6), transform), (20, 20, 20), cv2.LINE_AA, _SUBPIXEL_BITS
        )
