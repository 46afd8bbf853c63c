"""First-person driver's-eye camera rendered from the track geometry and every car's pose.

The scene is drawn in painter's order, far to near: cross-sections of the track are sampled from a
little behind the camera to `view_distance` ahead (2 m apart near the car, spacing growing with
distance), each strip between two cross-sections is drawn as flat quads (sides, road, edge lines,
dashed centre line, barriers at the outer edge of the sides), and every opponent is drawn as shaded
boxes right after the strip that holds its nearest end, so nearer road and barriers correctly cover it.
Everything runs in one numba kernel on preallocated buffers.
"""

import math

import numpy as np
from numba import njit

from torcs_lerobot.render import palette
from torcs_lerobot.render.raster import MAX_VERTICES, draw_box, draw_polygon, shade, to_camera

# Lateral stations of one cross-section, right to left (indices into a section's points).
(
    RIGHT_BARRIER_TOP,
    RIGHT_OUTER,
    RIGHT_EDGE,
    RIGHT_LINE_OUT,
    RIGHT_LINE_IN,
    CENTRE_RIGHT,
    CENTRE_LEFT,
    LEFT_LINE_IN,
    LEFT_LINE_OUT,
    LEFT_EDGE,
    LEFT_OUTER,
    LEFT_BARRIER_TOP,
) = range(12)
N_STATIONS = 12

# Layout of the `style` array the kernel reads.
(
    HALF_WIDTH,
    EDGE_LINE_WIDTH,
    EDGE_LINE_MARGIN,
    CENTRE_LINE_WIDTH,
    DASH_LENGTH,
    DASH_PERIOD,
    BARRIER_HEIGHT,
    MIN_LINE_PIXELS,
    DETAIL_DISTANCE,
    BAND_LENGTH,
    HAZE_START,
    HAZE_END,
    HAZE_MAX,
    EYE_HEIGHT,
    DASH_PHASE,
    BAND_PHASE,
) = range(16)
N_STYLE = 16

# Layout of one row of the `cars` array the kernel reads.
CAR_X, CAR_Y, CAR_Z, CAR_YAW, CAR_LENGTH, CAR_WIDTH, CAR_HEIGHT, CAR_KEY, CAR_COLOUR = range(9)

# Rows of the colour table the kernel reads; car k > 0 has row CARS + (k - 1) % len(palette.CAR_COLOURS).
SKY_TOP, SKY_HORIZON, HAZE, TERRAIN, ROAD, LINE, BARRIER, BARRIER_BAND, GLASS, SHADOW, CARS = range(11)


@njit(cache=True)
def _haze(depth: float, style: np.ndarray) -> float:
    """Aerial-perspective blend factor: far things fade towards the haze colour."""
    t = (depth - style[HAZE_START]) / (style[HAZE_END] - style[HAZE_START])
    return style[HAZE_MAX] * min(1.0, max(0.0, t))


@njit(cache=True)
def _fill_background(
    image: np.ndarray, intrinsics: np.ndarray, horizon: float, colours: np.ndarray, style: np.ndarray
) -> None:
    """Sky gradient above the horizon row, hazy terrain below it (the ground beyond the track)."""
    colour = np.empty(3)
    haze_colour = colours[HAZE]
    for row in range(image.shape[0]):
        yc = row + 0.5
        if yc < horizon:
            t = min(1.0, max(0.0, yc / max(horizon, 1.0)))
            for c in range(3):
                colour[c] = colours[SKY_TOP, c] + t * (colours[SKY_HORIZON, c] - colours[SKY_TOP, c])
        else:
            depth = style[EYE_HEIGHT] * intrinsics[0] / max(yc - horizon, 1e-3)
            shade(colours, TERRAIN, 1.0, _haze(depth, style), haze_colour, colour)
        image[row, :, 0] = np.uint8(colour[0])
        image[row, :, 1] = np.uint8(colour[1])
        image[row, :, 2] = np.uint8(colour[2])


@njit(cache=True)
def _cross_section(
    camera: np.ndarray,
    intrinsics: np.ndarray,
    style: np.ndarray,
    x: float,
    y: float,
    z: float,
    heading: float,
    left_side: float,
    right_side: float,
    sections: np.ndarray,
    k: int,
) -> float:
    """Camera-space points of every station of one cross-section into sections[k] (N_STATIONS, 3).

    Lines are widened with depth to at least MIN_LINE_PIXELS so that they do not vanish far away.
    Returns the depth of the centreline point.
    """
    out = sections[k]
    to_camera(camera, x, y, z, out, CENTRE_LEFT)
    depth = out[CENTRE_LEFT, 2]
    min_width = style[MIN_LINE_PIXELS] * max(depth, 0.0) / intrinsics[0]
    edge_line = max(style[EDGE_LINE_WIDTH], min_width)
    centre_line = max(style[CENTRE_LINE_WIDTH], min_width)
    half = style[HALF_WIDTH]
    margin = style[EDGE_LINE_MARGIN]
    laterals = (
        -half - right_side,
        -half - right_side,
        -half,
        -half + margin,
        -half + margin + edge_line,
        -0.5 * centre_line,
        0.5 * centre_line,
        half - margin - edge_line,
        half - margin,
        half,
        half + left_side,
        half + left_side,
    )
    normal_x = -math.sin(heading)
    normal_y = math.cos(heading)
    for j in range(N_STATIONS):
        height = style[BARRIER_HEIGHT] if j == RIGHT_BARRIER_TOP or j == LEFT_BARRIER_TOP else 0.0  # noqa: SIM109 (numba)
        to_camera(camera, x + laterals[j] * normal_x, y + laterals[j] * normal_y, z + height, out, j)
    return depth


@njit(cache=True)
def _draw_band(
    image: np.ndarray,
    intrinsics: np.ndarray,
    sections: np.ndarray,
    k: int,
    j0: int,
    j1: int,
    t0: float,
    t1: float,
    colour: np.ndarray,
    quad: np.ndarray,
    px: np.ndarray,
    py: np.ndarray,
) -> None:
    """Fill the part t0..t1 (fractions along the strip from section k to k + 1) between stations j0 and j1."""
    for axis in range(3):
        n0 = sections[k, j0, axis]
        n1 = sections[k, j1, axis]
        f0 = sections[k + 1, j0, axis]
        f1 = sections[k + 1, j1, axis]
        quad[0, axis] = n0 + t0 * (f0 - n0)
        quad[1, axis] = n1 + t0 * (f1 - n1)
        quad[2, axis] = n1 + t1 * (f1 - n1)
        quad[3, axis] = n0 + t1 * (f0 - n0)
    draw_polygon(image, intrinsics, quad, 4, colour, px, py)


@njit(cache=True)
def _draw_periodic(
    image: np.ndarray,
    intrinsics: np.ndarray,
    sections: np.ndarray,
    k: int,
    j0: int,
    j1: int,
    s_near: float,
    s_far: float,
    period: float,
    phase: float,
    length: float,
    colour: np.ndarray,
    quad: np.ndarray,
    px: np.ndarray,
    py: np.ndarray,
) -> None:
    """Fill the pieces [k * period + phase, + length) of track distance that fall within strip k."""
    span = s_far - s_near
    if span <= 0.0:
        return
    start = math.floor((s_near - phase) / period) * period + phase
    while start < s_far:
        low = max(start, s_near)
        high = min(start + length, s_far)
        if high > low:
            t0 = (low - s_near) / span
            t1 = (high - s_near) / span
            _draw_band(image, intrinsics, sections, k, j0, j1, t0, t1, colour, quad, px, py)
        start += period


@njit(cache=True)
def _light(camera: np.ndarray) -> np.ndarray:
    """Unit vector towards a light above, behind and left of the driver, so that the rear, the
    sides and the top of a car ahead are lit differently."""
    right_x, right_y = camera[1, 0], camera[1, 1]
    forward_x, forward_y = -right_y, right_x  # level forward
    light = np.array([-0.35 * right_x - 0.55 * forward_x, -0.35 * right_y - 0.55 * forward_y, 0.75])
    return light / np.sqrt(np.sum(light * light))


@njit(cache=True)
def _draw_car(
    image: np.ndarray,
    camera: np.ndarray,
    intrinsics: np.ndarray,
    cars: np.ndarray,
    row: int,
    colours: np.ndarray,
    light: np.ndarray,
    style: np.ndarray,
    corners: np.ndarray,
    face: np.ndarray,
    colour: np.ndarray,
    px: np.ndarray,
    py: np.ndarray,
) -> None:
    """A car as a ground shadow, a body box and a glass cabin box with a body-coloured roof."""
    x, y, z, yaw = cars[row, CAR_X], cars[row, CAR_Y], cars[row, CAR_Z], cars[row, CAR_YAW]
    length, width, height = cars[row, CAR_LENGTH], cars[row, CAR_WIDTH], cars[row, CAR_HEIGHT]
    body = int(cars[row, CAR_COLOUR])
    forward = (x - camera[0, 0]) * camera[3, 0] + (y - camera[0, 1]) * camera[3, 1]
    args = (light, _haze(forward, style), colours[HAZE], corners, face, colour, px, py)
    body_top = z + 0.55 * height
    cabin_x = x - 0.1 * length * math.cos(yaw)
    cabin_y = y - 0.1 * length * math.sin(yaw)
    draw_box(
        image, camera, intrinsics, x, y, yaw, 0.5 * length, 0.5 * width, z, z + 0.02, colours, SHADOW, SHADOW, *args
    )
    # seen from below its roof line (a tall vehicle) the body hides the cabin, else the cabin sits on it
    for part in (0, 1) if camera[0, 2] >= body_top else (1, 0):
        if part == 0:
            draw_box(
                image,
                camera,
                intrinsics,
                x,
                y,
                yaw,
                0.5 * length,
                0.5 * width,
                z + 0.15 * height,
                body_top,
                colours,
                body,
                body,
                *args,
            )
        else:
            draw_box(
                image,
                camera,
                intrinsics,
                cabin_x,
                cabin_y,
                yaw,
                0.25 * length,
                0.43 * width,
                body_top,
                z + height,
                colours,
                GLASS,
                body,
                *args,
            )


@njit(cache=True)
def render_scene(
    image: np.ndarray,
    camera: np.ndarray,
    intrinsics: np.ndarray,
    style: np.ndarray,
    colours: np.ndarray,
    track_x: np.ndarray,
    track_y: np.ndarray,
    track_z: np.ndarray,
    track_heading: np.ndarray,
    left_side_width: np.ndarray,
    right_side_width: np.ndarray,
    left_side_colours: np.ndarray,
    right_side_colours: np.ndarray,
    sample_index: np.ndarray,
    sample_s: np.ndarray,
    sample_distance: np.ndarray,
    cars: np.ndarray,
    sections: np.ndarray,
) -> None:
    """Draw the track and cars of one frame over the background in `image`.

    Cross-sections are sample_index, near to far, with sample_s the increasing track distance along
    the view (for the dash and band pattern) and sample_distance their distance ahead of the ego car;
    `cars` rows are sorted by CAR_KEY, the distance ahead of their nearest end.
    """
    colour = np.empty(3)
    quad = np.empty((4, 3))
    px = np.empty(MAX_VERTICES)
    py = np.empty(MAX_VERTICES)
    corners = np.empty((8, 3))
    face = np.empty((4, 3))
    haze_colour = colours[HAZE]
    light = _light(camera)

    n_sections = sample_index.size
    depths = np.empty(n_sections)
    for k in range(n_sections):
        i = sample_index[k]
        depths[k] = _cross_section(
            camera,
            intrinsics,
            style,
            track_x[i],
            track_y[i],
            track_z[i],
            track_heading[i],
            left_side_width[i],
            right_side_width[i],
            sections,
            k,
        )

    car_args = (colours, light, style, corners, face, colour, px, py)
    next_car = cars.shape[0] - 1
    while next_car >= 0 and cars[next_car, CAR_KEY] >= sample_distance[n_sections - 1]:
        _draw_car(image, camera, intrinsics, cars, next_car, *car_args)
        next_car -= 1

    for k in range(n_sections - 2, -1, -1):
        i = sample_index[k]
        haze = _haze(depths[k], style)
        shade(right_side_colours, i, 1.0, haze, haze_colour, colour)
        _draw_band(image, intrinsics, sections, k, RIGHT_OUTER, RIGHT_EDGE, 0.0, 1.0, colour, quad, px, py)
        shade(left_side_colours, i, 1.0, haze, haze_colour, colour)
        _draw_band(image, intrinsics, sections, k, LEFT_EDGE, LEFT_OUTER, 0.0, 1.0, colour, quad, px, py)
        shade(colours, ROAD, 1.0, haze, haze_colour, colour)
        _draw_band(image, intrinsics, sections, k, RIGHT_EDGE, LEFT_EDGE, 0.0, 1.0, colour, quad, px, py)
        shade(colours, LINE, 1.0, haze, haze_colour, colour)
        _draw_band(image, intrinsics, sections, k, RIGHT_LINE_OUT, RIGHT_LINE_IN, 0.0, 1.0, colour, quad, px, py)
        _draw_band(image, intrinsics, sections, k, LEFT_LINE_IN, LEFT_LINE_OUT, 0.0, 1.0, colour, quad, px, py)
        detailed = depths[k] < style[DETAIL_DISTANCE]
        if detailed:
            _draw_periodic(
                image,
                intrinsics,
                sections,
                k,
                CENTRE_RIGHT,
                CENTRE_LEFT,
                sample_s[k],
                sample_s[k + 1],
                style[DASH_PERIOD],
                style[DASH_PHASE],
                style[DASH_LENGTH],
                colour,
                quad,
                px,
                py,
            )
        band = style[BAND_LENGTH]
        for bottom, top in ((RIGHT_OUTER, RIGHT_BARRIER_TOP), (LEFT_OUTER, LEFT_BARRIER_TOP)):
            shade(colours, BARRIER, 1.0, haze, haze_colour, colour)
            _draw_band(image, intrinsics, sections, k, bottom, top, 0.0, 1.0, colour, quad, px, py)
            if detailed:
                shade(colours, BARRIER_BAND, 1.0, haze, haze_colour, colour)
                _draw_periodic(
                    image,
                    intrinsics,
                    sections,
                    k,
                    bottom,
                    top,
                    sample_s[k],
                    sample_s[k + 1],
                    2.0 * band,
                    style[BAND_PHASE],
                    band,
                    colour,
                    quad,
                    px,
                    py,
                )
        while next_car >= 0 and cars[next_car, CAR_KEY] >= sample_distance[k]:
            _draw_car(image, camera, intrinsics, cars, next_car, *car_args)
            next_car -= 1

    while next_car >= 0:
        _draw_car(image, camera, intrinsics, cars, next_car, *car_args)
        next_car -= 1


def _sample_offsets(ds: float, behind: float, ahead: float, near_step: float, growth: float) -> np.ndarray:
    """Sample offsets (in track samples) of the cross-sections: near_step apart close to the car,
    then growing geometrically (step = growth * distance) so far strips stay a few pixels tall.
    Chords this long stay within a few centimetres of a 50 m radius arc near the car."""
    distances = [-behind]
    while distances[-1] < ahead:
        distances.append(distances[-1] + max(near_step, growth * distances[-1]))
    return np.unique(np.round(np.array(distances) / ds).astype(np.int64))


def _fit_to_lap(period: float, lap_length: float) -> float:
    """The period nearest `period` that fits a whole number of times into a lap, so that dashes
    and bands do not jump when the car crosses the start line."""
    return lap_length / max(1, round(lap_length / period))


class CameraRenderer:
    """Pinhole driver's-eye view: eye `eye_height` above the road, `eye_back` behind the car centre,
    looking along the car's yaw, pitched `pitch_deg` down from the road's grade; no OpenGL.

    Heights come from the track surface (the road z under each car), so a pose's z is not used.
    """

    def __init__(
        self,
        track,
        height: int = 110,
        width: int = 200,
        fov_deg: float = 80.0,
        eye_height: float = 1.1,
        eye_back: float = 0.5,
        pitch_deg: float = 4.0,
        view_distance: float = 200.0,
        near: float = 0.1,
        edge_line_width: float = 0.2,
        centre_line_width: float = 0.15,
        dash_length: float = 3.0,
        dash_period: float = 9.0,
        barrier_height: float = 1.0,
    ):
        if height < 8 or width < 8:
            raise ValueError(f"image size must be at least 8x8 pixels, got height={height}, width={width}")
        if not 10.0 <= fov_deg <= 170.0:
            raise ValueError(f"fov_deg must lie in [10, 170] degrees, got {fov_deg}")
        if eye_height <= 0.0 or near <= 0.0 or view_distance <= near:
            raise ValueError(
                f"need eye_height > 0, near > 0 and view_distance > near; "
                f"got eye_height={eye_height}, near={near}, view_distance={view_distance}"
            )
        self.track = track
        self.height = height
        self.width = width
        self.fov_deg = fov_deg
        self.eye_height = eye_height
        self.eye_back = eye_back
        self.pitch = math.radians(pitch_deg)
        focal = 0.5 * width / math.tan(math.radians(fov_deg) / 2.0)
        self._intrinsics = np.array([focal, 0.5 * width, 0.5 * height, near])

        self._x = np.ascontiguousarray(track.x, dtype=np.float64)
        self._y = np.ascontiguousarray(track.y, dtype=np.float64)
        self._z = np.ascontiguousarray(track.z, dtype=np.float64)
        self._heading = np.ascontiguousarray(track.heading, dtype=np.float64)
        self._left_width = np.ascontiguousarray(track.left_side_width, dtype=np.float64)
        self._right_width = np.ascontiguousarray(track.right_side_width, dtype=np.float64)
        self._left_colours = palette.side_colours(track.left_side_friction)
        self._right_colours = palette.side_colours(track.right_side_friction)
        self._colours = np.array(
            [
                palette.SKY_TOP,
                palette.SKY_HORIZON,
                palette.HAZE,
                palette.terrain_colour(track),
                palette.road_colour(track.surface_friction),
                palette.LINE,
                *palette.BARRIER,
                palette.GLASS,
                palette.SHADOW,
                *palette.CAR_COLOURS,
            ],
            dtype=np.float64,
        )
        style = np.zeros(N_STYLE)
        style[HALF_WIDTH] = 0.5 * track.width
        style[EDGE_LINE_WIDTH] = edge_line_width
        style[EDGE_LINE_MARGIN] = 0.1  # edge lines sit this far inside the road edge
        style[CENTRE_LINE_WIDTH] = centre_line_width
        style[DASH_LENGTH] = dash_length
        style[DASH_PERIOD] = _fit_to_lap(dash_period, track.length)
        style[BARRIER_HEIGHT] = barrier_height
        style[MIN_LINE_PIXELS] = 1.0
        style[DETAIL_DISTANCE] = 60.0  # dashes and barrier bands are drawn up to this depth
        style[BAND_LENGTH] = 0.5 * _fit_to_lap(8.0, track.length)  # 4 m red, 4 m white
        style[HAZE_START] = 0.25 * view_distance
        style[HAZE_END] = view_distance
        style[HAZE_MAX] = 0.6
        style[EYE_HEIGHT] = eye_height
        # DASH_PHASE and BAND_PHASE are set per frame: the view may look back along the track
        self._style = style

        self._n = self._x.size
        self._ds = float(track.ds)
        self._offsets = _sample_offsets(self._ds, eye_back + 8.0, view_distance, 2.0, 0.06)
        self._sections = np.empty((self._offsets.size, N_STATIONS, 3))
        self._camera = np.empty((4, 3))
        # car -> the track sample it was found at in the last frame: the next `locate`'s hint
        # (-1 or missing: none). A vector env hands each env's hints from frame to frame.
        self.hints: dict[int, int] = {}
        self._background = np.empty((height, width, 3), dtype=np.uint8)
        self._background_horizon = math.nan

    def render(self, poses: np.ndarray, dims: np.ndarray, ego: int = 0) -> np.ndarray:
        """(height, width, 3) uint8 RGB view from car `ego` given every car's (x, y, z, yaw) and
        (length, width, height)."""
        poses = np.asarray(poses, dtype=np.float64)
        dims = np.asarray(dims, dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] != 4:
            raise ValueError(f"poses must be an (n_cars, 4) array of x, y, z, yaw; got shape {poses.shape}")
        if dims.shape != (poses.shape[0], 3):
            raise ValueError(f"dims must be an (n_cars, 3) array of length, width, height; got shape {dims.shape}")
        if not 0 <= ego < poses.shape[0]:
            raise ValueError(f"ego must index one of the {poses.shape[0]} cars, got {ego}")

        s_ego, ego_index, ego_ground = self._locate(ego, poses[ego])
        horizon = self._place_camera(poses[ego], ego_index, ego_ground)
        image = self._background_below(horizon).copy()
        # a car facing against the track direction (spun round) sees the track behind it
        direction = 1 if math.cos(self._heading[ego_index] - poses[ego, 3]) >= 0.0 else -1
        track_s = (ego_index + direction * self._offsets) * self._ds
        sample_index = (ego_index + direction * self._offsets) % self._n
        sample_s = direction * track_s
        sample_distance = direction * (track_s - s_ego)
        self._set_pattern_phases(direction)
        cars = self._opponents(poses, dims, ego, s_ego, direction)

        render_scene(
            image,
            self._camera,
            self._intrinsics,
            self._style,
            self._colours,
            self._x,
            self._y,
            self._z,
            self._heading,
            self._left_width,
            self._right_width,
            self._left_colours,
            self._right_colours,
            sample_index,
            sample_s,
            sample_distance,
            cars,
            self._sections,
        )
        return image

    def forget_cars(self) -> None:
        """Drop each car's track-position hint: call it when the cars jump (a new race). An old hint
        within 50 m of a car's new position, on another leg of a track that passes that close, would
        place the car on that leg (`TrackGeometry.locate` walks from the hint)."""
        self.hints.clear()

    def _set_pattern_phases(self, direction: int) -> None:
        """Marks cover [phase + k * period, + length) of sample_s. Seen backwards (sample_s = -track
        distance) the same marks start at -(phase + length) mod period."""
        style = self._style
        band = style[BAND_LENGTH]
        for slot, phase, length, period in (
            (DASH_PHASE, 0.0, style[DASH_LENGTH], style[DASH_PERIOD]),
            (BAND_PHASE, band, band, 2.0 * band),
        ):
            style[slot] = phase if direction > 0 else -(phase + length) % period

    def _background_below(self, horizon: float) -> np.ndarray:
        """Sky and distant terrain for a horizon row; cached, as it only moves with the road's grade."""
        if horizon != self._background_horizon:
            _fill_background(self._background, self._intrinsics, horizon, self._colours, self._style)
            self._background_horizon = horizon
        return self._background

    def _locate(self, car: int, pose: np.ndarray) -> tuple[float, int, float]:
        """Track distance, sample index and road height under a car (hints make repeat calls cheap)."""
        s, _, hint = self.track.locate(float(pose[0]), float(pose[1]), self.hints.get(car, -1))
        self.hints[car] = hint
        position = s / self._ds
        index = int(position) % self._n
        frac = position - int(position)
        ground = (1.0 - frac) * self._z[index] + frac * self._z[(index + 1) % self._n]
        return s, index, ground

    def _place_camera(self, pose: np.ndarray, index: int, ground: float) -> float:
        """Set the camera rows (position, right, down, forward); return the horizon row."""
        x, y, yaw = float(pose[0]), float(pose[1]), float(pose[3])
        lookahead = max(1, int(round(2.0 / self._ds)))
        rise = self._z[(index + lookahead) % self._n] - self._z[(index - lookahead) % self._n]
        pitch = math.atan2(rise, 2 * lookahead * self._ds) - self.pitch
        cos_yaw, sin_yaw, cos_pitch, sin_pitch = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
        self._camera[:] = (
            (x - self.eye_back * cos_yaw, y - self.eye_back * sin_yaw, ground + self.eye_height),
            (sin_yaw, -cos_yaw, 0.0),  # right
            (sin_pitch * cos_yaw, sin_pitch * sin_yaw, -cos_pitch),  # down = forward x right
            (cos_pitch * cos_yaw, cos_pitch * sin_yaw, sin_pitch),  # forward
        )
        focal, _, cy, _ = self._intrinsics
        return cy + focal * math.tan(pitch)

    def _opponents(self, poses: np.ndarray, dims: np.ndarray, ego: int, s_ego: float, direction: int) -> np.ndarray:
        """Kernel rows of the other cars sorted by the distance of their nearest end ahead along the view."""
        half_lap = 0.5 * self.track.length
        rows = []
        for car in range(poses.shape[0]):
            if car == ego:
                continue
            s, _, ground = self._locate(car, poses[car])
            ahead = direction * ((s - s_ego + half_lap) % self.track.length - half_lap)
            x, y, _, yaw = poses[car]
            length, width, height = dims[car]
            colour = CARS + (car - 1) % len(palette.CAR_COLOURS)
            rows.append((x, y, ground, yaw, length, width, height, ahead - 0.5 * length, colour))
        rows.sort(key=lambda row: row[CAR_KEY])
        return np.array(rows, dtype=np.float64).reshape(len(rows), CAR_COLOUR + 1)
