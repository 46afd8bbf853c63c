"""Stock TORCS 1.3.7 as a backend: launch it on each scenario, then drive it as any SCR server.

`reset(scenario)` writes the race for the scenario (see torcs_lerobot.torcs.race for how TORCS's
starting grid and our rolling start approximate the spawn), starts a fresh headless TORCS (about
20-40 ms) and identifies; from then on `ScrBackend` does the stepping, so views, events and time
mean the same as on any SCR server, except `time`: TORCS's own race clock (our robot's `raceTime`
field) since the reset. Poses come from our robot's `poses` field, so the camera renders real TORCS
states.

`camera="torcs"`: TORCS runs its GUI on a private Xvfb and each view carries TORCS's own frame of
that very state (`DrivingView.frame`, RGB uint8, the `TorcsCamera` crop: 176x320 by default; the env
scales it to its image size). The frame is drawn by our robot right before it sends the state, so
frame and poses belong together. With `frame_every=n` only every n-th control step since the
reset has a frame (the others: `frame=None`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from torcs_lerobot.driving import DrivingView
from torcs_lerobot.envs.backends.scr import ScrBackend
from torcs_lerobot.scr.client import ScrError, ScrShutdown
from torcs_lerobot.sim import CarControl, Scenario
from torcs_lerobot.sim.sensors import SNAKEOIL_ANGLES
from torcs_lerobot.torcs import TorcsCamera, TorcsError, TorcsInstance, race_for_scenario, race_track
from torcs_lerobot.tracks import TrackGeometry, load_track


class TorcsBackend:
    """One headless TORCS instance with our SCR robot; several backends run side by side."""

    def __init__(
        self,
        port: int | None = None,
        timeout: float = 10.0,
        track_angles: Sequence[float] = tuple(SNAKEOIL_ANGLES),
        torcs_robots: Sequence[tuple[str, int]] = (),
        reply_timeout_us: int = 0,
        camera: str = "ours",
        frame_every: int = 1,
        torcs_camera: TorcsCamera | None = None,
    ) -> None:
        """`port`: UDP port of our robot (a free one by default); `torcs_robots`: TORCS's own robots
        to add behind our cars, e.g. (("berniw", 1),); `reply_timeout_us`: how long TORCS waits for
        each action (0 = lock-step, the default; SCR's original is 10,000); `camera`: "torcs" for
        TORCS's own frames, "ours" for none; `frame_every`: draw a frame every n-th control step only
        (give the env's control steps per observation: each frame costs a software-GL render);
        `torcs_camera`: TORCS's window, crop and field of view."""
        if camera not in ("ours", "torcs"):
            raise ValueError(f"unknown camera {camera!r}: choose 'ours' (frames drawn by the env) or 'torcs'")
        if camera == "torcs" and reply_timeout_us != 0:
            raise ValueError("camera='torcs' needs lock-step (reply_timeout_us=0): a frame is read while TORCS waits")
        self.camera = replace(torcs_camera or TorcsCamera(), every=frame_every) if camera == "torcs" else None
        self.instance = TorcsInstance(port=port, timeout_us=reply_timeout_us, camera=self.camera)
        self.timeout = timeout
        self.track_angles = tuple(track_angles)
        self.torcs_robots = tuple(torcs_robots)
        self._scr: ScrBackend | None = None
        self._steps = 0  # control steps since the reset: the robot's index of the state it sends

    @property
    def port(self) -> int:
        return self.instance.port

    @property
    def track(self) -> TrackGeometry:
        if self._scr is None:
            raise RuntimeError("TorcsBackend has no track before the first reset(scenario)")
        return self._scr.track

    def reset(self, scenario: Scenario, seed: int | None = None) -> DrivingView:
        track = load_track(scenario.track)
        race = race_for_scenario(scenario, race_track(scenario.track), track.length, track.width, self.torcs_robots)
        if self._scr is not None:
            self._scr.close()
        self.instance.launch(race)
        self._scr = ScrBackend(track, port=self.port, timeout=self.timeout, track_angles=self.track_angles)
        self._steps = 0
        return self._with_frame(self._checked(self._scr.reset, scenario, seed))

    def step(self, control: CarControl) -> DrivingView:
        return self.hold(control, 1)

    def hold(self, control: CarControl, steps: int) -> DrivingView:
        """As `ScrBackend.hold`; the frame buffer holds the newest frame, so the frames of the
        steps in between, which nobody reads, are simply overwritten."""
        if self._scr is None:
            raise RuntimeError("call reset(scenario) before step()")
        view = self._checked(self._scr.hold, control, steps)
        self._steps += steps
        return self._with_frame(view)

    def _with_frame(self, view: DrivingView) -> DrivingView:
        """Attach TORCS's frame of this state (lock-step: the robot waits for our reply meanwhile)."""
        if self.camera is not None and self._steps % self.camera.every == 0:
            view.frame = self.instance.frames.read(self._steps, self.camera.crop_top)
        return view

    def _checked(self, call, *args):
        """Run an ScrBackend call; if TORCS itself died meanwhile, say so with its last output."""
        try:
            return call(*args)
        except ScrError as error:
            if isinstance(error, ScrShutdown) or self.instance.pid is not None:
                raise
            raise TorcsError(
                f"TORCS on port {self.port} stopped ({error}); its last output:\n{self.instance.output()}"
            ) from error

    def close(self) -> None:
        if self._scr is not None:
            self._scr.close()
            self._scr = None
        self.instance.close()
