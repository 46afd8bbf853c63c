"""`torcs_lerobot/Torcs-v0`: TORCS driving as a gymnasium env, on any backend.

Observation (a Dict, keys named the way LeRobot's env processing expects them):
- `pixels`: the first-person camera frame, (H, W, 3) uint8 RGB, 110x200 by default (the brief's crop);
- `agent_pos`: the brief's 10-d auxiliary vector: speedX, speedY, speedZ (km/h), the actions at t-1
  and t-2 (steer, accel, brake each), damage;
- `sensors`: the full SCR sensor vector (79 values, `SCR_VECTOR_NAMES` order).

Reward follows the brief: metres raced in the step, and -200 with termination for a collision or
damage, leaving the track, stalling or driving backwards (InfoGAIL's episode-end rules).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from torcs_lerobot.driving import CAR1_TRB1_DIMS, CONTROL_HZ, DrivingView, merge_events
from torcs_lerobot.envs.backends import make_backend
from torcs_lerobot.render import CameraRenderer
from torcs_lerobot.sim import SCR_VECTOR_NAMES, CarControl, Scenario
from torcs_lerobot.tasks import check_task, make_scenario, task_spec
from torcs_lerobot.tracks import TrackGeometry, load_track

AUX_NAMES = [
    "speedX", "speedY", "speedZ",
    "steer_t-1", "accel_t-1", "brake_t-1",
    "steer_t-2", "accel_t-2", "brake_t-2",
    "damage",
]  # fmt: skip
ACTION_NAMES = ["steer", "accel", "brake"]
FAILURE_REWARD = -200.0
# Stalling: below this speed (km/h) for STALL_TIME seconds, once GRACE_TIME has passed since reset.
STALL_SPEED_KMH = 2.0
STALL_TIME = 1.0
GRACE_TIME = 2.0


class TorcsEnv(gym.Env):
    """One car, one scenario per episode; `backend` picks where the driving happens."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        task: str = "pass_left",
        backend: str = "embedded",
        image_size: tuple[int, int] = (110, 200),
        control_steps_per_step: int = 1,
        observe_image: bool = True,
        render_mode: str | None = "rgb_array",
        backend_kwargs: dict[str, Any] | None = None,
    ) -> None:
        check_task(task)
        height, width = image_size
        if height < 8 or width < 8:
            raise ValueError(f"image_size {image_size} is too small: give at least (8, 8), e.g. (110, 200)")
        if control_steps_per_step < 1:
            raise ValueError("control_steps_per_step must be >= 1 (1 = 50 Hz, 5 = 10 Hz)")
        self.task = task
        self.image_size = (int(height), int(width))
        self.control_steps_per_step = int(control_steps_per_step)
        self.observe_image = observe_image
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": CONTROL_HZ / self.control_steps_per_step}
        self.backend_name = backend
        kwargs = dict(backend_kwargs or {})
        if backend == "scr":
            kwargs.setdefault("track", task_spec(task).track)
        self.backend = make_backend(backend, **kwargs)
        self.observation_space = gym.spaces.Dict(
            {
                "pixels": gym.spaces.Box(0, 255, (*self.image_size, 3), dtype=np.uint8),
                "agent_pos": gym.spaces.Box(-np.inf, np.inf, (len(AUX_NAMES),), dtype=np.float32),
                "sensors": gym.spaces.Box(-np.inf, np.inf, (len(SCR_VECTOR_NAMES),), dtype=np.float32),
            }
        )
        self.action_space = gym.spaces.Box(
            low=np.array([-1.0, 0.0, 0.0], dtype=np.float32),
            high=np.array([1.0, 1.0, 1.0], dtype=np.float32),
        )
        self.scenario: Scenario | None = None
        self.view: DrivingView | None = None
        self._camera: CameraRenderer | None = None
        self._previous_actions = np.zeros((2, 3), dtype=np.float32)
        self._slow_since: float | None = None
        self._frame: np.ndarray | None = None

    # -- gymnasium API -------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        options = options or {}
        self.scenario = options.get("scenario") or make_scenario(self.task, seed)
        if self.observe_image or self.render_mode == "rgb_array":
            # Build the camera before the race starts: an SCR server does not wait for a client
            # that is busy loading renderer kernels.
            self._camera_for(load_track(self.scenario.track))
        self.view = self.backend.reset(self.scenario, seed)
        self._previous_actions[:] = 0.0
        self._slow_since = None
        self._frame = None
        return self._observation(), self._info(events=[])

    def step(self, action):
        if self.view is None:
            raise RuntimeError("call reset() before step()")
        action = np.clip(np.asarray(action, dtype=np.float32).reshape(3), self.action_space.low, self.action_space.high)
        control = CarControl(steer=float(action[0]), accel=float(action[1]), brake=float(action[2]))
        start_raced = self.view.field("distRaced")
        view = self.backend.step(control)
        events = view.events
        for _ in range(self.control_steps_per_step - 1):
            view = self.backend.step(control)
            events = merge_events(events, view.events)
        view.events = events
        self.view = view
        self._previous_actions[1] = self._previous_actions[0]
        self._previous_actions[0] = action
        self._frame = None

        failures = self._failures(view)
        terminated = bool(failures)
        reward = view.field("distRaced") - start_raced + (FAILURE_REWARD if terminated else 0.0)
        truncated = (not terminated) and view.time >= self.scenario.max_time
        return self._observation(), float(reward), terminated, bool(truncated), self._info(failures)

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self.view is None:
            return None
        return self._camera_frame()

    def close(self) -> None:
        self.backend.close()

    # -- helpers -------------------------------------------------------------------------------
    def _failures(self, view: DrivingView) -> list[str]:
        """The brief's episode-ending events that happened in this step."""
        failures = []
        if view.events.car_collision or view.events.wall_collision or view.events.damage_delta > 0.0:
            failures.append("collision")
        if abs(view.field("trackPos")) > 1.0:
            failures.append("off_track")
        if view.field("speedX") < STALL_SPEED_KMH and view.time > GRACE_TIME:
            self._slow_since = view.time if self._slow_since is None else self._slow_since
            if view.time - self._slow_since >= STALL_TIME:
                failures.append("stalled")
        else:
            self._slow_since = None
        if np.cos(view.field("angle")) < 0.0 and view.field("speedX") > STALL_SPEED_KMH:
            failures.append("backwards")
        return failures

    def _observation(self) -> dict[str, np.ndarray]:
        view = self.view
        aux = np.empty(len(AUX_NAMES), dtype=np.float32)
        aux[0:3] = (view.field("speedX"), view.field("speedY"), view.field("speedZ"))
        aux[3:9] = self._previous_actions.reshape(-1)
        aux[9] = view.field("damage")
        if self.observe_image:
            pixels = self._camera_frame()
        else:
            pixels = np.zeros((*self.image_size, 3), dtype=np.uint8)
        return {"pixels": pixels, "agent_pos": aux, "sensors": view.sensors.astype(np.float32, copy=False)}

    def _camera_frame(self) -> np.ndarray:
        if self._frame is None:
            self._frame = self._camera_for(self.view.track).render(self.view.poses, self.view.dims, 0)
        return self._frame

    def _camera_for(self, track: TrackGeometry) -> CameraRenderer:
        """The camera of `track`, built (and its kernels loaded by a first frame) on first use."""
        if self._camera is None or self._camera.track is not track:
            height, width = self.image_size
            self._camera = CameraRenderer(track, height=height, width=width)
            x, y, heading = track.to_world(0.0, 0.0)
            self._camera.render(np.array([[x, y, 0.0, heading]]), np.array([CAR1_TRB1_DIMS]), 0)
        return self._camera

    def _info(self, events: list[str]) -> dict[str, Any]:
        view = self.view
        return {
            "dist_raced": view.field("distRaced"),
            "time": view.time,
            "events": events,
            "task": self.task,
        }
