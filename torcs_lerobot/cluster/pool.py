"""A pool of Ray actors that hands out chunks of work and survives lost actors and nodes.

Each actor runs one call at a time. A chunk whose actor died (its process, or its whole node), or ran
past `task_timeout_s`, goes back to the queue and to the next living actor; only the result of the
call that completed is kept, so no chunk is counted twice and none is lost. When no actor is left the
pool tries once to start new ones where the cluster has room, and otherwise raises: it never waits on
a cluster that cannot run the work. Ray's own actor restarts are off, since a restart waits, without
a deadline, for room on a node that may be gone.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from torcs_lerobot.cluster.runtime import import_ray

log = logging.getLogger(__name__)
POLL_S = 1.0  # how often a waiting map looks at its calls' deadlines


@dataclass
class PoolStats:
    retried_chunks: int = 0  # chunks handed to another actor after theirs was lost
    lost_workers: int = 0


class WorkerPool:
    """`size` actors of `actor_class` (each built with `args`), spread over the cluster's nodes."""

    def __init__(self, actor_class: type, size: int, args: Sequence = (), *, cpus_per_worker: float = 1.0,
                 start_timeout_s: float = 120.0, task_timeout_s: float = 900.0) -> None:  # fmt: skip
        if size < 1:
            raise ValueError(f"a Ray worker pool needs 1 or more workers, got {size}")
        self.ray = import_ray()
        self.remote_class = self.ray.remote(num_cpus=cpus_per_worker, max_restarts=0)(actor_class)
        self.size, self.args = size, tuple(args)
        self.start_timeout_s, self.task_timeout_s = start_timeout_s, task_timeout_s
        self.workers: list = []
        self.stats = PoolStats()
        self.replenish()
        if not self.workers:
            raise RuntimeError(
                f"no Ray rollout worker could start within {start_timeout_s:.0f} s: the cluster has no room for "
                f"{cpus_per_worker} CPU per worker (see `ray status`), or the workers fail on start-up (Ray's logs)"
            )

    def replenish(self, timeout_s: float | None = None) -> None:
        """Start actors until the pool holds `size` again; those not up within `timeout_s` (default:
        start_timeout_s) are dropped."""
        timeout_s = self.start_timeout_s if timeout_s is None else timeout_s
        missing = self.size - len(self.workers)
        if missing <= 0:
            return
        new = [self.remote_class.options(scheduling_strategy="SPREAD").remote(*self.args) for _ in range(missing)]
        ready = {w.__ray_ready__.remote(): w for w in new}
        done, late = self.ray.wait(list(ready), num_returns=len(ready), timeout=timeout_s)
        for ref in done:
            try:
                self.ray.get(ref)
            except self.ray.exceptions.RayError as error:
                log.warning("a Ray rollout worker failed to start: %s", error)
                continue
            self.workers.append(ready[ref])
        for ref in late:
            log.warning("a Ray rollout worker did not start within %.0f s (no room on the cluster?)", timeout_s)
            self.ray.kill(ready[ref])

    def map(self, method: str, chunks: Sequence, *shared) -> list:
        """`actor.method(chunk, *shared)` for every chunk, on whichever actors are free; results in
        chunk order. `shared` are passed to every call as they are (ObjectRefs: fetched once per node)."""
        ray = self.ray
        results: list = [None] * len(chunks)
        pending = deque(range(len(chunks)))
        idle = list(self.workers)
        running: dict = {}  # ObjectRef -> (chunk index, actor, deadline)
        while pending or running:
            while pending and idle:
                worker, index = idle.pop(), pending.popleft()
                ref = getattr(worker, method).remote(chunks[index], *shared)
                running[ref] = (index, worker, time.monotonic() + self.task_timeout_s)
            if not running:  # work left and no actor: start new ones once, else give up
                self.replenish()
                idle = list(self.workers)
                if not idle:
                    raise RuntimeError(f"every Ray rollout worker was lost with {len(pending)} chunk(s) of work left")
                continue
            done, _ = ray.wait(list(running), num_returns=1, timeout=POLL_S)
            for ref in done:
                index, worker, _ = running.pop(ref)
                try:
                    results[index] = ray.get(ref)
                    idle.append(worker)
                except (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError,
                        ray.exceptions.NodeDiedError, ray.exceptions.ObjectLostError) as error:  # fmt: skip
                    self._lose(worker, f"{type(error).__name__}")
                    pending.appendleft(index)
            now = time.monotonic()
            for ref, (index, worker, deadline) in list(running.items()):
                if now > deadline:
                    del running[ref]
                    self._lose(worker, f"no answer within {self.task_timeout_s:.0f} s")
                    pending.appendleft(index)
        return results

    def _lose(self, worker, why: str) -> None:
        if worker in self.workers:
            self.workers.remove(worker)
            self.stats.lost_workers += 1
            self.ray.kill(worker)
            log.warning("lost a Ray rollout worker (%s); %d left", why, len(self.workers))
        self.stats.retried_chunks += 1

    def call_all(self, method: str, *args) -> list:
        """`method(*args)` on every living actor at once (set-up, not work: no retries)."""
        return self.ray.get([getattr(w, method).remote(*args) for w in self.workers])

    def close(self, goodbye: str = "close", timeout_s: float = 60.0) -> None:
        """`actor.goodbye()` on every actor (each closes its envs: TORCS instances end with them), then
        the actors themselves."""
        calls = [getattr(worker, goodbye).remote() for worker in self.workers]
        self.ray.wait(calls, num_returns=len(calls), timeout=timeout_s)
        for worker in self.workers:
            self.ray.kill(worker)
        self.workers = []
