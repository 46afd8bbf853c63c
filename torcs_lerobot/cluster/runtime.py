"""Ray as an optional extra: a one-line install hint without it, and one way to join or start a cluster."""

from __future__ import annotations

import importlib.util
import logging
import os

log = logging.getLogger(__name__)
INSTALL_HINT = "pip install 'torcs-lerobot[ray]' (or: pip install ray)"


def check_ray_installed(option: str) -> None:
    """A ValueError naming `option` and the install command when Ray is missing (before any long work)."""
    if importlib.util.find_spec("ray") is None:
        raise ValueError(f"{option}=ray needs Ray, which is not installed: {INSTALL_HINT}")


def import_ray():
    check_ray_installed("--vectorization")
    import ray

    return ray


def connect(address: str | None, num_cpus: int | None = None):
    """Join the cluster at `address` (HOST:PORT of its head), or start a local Ray instance inside this
    process when None (stopped again by `disconnect`). Returns the ray module."""
    ray = import_ray()
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no phoning home from a training run
    # Ray lowers its workers to nice 15 by default; rollout actors are the work, not background jobs
    # (a cluster started with `ray start` takes the setting from the environment of its nodes).
    os.environ.setdefault("RAY_worker_niceness", "0")
    if ray.is_initialized():
        return ray
    if address:
        log.info("joining the Ray cluster at %s", address)
        ray.init(address=address, log_to_driver=True)
    else:
        log.info("starting a local Ray instance (%s CPUs)", num_cpus or os.cpu_count())
        ray.init(num_cpus=num_cpus or os.cpu_count(), include_dashboard=False, log_to_driver=True)
    return ray


def disconnect() -> None:
    """Leave the cluster; a local instance started by `connect` stops with its processes."""
    ray = import_ray()
    if ray.is_initialized():
        ray.shutdown()
