"""Human demonstrations: drive with the keyboard or a gamepad in a pygame window.

The window shows the camera frame the dataset records (`torcs_lerobot.render.CameraRenderer`),
scaled up, with the instruction and speed on top. Inputs are smoothed like a real car's: the
steering wheel turns at a limited rate and re-centres when released, pedals ramp up and down.

Events come from `event_source` (default `pygame.event.get`), so a test can post key presses on a
virtual display (`SDL_VIDEODRIVER=dummy`) and check the `CarControl` produced.
Closing the window or pressing Esc raises `HumanQuit`.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable

import numpy as np

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
import pygame  # noqa: E402

from torcs_lerobot.driving import DrivingView  # noqa: E402
from torcs_lerobot.episodes.progress import SubtaskProgress, frame_label  # noqa: E402
from torcs_lerobot.episodes.traffic import KMH, TrafficTracker  # noqa: E402
from torcs_lerobot.experts.control import rate_limit  # noqa: E402
from torcs_lerobot.render import CameraRenderer  # noqa: E402
from torcs_lerobot.sim import CarControl, Scenario  # noqa: E402
from torcs_lerobot.tasks import check_task, label_text, task_subtasks  # noqa: E402

STEER_RATE = 2.5  # steer units per second towards the input
PEDAL_RATE = 3.0  # pedal units per second
KEY_STEER_SPEED = 8.0  # m/s above which a held arrow key asks for less than full lock (~8/v)
GAMEPAD_DEADZONE = 0.08


class HumanQuit(Exception):
    """The human closed the window or pressed Esc."""


class KeyboardInput:
    """Arrow keys or WASD: left/right steer, up throttle, down brake."""

    LEFT = (pygame.K_LEFT, pygame.K_a)
    RIGHT = (pygame.K_RIGHT, pygame.K_d)
    THROTTLE = (pygame.K_UP, pygame.K_w)
    BRAKE = (pygame.K_DOWN, pygame.K_s)

    def __init__(self) -> None:
        self.held: set[int] = set()

    def open(self) -> None:
        pass

    def handle(self, event: pygame.event.Event) -> None:
        if event.type == pygame.KEYDOWN:
            self.held.add(event.key)
        elif event.type == pygame.KEYUP:
            self.held.discard(event.key)

    def targets(self, speed: float) -> tuple[float, float, float]:
        """(steer, accel, brake) the human asks for; + steer = left."""
        pressed = lambda keys: any(k in self.held for k in keys)  # noqa: E731
        authority = min(1.0, KEY_STEER_SPEED / max(speed, KEY_STEER_SPEED))
        steer = authority * (float(pressed(self.LEFT)) - float(pressed(self.RIGHT)))
        return steer, float(pressed(self.THROTTLE)), float(pressed(self.BRAKE))


class GamepadInput:
    """A gamepad: left stick x steers, right trigger throttles, left trigger brakes (SDL axis numbers).

    `joystick=None` opens no device and only reads posted events (tests, remote inputs).
    """

    def __init__(
        self, joystick: int | None = 0, steer_axis: int = 0, throttle_axis: int = 5, brake_axis: int = 2
    ) -> None:
        self.index = joystick
        self.steer_axis, self.throttle_axis, self.brake_axis = steer_axis, throttle_axis, brake_axis
        self.axes: dict[int, float] = {}
        self.device = None

    def open(self) -> None:
        if self.index is None:
            return
        pygame.joystick.init()
        if pygame.joystick.get_count() <= self.index:
            raise RuntimeError(
                f"no gamepad number {self.index} ({pygame.joystick.get_count()} connected): plug one in, "
                "or use make_expert('keyboard', task)"
            )
        self.device = pygame.joystick.Joystick(self.index)

    def handle(self, event: pygame.event.Event) -> None:
        if event.type == pygame.JOYAXISMOTION:
            self.axes[event.axis] = float(event.value)

    def targets(self, speed: float) -> tuple[float, float, float]:
        stick = self.axes.get(self.steer_axis, 0.0)
        steer = 0.0 if abs(stick) < GAMEPAD_DEADZONE else -stick  # stick left (negative) = steer left (+)
        trigger = lambda axis: (self.axes[axis] + 1.0) / 2.0 if axis in self.axes else 0.0  # noqa: E731 rest -1
        return steer, trigger(self.throttle_axis), trigger(self.brake_axis)


class HumanDriver:
    """Expert protocol for a human: the window opens on `reset`, each `act` reads the inputs."""

    def __init__(
        self,
        task: str,
        source: KeyboardInput | GamepadInput,
        *,
        scale: int = 4,
        fps: float = 10.0,
        realtime: bool = True,
        event_source: Callable[[], Iterable[pygame.event.Event]] = pygame.event.get,
    ) -> None:
        self.task = check_task(task)
        self.source = source
        self.scale = scale
        self.fps = fps
        self.realtime = realtime
        self.event_source = event_source
        self.screen = None
        self.camera = None

    def reset(self, scenario: Scenario, view: DrivingView) -> None:
        pygame.display.init()
        pygame.font.init()
        self.source.open()
        self.traffic = TrafficTracker(view.track)
        self.progress = SubtaskProgress(task_subtasks(self.task, scenario), view.track)
        self.progress.update(self.traffic.update(view))
        self.camera = CameraRenderer(view.track)
        height, width = self.camera.height, self.camera.width
        self.screen = pygame.display.set_mode((width * self.scale, height * self.scale))
        pygame.display.set_caption(f"torcs-lerobot: {self.task}")
        self.font = pygame.font.Font(None, 12 * self.scale // 2)
        self.clock = pygame.time.Clock()
        self.control = CarControl()
        self.time = view.time

    def act(self, view: DrivingView) -> CarControl:
        for event in self.event_source():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                raise HumanQuit("the demonstration was stopped by the human")
            self.source.handle(event)
        dt = view.time - self.time if view.time > self.time else 1.0 / self.fps
        self.time = view.time
        speed = view.field("speedX") * KMH
        steer, accel, brake = self.source.targets(speed)
        control = self.control
        self.control = CarControl(
            steer=rate_limit(control.steer, steer, STEER_RATE, dt),
            accel=rate_limit(control.accel, accel, PEDAL_RATE, dt),
            brake=rate_limit(control.brake, brake, PEDAL_RATE, dt),
        )
        self._show(view)
        if self.realtime:
            self.clock.tick(self.fps)
        return self.control

    def label(self, view: DrivingView) -> int:
        self.progress.update(self.traffic.update(view))
        return frame_label(self.task, self.progress)

    def close(self) -> None:
        pygame.display.quit()

    def _show(self, view: DrivingView) -> None:
        frame = self.camera.render(view.poses, view.dims, 0)
        surface = pygame.surfarray.make_surface(np.ascontiguousarray(frame.swapaxes(0, 1)))
        self.screen.blit(pygame.transform.scale(surface, self.screen.get_size()), (0, 0))
        text = f"{label_text(self.task, self.label(view))}   {view.field('speedX'):.0f} km/h   (Esc quits)"
        self.screen.blit(self.font.render(text, True, (255, 255, 255), (0, 0, 0)), (4, 4))
        pygame.display.flip()
