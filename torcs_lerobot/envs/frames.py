"""Camera frames of a vector env's envs, rendered by whichever of its processes is free.

Why: with the camera, rendering is about half of an env step, and a frame is a pure function of
the cars' poses on a track, while the rest of a step is not (an env's state lives in one process).
So a `TorcsVectorEnv` splits each step in two. Each process steps its own envs without their frames
and posts a render job per env (the poses, in shared memory) as soon as that env has stepped; then
it renders posted jobs, its own first, until every job of the step is taken. A process that is
ahead, because its share was cheaper this step or the host held up the other core, takes jobs of the
other instead of waiting at the step's end, and the caller's own work on the step (unpickling and
merging the workers' infos) overlaps the workers' rendering.

A job's life: `PENDING` (the env has yet to step; set by the caller before it sends the command)
-> `POSTED` -> `TAKEN` -> `DONE`. Jobs are posted, taken and done under one lock, so each is
rendered exactly once and its frame is complete before anyone reads it.
The frames are the ones the env renders itself: the same `CameraRenderer` (one per track in each
process), handed each env's cars' track-position hints from frame to frame through shared memory,
and written into the vector env's shared observations.
"""

from __future__ import annotations

import multiprocessing.connection
from typing import Any

import numpy as np

from torcs_lerobot.render.camera import CameraRenderer
from torcs_lerobot.tracks import load_track

MAX_CARS = 16  # cars a job holds; an env with more renders its frame where it steps
TRACK_NAME_BYTES = 256  # a job's track name (what `load_track` takes), UTF-8
DONE, PENDING, POSTED, TAKEN = 0, 1, 2, 3


class SharedFrames:
    """The render jobs of `num_envs` envs with (height, width) cameras, shared by every process of a
    vector env; `attach(pixels)` in each process before it renders."""

    def __init__(self, num_envs: int, image_size: tuple[int, int], context: Any) -> None:
        self.num_envs = num_envs
        self.image_size = tuple(image_size)
        self._raw = {
            "poses": context.RawArray("d", num_envs * MAX_CARS * 4),
            "dims": context.RawArray("d", num_envs * MAX_CARS * 3),
            "cars": context.RawArray("i", num_envs),
            "hints": context.RawArray("q", num_envs * MAX_CARS),  # each car's camera hint, from frame to frame
            "tracks": context.RawArray("c", num_envs * TRACK_NAME_BYTES),
            "states": context.RawArray("b", num_envs),  # zeros: DONE
        }
        self._lock = context.Lock()
        self._views()
        self._hints[:] = -1  # none yet

    def __getstate__(self) -> dict[str, Any]:
        """What a worker process gets: the shared memory and the lock, no renderer or numpy view."""
        return {"num_envs": self.num_envs, "image_size": self.image_size, "_raw": self._raw, "_lock": self._lock}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._views()

    def _views(self) -> None:
        n = self.num_envs
        self._poses = np.frombuffer(self._raw["poses"], dtype=np.float64).reshape(n, MAX_CARS, 4)
        self._dims = np.frombuffer(self._raw["dims"], dtype=np.float64).reshape(n, MAX_CARS, 3)
        self._cars = np.frombuffer(self._raw["cars"], dtype=np.int32)
        self._hints = np.frombuffer(self._raw["hints"], dtype=np.int64).reshape(n, MAX_CARS)
        self._tracks = np.frombuffer(self._raw["tracks"], dtype=f"S{TRACK_NAME_BYTES}")
        self._states = np.frombuffer(self._raw["states"], dtype=np.int8)
        self._state_bytes = memoryview(self._raw["states"]).cast("B")
        self._cameras: dict[bytes, CameraRenderer] = {}  # track -> this process's camera on it
        self._pixels: np.ndarray | None = None

    def attach(self, pixels: np.ndarray) -> None:
        """Render into `pixels`, this process's (num_envs, height, width, 3) view of the shared frames."""
        if pixels.shape != (self.num_envs, *self.image_size, 3):
            raise ValueError(f"pixels must have shape {(self.num_envs, *self.image_size, 3)}, got {pixels.shape}")
        self._pixels = pixels

    # -- jobs -------------------------------------------------------------------------------------
    def expect(self, envs: slice | np.ndarray | list[int]) -> None:
        """The caller, before it sends a command: these envs (any numpy index: a slice, a mask, a
        list of envs) will post a frame."""
        with self._lock:
            self._states[envs] = PENDING

    def post(self, i: int, track: str, poses: np.ndarray, dims: np.ndarray, new_episode: bool) -> None:
        """Env `i` stepped (or, `new_episode`, reset): its frame shows `poses` / `dims` (one row per
        car, the ego first) on `track`."""
        name = str(track).encode()
        cars = poses.shape[0]
        if new_episode:  # the cars start somewhere new: their old hints could mislead (CameraRenderer.forget_cars)
            self._hints[i] = -1
        if cars > MAX_CARS or len(name) > TRACK_NAME_BYTES:  # does not fit a job: render it here
            self._states[i] = TAKEN
            self._render(i, name, poses, dims)
            return
        self._poses[i, :cars] = poses
        self._dims[i, :cars] = dims
        self._cars[i] = cars
        self._tracks[i] = name
        with self._lock:
            self._states[i] = POSTED

    def render_next(self, prefer: slice) -> bool:
        """Render one posted job, of an env in `prefer` if there is one; False when none is posted."""
        if POSTED not in bytes(self._state_bytes):  # a look without the lock: a waiting worker looks often
            return False
        with self._lock:
            states = bytes(self._state_bytes)
            i = states.find(POSTED, prefer.start, prefer.stop)
            if i < 0:
                i = states.find(POSTED)
                if i < 0:
                    return False
            self._states[i] = TAKEN
        cars = int(self._cars[i])
        self._render(i, bytes(self._tracks[i]), self._poses[i, :cars], self._dims[i, :cars])
        return True

    def render_while_expected(self, prefer: slice, pipe: multiprocessing.connection.Connection) -> None:
        """A worker, after answering: render jobs until every job is taken and no env has yet to post
        one, or until `pipe` has something to read (the next command, or the caller closing us)."""
        while True:
            if self.render_next(prefer):
                continue
            if PENDING not in bytes(self._state_bytes) or pipe.poll():
                return

    def finish(self, prefer: slice, pipes: list[multiprocessing.connection.Connection]) -> bool:
        """The caller, once every share answered: render what is left, then wait for the jobs that
        others took. False, leaving them, when a pipe has something to read first (a worker failed)."""
        while self.render_next(prefer):
            pass
        while not self.all_done():
            if any(pipe.poll() for pipe in pipes):
                return False
        with self._lock:  # orders our reads of the frames after the renderers' writes, on any CPU
            return True

    def all_done(self) -> bool:
        return not any(bytes(self._state_bytes))

    def _render(self, i: int, track: bytes, poses: np.ndarray, dims: np.ndarray) -> None:
        """Env `i`'s frame, by this process's camera on its track, with env `i`'s hints: each car is
        looked up on the track from where the env's last frame found it, whichever process drew
        that frame, so the frame is the one the env's own camera draws."""
        camera = self._cameras.get(track)
        if camera is None:
            height, width = self.image_size
            camera = self._cameras[track] = CameraRenderer(load_track(track.decode()), height=height, width=width)
        kept = min(poses.shape[0], MAX_CARS)  # an env with more cars keeps no hints for the rest
        camera.hints = dict(enumerate(self._hints[i, :kept].tolist()))
        self._pixels[i] = camera.render(poses, dims, 0)
        self._hints[i, :kept] = [camera.hints[car] for car in range(kept)]
        with self._lock:
            self._states[i] = DONE
