"""Many `TorcsEnv`s stepping at once: a gymnasium `VectorEnv` with a few worker processes.

Why not gymnasium's `AsyncVectorEnv`: it runs one process per env and pays a pipe round trip per
env and step; with more envs than cores that traffic and the context switches eat the gain (2 envs
on 2 cores gave about 0.35x one env's steps/s). Here the envs are split into one share per core:
the calling process steps the first share itself (`step_in_caller`, the default) while each worker
process steps another, in turn: one round trip per worker and step, observations (the camera
frames) written into shared memory, only rewards, flags and infos pickled over the pipe. Stepping
in the caller matters on few cores: with only workers, the caller sat idle during a step and then
worked (unpickling, merging) while the workers waited, and 16 envs on 2 workers gave 0.93x one
env. The online loop batches its policy forward over all envs between two steps.

It behaves as gymnasium 1.x's vector envs do: next-step autoreset (the step after a terminal one
resets that env, returns its reset observation, reward 0 and the reset info), infos merged as
`VectorEnv._add_info` merges them (`merge_infos`: the same result key by key, since env by env it
cost more per step than an env's own Python; `info["state"]` of every env crosses the processes,
with its `_state` mask), reset seeds `seed + i`, `call` / `get_attr` / `set_attr`. Workers are started with `spawn`
(safe with threads and numba), and `close()` ends them all.

An idle worker polls its pipe for `worker_poll_s` (1 ms) before it sleeps in `recv`: on these
virtual machines a sleeping worker is slow to wake and steps slower for a while after. Polling
through the caller's short turn between two steps, a 16-env step on 2 cores took 3.63 ms instead
of 3.92 (the worker woke in 18 us instead of 32 and stepped its envs 3 % faster), and paired runs
gave 1.47-1.54x one env's steps/s instead of 1.31-1.37x. A worker whose last command came later
than its poll (the caller ran a policy's forward pass in between) sleeps at once, so polling never
takes a core from the caller's own threads for long; 0 turns it off.

With the camera (`observe_image`, our renderer), the frames are rendered by whichever process is
free (`share_frames`, the default; `envs.frames`): each env posts its frame as a render job once it
has stepped, and a process that is ahead renders the other's jobs instead of waiting at the step's
end, while the caller's unpickling and merging overlap the workers' rendering. Rendering is about
half of a step, so this evens out most of what one share costs more than the other in a step (its
envs' episodes ending, the host holding up one core). In nine `make bench` runs on 2 cores, 16 envs
stepped 1.63-1.70x one env's steps/s (median of 5 paired rounds), and 1.14-1.58x in the same runs
(seven of them) with each env rendering its own frames (`share_frames=False`).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import time
import traceback
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, create_shared_memory, read_from_shared_memory

from torcs_lerobot.envs.frames import SharedFrames
from torcs_lerobot.envs.torcs_env import TorcsEnv

CLOSE_TIMEOUT_S = 10.0  # how long close() waits for a worker before terminating it
WORKER_POLL_S = 0.001  # how long an idle worker polls for the next command before it sleeps


def default_workers(num_envs: int, step_in_caller: bool = True) -> int:
    """Worker processes for one share of envs per core this process may use (the caller's share
    included), never more shares than envs."""
    shares = max(1, min(num_envs, len(os.sched_getaffinity(0))))
    return shares - 1 if step_in_caller else shares


def make_vector_env(
    num_envs: int,
    num_workers: int | None = None,
    step_in_caller: bool = True,
    worker_poll_s: float = WORKER_POLL_S,
    share_frames: bool = True,
    **env_kwargs: Any,
) -> TorcsVectorEnv:
    """`num_envs` TorcsEnv(**env_kwargs) stepping together, one share per core (default): the
    caller's and those of `num_workers` worker processes."""
    return TorcsVectorEnv(
        num_envs,
        num_workers=num_workers,
        step_in_caller=step_in_caller,
        worker_poll_s=worker_poll_s,
        share_frames=share_frames,
        **env_kwargs,
    )


class TorcsVectorEnv(VectorEnv):
    """`num_envs` copies of `TorcsEnv(**env_kwargs)`, split over `num_workers` processes and, with
    `step_in_caller`, the calling process; with `share_frames`, any of them renders any env's frame."""

    def __init__(
        self,
        num_envs: int,
        num_workers: int | None = None,
        copy: bool = True,
        step_in_caller: bool = True,
        worker_poll_s: float = WORKER_POLL_S,
        share_frames: bool = True,
        **env_kwargs: Any,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if not worker_poll_s >= 0:
            raise ValueError(f"worker_poll_s must be >= 0 seconds (0: workers never poll), got {worker_poll_s}")
        num_workers = default_workers(num_envs, step_in_caller) if num_workers is None else num_workers
        shares = num_workers + int(step_in_caller)
        if num_workers < 0 or not 1 <= shares <= num_envs:
            raise ValueError(
                f"num_workers={num_workers}{' plus the caller' if step_in_caller else ''} must give 1 to "
                f"num_envs={num_envs} shares of envs: lower num_workers"
            )
        probe = TorcsEnv(**env_kwargs)  # the spaces and metadata; builds no race
        self.single_observation_space = probe.observation_space
        self.single_action_space = probe.action_space
        self.metadata = {**probe.metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        self.render_mode = probe.render_mode
        frames_here = share_frames and probe.observe_image and probe.camera == "ours"
        image_size = probe.image_size
        probe.close()
        self.num_envs = num_envs
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.copy = copy
        self.env_kwargs = env_kwargs

        context = multiprocessing.get_context("spawn")
        shared = create_shared_memory(self.single_observation_space, n=num_envs, ctx=context)
        self._observations = read_from_shared_memory(self.single_observation_space, shared, n=num_envs)
        # camera frames rendered by whichever process is free (see envs.frames), or by each env itself
        self._frames = SharedFrames(num_envs, image_size, context) if frames_here else None
        if self._frames is not None:
            self._frames.attach(self._observations["pixels"])
        bounds = np.linspace(0, num_envs, shares + 1).round().astype(int)
        slices = [slice(int(start), int(stop)) for start, stop in zip(bounds[:-1], bounds[1:])]
        # the caller's share (the first), then one per worker
        self._own, self._slices = (slices[0], slices[1:]) if step_in_caller else (slice(0, 0), slices)
        self._pipes: list[Connection] = []
        self._processes: list[multiprocessing.process.BaseProcess] = []
        self._group: EnvGroup | None = None
        self._reset_once = False  # render(): the shared frames are there once every env was reset
        for index, envs in enumerate(self._slices):
            parent, child = context.Pipe()
            process = context.Process(
                target=_worker,
                name=f"TorcsVectorEnv-worker-{index}",
                args=(child, envs, num_envs, env_kwargs, shared, self._frames, worker_poll_s),  # small: see _worker
                daemon=True,
            )
            process.start()
            child.close()
            self._pipes.append(parent)
            self._processes.append(process)
        own = (
            self._run_own(lambda: EnvGroup(self._own, env_kwargs, self._observations, self._frames))
            if step_in_caller
            else None
        )
        self._group = own[1] if own and own[0] else None  # set first: a worker's error closes it too
        self._gather(own)  # every share built its envs (or raised)

    # -- gymnasium VectorEnv API ---------------------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        """Reset every env (or those in `options["reset_mask"]`); an int seed gives env i `seed + i`."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"reset(seed=[...]) needs one seed per env ({self.num_envs}), got {len(seeds)}")
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, dtype=bool)), dtype=bool)
        if mask.shape != (self.num_envs,):
            raise ValueError(f"options['reset_mask'] must have shape ({self.num_envs},), got {mask.shape}")

        def requests(envs: slice) -> list:
            return [(seeds[i], options) if mask[i] else None for i in range(envs.start, envs.stop)]

        if self._frames is not None:
            self._frames.expect(mask)
        for pipe, envs in zip(self._pipes, self._slices):
            pipe.send(("reset", requests(envs)))
        own = self._run_own(lambda: self._group.reset(requests(self._own))) if self._group else None
        infos = self._merge_infos(self._gather(own))  # while the workers may still render frames
        self._finish_frames()
        self._reset_once |= bool(mask.all())
        return self._read_observations(), infos

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        if self._frames is not None:
            self._frames.expect(slice(None))
        for pipe, envs in zip(self._pipes, self._slices):
            pipe.send(("step", actions[envs].tolist()))  # a list pickles 10x faster than an array
        own = self._run_own(lambda: self._group.step(actions[self._own].tolist())) if self._group else None
        rewards = np.zeros(self.num_envs, dtype=np.float64)
        terminations = np.zeros(self.num_envs, dtype=np.bool_)
        truncations = np.zeros(self.num_envs, dtype=np.bool_)
        infos = []
        for envs, (worker_rewards, worker_terminations, worker_truncations, worker_infos) in zip(
            self._all_slices(), self._gather(own)
        ):
            rewards[envs] = worker_rewards
            terminations[envs] = worker_terminations
            truncations[envs] = worker_truncations
            infos.append(worker_infos)
        merged = self._merge_infos(infos)  # while the workers may still render frames
        self._finish_frames()
        return self._read_observations(), rewards, terminations, truncations, merged

    def render(self) -> tuple[np.ndarray | None, ...]:
        """Each env's `render()`; with shared frames, the frames just rendered for the observations
        (what each env's `render()` gives: its own camera has not followed its cars)."""
        if self._frames is not None and self.render_mode == "rgb_array" and self._reset_once:
            return tuple(frame.copy() for frame in self._observations["pixels"])
        return self.call("render")

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """`getattr(env, name)(*args, **kwargs)` on every env (or the attribute, if not callable)."""
        for pipe in self._pipes:
            pipe.send(("call", (name, args, kwargs)))
        own = self._run_own(lambda: self._group.call(name, args, kwargs)) if self._group else None
        return tuple(value for share_values in self._gather(own) for value in share_values)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        return self.call(name)

    def set_attr(self, name: str, values: Any) -> None:
        """Set `name` on every env: one value for all, or a list/tuple with one per env."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr({name!r}, values) needs one value per env ({self.num_envs}), got {len(values)}")
        for pipe, envs in zip(self._pipes, self._slices):
            pipe.send(("set_attr", (name, list(values[envs]))))
        own = self._run_own(lambda: self._group.set_attr(name, list(values[self._own]))) if self._group else None
        self._gather(own)

    def close_extras(self, **kwargs: Any) -> None:
        """Ask every worker to close its envs, then make sure no worker process is left."""
        for pipe in self._pipes:
            with contextlib.suppress(BrokenPipeError, OSError):  # that worker is gone already
                pipe.send(("close", None))
        if self._group is not None:
            self._group.close()
            self._group = None
        for process, pipe in zip(self._processes, self._pipes):
            process.join(CLOSE_TIMEOUT_S)
            if process.is_alive():
                process.terminate()
                process.join()
            pipe.close()

    def __del__(self) -> None:
        if not getattr(self, "closed", True) and (getattr(self, "_processes", None) or getattr(self, "_group", None)):
            self.close()

    def __repr__(self) -> str:
        caller = ", stepping some in the caller" if self._own.stop else ""
        return f"TorcsVectorEnv(num_envs={self.num_envs}, workers={len(self._processes)}{caller}, {self.env_kwargs})"

    # -- helpers -------------------------------------------------------------------------------
    def _all_slices(self) -> list[slice]:
        """The shares in the order `_gather` answers: the caller's (if any), then each worker's."""
        return [self._own, *self._slices] if self._own.stop else self._slices

    def _run_own(self, work) -> tuple[bool, Any]:
        """(ok, result or traceback) of the caller's share of a command, run while the workers run theirs."""
        try:
            return True, work()
        except Exception:
            return False, traceback.format_exc()

    def _gather(self, own: tuple[bool, Any] | None = None) -> list[Any]:
        """Every share's answer to the command just sent (`own`: the caller's, from `_run_own`, first),
        rendering posted frames while none has come; a share's error is raised here, once every
        worker answered."""
        answers: list[Any] = [None] * len(self._pipes)
        errors: list[tuple[int, str]] = []  # (-1 for the caller, else the worker's index, error)
        if own is not None and not own[0]:
            errors.append((-1, f"the caller's envs {self._own.start}..{self._own.stop - 1}: {own[1]}"))
        waiting = dict(zip(self._pipes, range(len(self._pipes))))
        while waiting:  # in the order they answer: the first answer is unpickled while others still step
            rendered = self._frames is not None and not errors and self._frames.render_next(self._own)
            for pipe in multiprocessing.connection.wait(list(waiting), timeout=0 if rendered else None):
                index = waiting.pop(pipe)
                ok, answers[index] = self._receive(index)
                if not ok:
                    errors.append((index, answers[index]))
        if errors:
            self.close()
            raise RuntimeError("TorcsVectorEnv: " + "\n".join(error for _, error in sorted(errors)))
        return answers if own is None else [own[1], *answers]

    def _receive(self, index: int) -> tuple[bool, Any]:
        """(ok, payload) from worker `index`; not ok: the error, naming the worker and its envs."""
        try:
            ok, payload = self._pipes[index].recv()
        except EOFError:
            ok, payload = (
                False,
                (
                    "the worker process died (killed, out of memory, or it could not start: a script "
                    'that makes a vector env needs `if __name__ == "__main__":`, see the worker\'s error above)'
                ),
            )
        if ok:
            return True, payload
        envs = self._slices[index]
        return False, f"worker {index} (envs {envs.start}..{envs.stop - 1}): {payload}"

    def _finish_frames(self) -> None:
        """Render the frames still posted and wait for those the workers took; raise a worker's error."""
        if self._frames is None or self._frames.finish(self._own, self._pipes):
            return
        errors = [self._receive(index)[1] for index, pipe in enumerate(self._pipes) if pipe.poll()]
        self.close()
        raise RuntimeError("TorcsVectorEnv: a worker failed while rendering frames: " + "\n".join(errors))

    def _merge_infos(self, worker_infos: list[list[dict[str, Any] | None]]) -> dict[str, Any]:
        """The workers' per-env infos merged as gymnasium merges them (None: env not reset)."""
        return merge_infos([info for infos in worker_infos for info in infos])

    def _read_observations(self) -> dict[str, np.ndarray]:
        if not self.copy:
            return self._observations
        return {key: value.copy() for key, value in self._observations.items()}


def merge_infos(infos: list[dict[str, Any] | None]) -> dict[str, Any]:
    """gymnasium's `VectorEnv._add_info` over `infos` (one per env, None: that env gave none), done
    key by key instead of env by env: the same arrays, `_key` masks and key order (the first env's
    value sets a key's dtype), in a fraction of the time."""
    if all(info is not None for info in infos) and _same_keys(infos):
        return _merge_alike(infos, np.full(len(infos), True))  # every step: all envs give the same keys
    present = [(i, info) for i, info in enumerate(infos) if info is not None]
    return _merge_present({}, present, len(infos))


def _same_keys(infos: list[Any]) -> bool:
    """Whether `infos` are dicts with the same keys, down every nested dict."""
    if not all(isinstance(info, dict) for info in infos):
        return False
    first = infos[0]
    return all(info.keys() == first.keys() for info in infos) and all(
        _same_keys([info[key] for info in infos]) for key, value in first.items() if isinstance(value, dict)
    )


def _merge_alike(infos: list[dict[str, Any]], every: np.ndarray) -> dict[str, Any]:
    """`merge_infos` of infos with the same keys throughout: each key's batch in one call, and each
    mask a copy of `every` (all True)."""
    merged: dict[str, Any] = {}
    for key, first in infos[0].items():
        values = [info[key] for info in infos]
        if isinstance(first, dict) and key != "final_obs":
            merged[key] = _merge_alike(values, every)
        else:
            merged[key] = _full_batch(None if key == "final_obs" else first, values)
        merged[f"_{key}"] = every.copy()
    return merged


def _merge_present(merged: dict[str, Any], infos: list[tuple[int, dict[str, Any]]], n: int) -> dict[str, Any]:
    """`merge_infos` in general: (env index, info) of the envs that gave one, which may differ in keys."""
    for key in dict.fromkeys(key for _, info in infos for key in info):  # first appearance order
        present = [(i, info[key]) for i, info in infos if key in info]
        first = present[0][1]
        if key != "final_obs" and isinstance(first, dict):
            merged[key] = _merge_present({}, present, n)
        else:
            array = np.full(n, None, dtype=object) if key == "final_obs" else _empty_batch(first, n)
            for i, value in present:
                array[i] = value
            merged[key] = array
        mask = merged[f"_{key}"] = np.zeros(n, dtype=np.bool_)
        mask[[i for i, _ in present]] = True
    return merged


def _full_batch(first: Any, values: list[Any]) -> np.ndarray:
    """What `_add_info` fills for a key every env has, built in one call (arrays: one (n, ...) array;
    `first` None: an object array, as for `final_obs`)."""
    if isinstance(first, np.ndarray):
        return np.array(values, dtype=first.dtype)
    if type(first) in (int, float, bool) or isinstance(first, np.number):
        return np.array(values, dtype=type(first))
    array = np.empty(len(values), dtype=object)
    for i, value in enumerate(values):
        array[i] = value  # one by one: a list value stays one object
    return array


def _empty_batch(value: Any, n: int) -> np.ndarray:
    """The empty batch `_add_info` makes for a value of this type."""
    if type(value) in (int, float, bool) or isinstance(value, np.number):
        return np.zeros(n, dtype=type(value))
    if isinstance(value, np.ndarray):
        return np.zeros((n, *value.shape), dtype=value.dtype)
    return np.full(n, fill_value=None, dtype=object)


class EnvGroup:
    """The envs of one share, stepped in turn by one process (a worker, or the caller), each
    observation written into the shared `views` (numpy views of every env's slot); with `frames`,
    each env's camera frame is posted there instead, for any process to render."""

    def __init__(
        self, share: slice, env_kwargs: dict[str, Any], views: dict[str, np.ndarray], frames: SharedFrames | None
    ) -> None:
        self.first = share.start
        self.envs: list[TorcsEnv] = []
        try:
            self.envs = [TorcsEnv(**env_kwargs) for _ in range(share.stop - share.start)]
        except Exception:
            self.close()
            raise
        self.views = views
        self.frames = frames
        for env in self.envs:
            env.frame_elsewhere = frames is not None
        self.pending_reset = [False] * len(self.envs)  # next-step autoreset: this env ended at the previous step

    def _publish(self, k: int, observation: dict[str, np.ndarray], new_episode: bool) -> None:
        for key, value in observation.items():
            self.views[key][self.first + k] = value
        if self.frames is not None:
            view = self.envs[k].view
            self.frames.post(self.first + k, self.envs[k].scenario.track, view.poses, view.dims, new_episode)

    def step(self, actions: list) -> tuple[list, list, list, list]:
        rewards, terminations, truncations, infos = [], [], [], []
        for k, (env, action) in enumerate(zip(self.envs, actions)):
            resets = self.pending_reset[k]
            if resets:
                observation, info = env.reset()
                reward, terminated, truncated = 0.0, False, False
            else:
                observation, reward, terminated, truncated, info = env.step(action)
            self.pending_reset[k] = terminated or truncated
            self._publish(k, observation, new_episode=resets)
            rewards.append(reward)
            terminations.append(terminated)
            truncations.append(truncated)
            infos.append(info)
        return rewards, terminations, truncations, infos

    def reset(self, requests: list) -> list:
        """(seed, options) per env, None for an env not in the reset mask; returns the infos (None there)."""
        infos = []
        for k, (env, request) in enumerate(zip(self.envs, requests)):
            if request is None:
                infos.append(None)
                continue
            seed, options = request
            observation, info = env.reset(seed=seed, options=options)
            self.pending_reset[k] = False
            self._publish(k, observation, new_episode=True)
            infos.append(info)
        return infos

    def call(self, name: str, args: tuple, kwargs: dict) -> list:
        values = []
        for env in self.envs:
            attribute = getattr(env, name)
            values.append(attribute(*args, **kwargs) if callable(attribute) else attribute)
        return values

    def set_attr(self, name: str, values: list) -> None:
        for env, value in zip(self.envs, values):
            setattr(env, name, value)

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _worker(
    pipe: Connection,
    share: slice,
    num_envs: int,
    env_kwargs: dict[str, Any],
    shared: Any,
    frames: SharedFrames | None,
    poll_s: float,
) -> None:
    """Hold the envs `share` of all `num_envs`; answer each command with (ok, payload) until "close",
    then render posted frames while the step lasts (`frames`), and poll `poll_s` for the next
    command before sleeping (see the module's docstring).

    The observation space is made here, not passed: pickled (its pixel bounds) it is about 260 KB,
    more than a pipe holds, and a worker that cannot start (a script without a `__main__` guard)
    then left the parent blocked for ever writing it, instead of failing."""
    group: EnvGroup | None = None
    try:
        probe = TorcsEnv(**env_kwargs)  # builds no race
        space = probe.observation_space
        probe.close()
        views = read_from_shared_memory(space, shared, n=num_envs)
        if frames is not None:
            frames.attach(views["pixels"])
        group = EnvGroup(share, env_kwargs, views, frames)
        commands = {
            "step": group.step,
            "reset": group.reset,
            "call": lambda data: group.call(*data),
            "set_attr": lambda data: group.set_attr(*data),
        }
        pipe.send((True, None))
        poll = poll_s
        while True:
            waiting_since = time.perf_counter()
            while not pipe.poll() and time.perf_counter() - waiting_since < poll:
                pass
            command, data = pipe.recv()
            # Poll for the next command only while commands come within the poll: a caller that takes
            # longer between steps (a policy's forward pass) would find us asleep anyway.
            poll = poll_s if time.perf_counter() - waiting_since < poll_s else 0.0
            if command == "close":
                break
            if command not in commands:
                raise ValueError(f"unknown command {command!r}")
            pipe.send((True, commands[command](data)))
            if frames is not None:
                frames.render_while_expected(share, pipe)
    except KeyboardInterrupt:
        pass  # the main process is being interrupted too; it closes us
    except Exception:
        with contextlib.suppress(BrokenPipeError, OSError):
            pipe.send((False, traceback.format_exc()))
    finally:
        if group is not None:
            group.close()
        pipe.close()
