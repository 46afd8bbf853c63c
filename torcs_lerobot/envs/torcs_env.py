"""`torcs_lerobot/Torcs-v0`: TORCS driving as a gymnasium env, on any backend.

Observation (a Dict, keys named the way LeRobot's env processing expects them):
- `pixels`: the first-person camera frame, (H, W, 3) uint8 RGB, 110x200 by default (InfoGAIL's crop);
- `agent_pos`: InfoGAIL's 10-d auxiliary vector: speedX, speedY, speedZ (km/h), the actions at t-1
  and t-2 (steer, accel, brake each), damage;
- `sensors`: the full SCR sensor vector (79 values, `SCR_VECTOR_NAMES` order).

Reward follows InfoGAIL (Li, Song, Ermon 2017): metres raced in the step, and -200 with termination
for a collision or damage, leaving the track, stalling or driving backwards.

`task` names the family ("pass", "turn", ...), never the side: a policy must not be told the latent
code it is meant to show. The side asked for (`pass_left`) only decides what `info["is_success"]`
judges; `info["behaviour"]` says which side the episode actually showed, and
`info["is_success_own_sides"]` whether it did the whole task on the sides it chose (for `mixed`,
whose scenarios state a side per sub-task; elsewhere it equals `is_success`). `info["state"]` carries the
privileged per-step record (every car's pose, the sensors, events) as plain values, so the judge,
the recorder and the online loop work through async vector envs (`DrivingView.from_state`).
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import gymnasium as gym
import numpy as np

from torcs_lerobot.driving import CAR1_TRB1_DIMS, CONTROL_HZ, SCR_FIELD_SLICES, DrivingView
from torcs_lerobot.envs.backends import make_backend
from torcs_lerobot.episodes import judge_episode
from torcs_lerobot.render import CameraRenderer
from torcs_lerobot.sim import SCR_VECTOR_NAMES, CarControl, Scenario
from torcs_lerobot.tasks import family_of, family_text, make_scenario, task_spec
from torcs_lerobot.tracks import TrackGeometry, load_track

AUX_NAMES = [
    "speedX", "speedY", "speedZ",
    "steer_t-1", "accel_t-1", "brake_t-1",
    "steer_t-2", "accel_t-2", "brake_t-2",
    "damage",
]  # fmt: skip
ACTION_NAMES = ["steer", "accel", "brake"]
CAMERAS = ("ours", "torcs")
FAILURE_REWARD = -200.0
# Stalling: below this speed (km/h) for STALL_TIME seconds, once GRACE_TIME has passed since reset.
STALL_SPEED_KMH = 2.0
STALL_TIME = 1.0
GRACE_TIME = 2.0
# The sensor fields read every step, in one fancy-index and `tolist` (cheaper than a float() per field).
_READ = np.array(
    [
        SCR_FIELD_SLICES[name].start
        for name in ("angle", "distRaced", "trackPos", "speedX", "speedY", "speedZ", "damage")
    ]
)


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
        camera: str = "ours",
        episode_steps: int | None = None,
        backend_kwargs: dict[str, Any] | None = None,
    ) -> None:
        """`episode_steps`: env steps after which an episode is truncated and judged (None: the
        scenario's time limit). Give it rather than gymnasium's `max_episode_steps`, whose wrapper
        ends the episode where the env cannot see it, so `info["is_success"]` would never be set."""
        self.task = family_of(task)
        self.asked = task  # the side asked for: for the judge only, never shown to a policy
        # What LeRobot may tell a policy about the task (lerobot-eval asks every env for it): the
        # family's text, never the side.
        self.task_description = family_text(task)
        height, width = image_size
        if height < 8 or width < 8:
            raise ValueError(f"image_size {image_size} is too small: give at least (8, 8), e.g. (110, 200)")
        if control_steps_per_step < 1:
            raise ValueError("control_steps_per_step must be >= 1 (1 = 50 Hz, 5 = 10 Hz)")
        if camera not in CAMERAS:
            raise ValueError(f"unknown camera {camera!r}: choose one of {', '.join(CAMERAS)}")
        if camera == "torcs" and backend != "torcs":
            raise ValueError(f"camera='torcs' renders inside real TORCS: use backend='torcs' (got {backend!r})")
        if episode_steps is not None and episode_steps < 1:
            raise ValueError(f"episode_steps must be >= 1 or None, got {episode_steps}")
        self.image_size = (int(height), int(width))
        self.control_steps_per_step = int(control_steps_per_step)
        self.observe_image = observe_image
        self.render_mode = render_mode
        self.camera = camera
        self.episode_steps = episode_steps
        self._max_episode_steps = episode_steps  # the name lerobot-eval reads its rollout length from
        # An int where it divides (10 at 10 Hz): video writers such as PyAV reject a float rate.
        fps = CONTROL_HZ / self.control_steps_per_step
        self.metadata = {**self.metadata, "render_fps": int(fps) if fps.is_integer() else fps}
        self.backend_name = backend
        kwargs = dict(backend_kwargs or {})
        if backend == "scr":
            kwargs.setdefault("track", task_spec(task).track)
        if camera == "torcs":
            kwargs["camera"] = "torcs"
            kwargs.setdefault("frame_every", self.control_steps_per_step)  # TORCS draws observed steps only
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
        self._previous_actions = (0.0,) * 6  # steer, accel, brake at t-1, then at t-2
        self._slow_since: float | None = None
        self._frame: np.ndarray | None = None
        # Set by a vector env that renders the camera frames itself (`envs.frames`): observations
        # then come without "pixels", which the vector env fills in.
        self.frame_elsewhere = False
        self._states: list[dict[str, Any]] = []  # info["state"] of every step of the episode, for the judge
        self._outcome: tuple[bool, int] | None = None  # (is_success, behaviour) once the episode has ended
        self._steps = 0

    # -- gymnasium API -------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        options = options or {}
        self.scenario = options.get("scenario") or make_scenario(self.asked, seed)
        if self.camera == "ours" and (self.observe_image or self.render_mode == "rgb_array"):
            # Build the camera before the race starts: an SCR server does not wait for a client
            # that is busy loading renderer kernels. The cars start somewhere new: no old hints.
            self._camera_for(load_track(self.scenario.track)).forget_cars()
        self.view = self.backend.reset(self.scenario, seed)
        self._previous_actions = (0.0,) * 6
        self._slow_since = None
        self._frame = None
        self._steps = 0
        state = self.view.as_state(self.scenario.name)
        self._states = [state]
        self._outcome = None
        _, dist_raced, _, *speeds, damage = state["sensors"][_READ].tolist()
        observation = self._observation(state["sensors"], speeds, damage)
        return observation, self._info(dist_raced, state, [], ended=False)

    def step(self, action):
        if self.view is None:
            raise RuntimeError("call reset() before step()")
        values = action.tolist() if isinstance(action, np.ndarray) else list(action)
        if len(values) != 3:
            raise ValueError(f"action must hold 3 values (steer, accel, brake), got {action!r}")
        steer, accel, brake = values  # clipped to the action space (conditionals: cheaper than min/max calls)
        steer = -1.0 if steer < -1.0 else 1.0 if steer > 1.0 else steer
        accel = 0.0 if accel < 0.0 else 1.0 if accel > 1.0 else accel
        brake = 0.0 if brake < 0.0 else 1.0 if brake > 1.0 else brake
        control = CarControl(steer, accel, brake)  # positional: the fields' order, a little cheaper per step
        start_raced = self._dist_raced
        self.view = view = self.backend.hold(control, self.control_steps_per_step)
        self._previous_actions = (steer, accel, brake, *self._previous_actions[:3])
        self._frame = None
        self._steps += 1

        state = view.as_state(self.scenario.name)
        self._states.append(state)
        angle, dist_raced, track_pos, *speeds, damage = state["sensors"][_READ].tolist()
        failures = self._failures(angle, speeds[0], track_pos, state["time"])
        terminated = bool(failures)
        reward = dist_raced - start_raced + (FAILURE_REWARD if terminated else 0.0)
        out_of_steps = self.episode_steps is not None and self._steps >= self.episode_steps
        truncated = not terminated and (state["time"] >= self.scenario.max_time or out_of_steps)
        info = self._info(dist_raced, state, failures, ended=terminated or truncated)
        return self._observation(state["sensors"], speeds, damage), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self.view is None:
            return None
        return self._camera_frame()

    def close(self) -> None:
        self.backend.close()

    # -- helpers -------------------------------------------------------------------------------
    def _failures(self, angle: float, speed: float, track_pos: float, time: float) -> list[str]:
        """InfoGAIL's episode-ending events that happened in this step (speed in km/h)."""
        events = self.view.events
        failures = []
        if events.car_collision or events.wall_collision or events.damage_delta > 0.0:
            failures.append("collision")
        if abs(track_pos) > 1.0:
            failures.append("off_track")
        if speed < STALL_SPEED_KMH and time > GRACE_TIME:
            self._slow_since = time if self._slow_since is None else self._slow_since
            if time - self._slow_since >= STALL_TIME:
                failures.append("stalled")
        else:
            self._slow_since = None
        if speed > STALL_SPEED_KMH and math.cos(angle) < 0.0:
            failures.append("backwards")
        return failures

    def _observation(self, sensors: np.ndarray, speeds: list[float], damage: float) -> dict[str, np.ndarray]:
        aux = np.array((*speeds, *self._previous_actions, damage), dtype=np.float32)  # AUX_NAMES order
        if self.frame_elsewhere:
            return {"agent_pos": aux, "sensors": sensors.copy()}
        pixels = self._camera_frame() if self.observe_image else np.zeros((*self.image_size, 3), dtype=np.uint8)
        return {"pixels": pixels, "agent_pos": aux, "sensors": sensors.copy()}

    def _camera_frame(self) -> np.ndarray:
        if self._frame is None:
            view = self.view
            if self.camera == "torcs":
                if view.frame is None:
                    raise RuntimeError("the torcs backend sent no camera frame: rebuild its robot with `make torcs`")
                height, width = self.image_size
                self._frame = cv2.resize(view.frame, (width, height), interpolation=cv2.INTER_AREA)
            else:
                self._frame = self._camera_for(view.track).render(view.poses, view.dims, 0)
        return self._frame

    def _camera_for(self, track: TrackGeometry) -> CameraRenderer:
        """The camera of `track`, built (and its kernels loaded by a first frame) on first use."""
        if self._camera is None or self._camera.track is not track:
            height, width = self.image_size
            self._camera = CameraRenderer(track, height=height, width=width)
            x, y, heading = track.to_world(0.0, 0.0)
            self._camera.render(np.array([[x, y, 0.0, heading]]), np.array([CAR1_TRB1_DIMS]), 0)
        return self._camera

    def _info(self, dist_raced: float, state: dict[str, Any], failures: list[str], ended: bool) -> dict[str, Any]:
        self._dist_raced = dist_raced
        info = {
            "dist_raced": dist_raced,
            "time": state["time"],
            "task": self.task,
            "state": state,
            "failures": failures,
            "is_success": False,
            "is_success_own_sides": False,
            "behaviour": -1,
        }
        if ended:
            if self._outcome is None:  # judged once, even if a caller steps on past the end
                self._outcome = self._judge()
            info["is_success"], info["is_success_own_sides"], info["behaviour"] = self._outcome
        return info

    def _judge(self) -> tuple[bool, bool, int]:
        """Judge the episode that just ended from its states, as any consumer of `info` would: as
        asked, and on the sides the episode chose (they differ only where the scenario states sides
        that no policy input shows: `mixed`)."""
        track = self.view.track
        views = [DrivingView.from_state(state, track) for state in self._states]
        outcome = judge_episode(self.asked, self.scenario, views)
        own_sides = outcome.success
        if not own_sides and family_of(self.asked) == "mixed":
            own_sides = judge_episode(self.asked, self.scenario, views, stated_sides=False).success
        return outcome.success, own_sides, outcome.behaviour
