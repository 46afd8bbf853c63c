"""Many `TorcsEnv`s stepping at once: a gymnasium `VectorEnv` with a few worker processes.

Why not gymnasium's `AsyncVectorEnv`: it runs one process per env and pays a pipe round trip per
env and step; with more envs than cores that traffic and the context switches eat the gain (2 envs
on 2 cores gave about 0.35x one env's steps/s). Here each worker process holds several envs and
steps them in turn: one round trip per worker and step, observations (the camera frames) written
into shared memory, only rewards, flags and infos pickled over the pipe. The online loop batches
its policy forward over all envs between two steps.

It behaves as gymnasium 1.x's vector envs do: next-step autoreset (the step after a terminal one
resets that env, returns its reset observation, reward 0 and the reset info), infos merged as
`VectorEnv._add_info` merges them (`merge_infos`: the same result key by key, since env by env it
cost more per step than an env's own Python; `info["state"]` of every env crosses the processes,
with its `_state` mask), reset seeds `seed + i`, `call` / `get_attr` / `set_attr`. Workers are started with `spawn`
(safe with threads and numba), and `close()` ends them all.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import traceback
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, create_shared_memory, read_from_shared_memory

from torcs_lerobot.envs.torcs_env import TorcsEnv

CLOSE_TIMEOUT_S = 10.0  # how long close() waits for a worker before terminating it


def default_workers(num_envs: int) -> int:
    """One worker per core this process may use, never more than envs."""
    return max(1, min(num_envs, len(os.sched_getaffinity(0))))


def make_vector_env(num_envs: int, num_workers: int | None = None, **env_kwargs: Any) -> TorcsVectorEnv:
    """`num_envs` TorcsEnv(**env_kwargs) stepping together in `num_workers` processes (default: one per core)."""
    return TorcsVectorEnv(num_envs, num_workers=num_workers, **env_kwargs)


class TorcsVectorEnv(VectorEnv):
    """`num_envs` copies of `TorcsEnv(**env_kwargs)`, split over `num_workers` processes."""

    def __init__(self, num_envs: int, num_workers: int | None = None, copy: bool = True, **env_kwargs: Any) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        num_workers = default_workers(num_envs) if num_workers is None else num_workers
        if not 1 <= num_workers <= num_envs:
            raise ValueError(f"num_workers must be in [1, num_envs={num_envs}], got {num_workers}")
        probe = TorcsEnv(**env_kwargs)  # the spaces and metadata; builds no race
        self.single_observation_space = probe.observation_space
        self.single_action_space = probe.action_space
        self.metadata = {**probe.metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        self.render_mode = probe.render_mode
        probe.close()
        self.num_envs = num_envs
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.copy = copy
        self.env_kwargs = env_kwargs

        context = multiprocessing.get_context("spawn")
        shared = create_shared_memory(self.single_observation_space, n=num_envs, ctx=context)
        self._observations = read_from_shared_memory(self.single_observation_space, shared, n=num_envs)
        bounds = np.linspace(0, num_envs, num_workers + 1).round().astype(int)
        self._slices = [slice(int(start), int(stop)) for start, stop in zip(bounds[:-1], bounds[1:])]
        self._pipes: list[Connection] = []
        self._processes: list[multiprocessing.process.BaseProcess] = []
        for index, envs in enumerate(self._slices):
            parent, child = context.Pipe()
            process = context.Process(
                target=_worker,
                name=f"TorcsVectorEnv-worker-{index}",
                args=(child, envs, num_envs, env_kwargs, shared),
                daemon=True,
            )
            process.start()
            child.close()
            self._pipes.append(parent)
            self._processes.append(process)
        self._gather()  # every worker built its envs (or raised)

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
        for pipe, envs in zip(self._pipes, self._slices):
            resets = [(seeds[i], options) if mask[i] else None for i in range(envs.start, envs.stop)]
            pipe.send(("reset", resets))
        infos = self._merge_infos(self._gather())  # first: the observations are in once every worker answered
        return self._read_observations(), infos

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        for pipe, envs in zip(self._pipes, self._slices):
            pipe.send(("step", actions[envs].tolist()))  # a list pickles 10x faster than an array
        rewards = np.zeros(self.num_envs, dtype=np.float64)
        terminations = np.zeros(self.num_envs, dtype=np.bool_)
        truncations = np.zeros(self.num_envs, dtype=np.bool_)
        infos = []
        for envs, (worker_rewards, worker_terminations, worker_truncations, worker_infos) in zip(
            self._slices, self._gather()
        ):
            rewards[envs] = worker_rewards
            terminations[envs] = worker_terminations
            truncations[envs] = worker_truncations
            infos.append(worker_infos)
        return self._read_observations(), rewards, terminations, truncations, self._merge_infos(infos)

    def render(self) -> tuple[np.ndarray | None, ...]:
        return self.call("render")

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """`getattr(env, name)(*args, **kwargs)` on every env (or the attribute, if not callable)."""
        for pipe in self._pipes:
            pipe.send(("call", (name, args, kwargs)))
        return tuple(value for worker_values in self._gather() for value in worker_values)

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
        self._gather()

    def close_extras(self, **kwargs: Any) -> None:
        """Ask every worker to close its envs, then make sure no worker process is left."""
        for pipe in self._pipes:
            with contextlib.suppress(BrokenPipeError, OSError):  # that worker is gone already
                pipe.send(("close", None))
        for process, pipe in zip(self._processes, self._pipes):
            process.join(CLOSE_TIMEOUT_S)
            if process.is_alive():
                process.terminate()
                process.join()
            pipe.close()

    def __del__(self) -> None:
        if not getattr(self, "closed", True) and getattr(self, "_processes", None):
            self.close()

    def __repr__(self) -> str:
        return f"TorcsVectorEnv(num_envs={self.num_envs}, workers={len(self._processes)}, {self.env_kwargs})"

    # -- helpers -------------------------------------------------------------------------------
    def _gather(self) -> list[Any]:
        """Every worker's answer to the command just sent; a worker's error is raised here."""
        answers: list[Any] = [None] * len(self._pipes)
        errors: list[tuple[int, str]] = []
        waiting = dict(zip(self._pipes, range(len(self._pipes))))
        while waiting:  # in the order they answer: the first answer is unpickled while others still step
            for pipe in multiprocessing.connection.wait(list(waiting)):
                index = waiting.pop(pipe)
                try:
                    ok, payload = pipe.recv()
                except EOFError:
                    ok, payload = False, "the worker process died (killed, or out of memory)"
                if not ok:
                    envs = self._slices[index]
                    errors.append((index, f"worker {index} (envs {envs.start}..{envs.stop - 1}): {payload}"))
                answers[index] = payload
        if errors:
            self.close()
            raise RuntimeError("TorcsVectorEnv: " + "\n".join(error for _, error in sorted(errors)))
        return answers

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
        _same_keys([info[key] for info in infos]) for key, value in first.items() if isinstance(value, dict))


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


def _worker(pipe: Connection, mine: slice, num_envs: int, env_kwargs: dict[str, Any], shared: Any) -> None:
    """Hold the envs `mine` of all `num_envs`; answer each command with (ok, payload) until "close"."""
    envs: list[TorcsEnv] = []
    first, count = mine.start, mine.stop - mine.start
    try:
        envs = [TorcsEnv(**env_kwargs) for _ in range(count)]
        views = read_from_shared_memory(envs[0].observation_space, shared, n=num_envs)  # numpy views, all envs
        pending_reset = [False] * count  # next-step autoreset: this env ended at the previous step

        def publish(k: int, observation: dict[str, np.ndarray]) -> None:
            for key, value in observation.items():
                views[key][first + k] = value

        pipe.send((True, None))
        while True:
            command, data = pipe.recv()
            if command == "step":
                rewards, terminations, truncations, infos = [], [], [], []
                for k, (env, action) in enumerate(zip(envs, data)):
                    if pending_reset[k]:
                        observation, info = env.reset()
                        reward, terminated, truncated = 0.0, False, False
                    else:
                        observation, reward, terminated, truncated, info = env.step(action)
                    pending_reset[k] = terminated or truncated
                    publish(k, observation)
                    rewards.append(reward)
                    terminations.append(terminated)
                    truncations.append(truncated)
                    infos.append(info)
                pipe.send((True, (rewards, terminations, truncations, infos)))
            elif command == "reset":
                infos = []
                for k, (env, request) in enumerate(zip(envs, data)):
                    if request is None:  # not in the reset mask
                        infos.append(None)
                        continue
                    seed, options = request
                    observation, info = env.reset(seed=seed, options=options)
                    pending_reset[k] = False
                    publish(k, observation)
                    infos.append(info)
                pipe.send((True, infos))
            elif command == "call":
                name, args, kwargs = data
                values = []
                for env in envs:
                    attribute = getattr(env, name)
                    values.append(attribute(*args, **kwargs) if callable(attribute) else attribute)
                pipe.send((True, values))
            elif command == "set_attr":
                name, values = data
                for env, value in zip(envs, values):
                    setattr(env, name, value)
                pipe.send((True, None))
            elif command == "close":
                break
            else:
                raise ValueError(f"unknown command {command!r}")
    except KeyboardInterrupt:
        pass  # the main process is being interrupted too; it closes us
    except Exception:
        with contextlib.suppress(BrokenPipeError, OSError):
            pipe.send((False, traceback.format_exc()))
    finally:
        for env in envs:
            env.close()
        pipe.close()
