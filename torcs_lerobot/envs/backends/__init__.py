"""Backends the env can drive: `embedded` (default), `scr` (any SCR server) and `torcs` (stock TORCS)."""

from __future__ import annotations

from typing import Any

from torcs_lerobot.envs.backends.base import Backend

BACKENDS = ("embedded", "scr", "torcs")


def make_backend(name: str, **kwargs: Any) -> Backend:
    """Build a backend by name; imports are lazy so the embedded one needs no network code."""
    if name == "embedded":
        from torcs_lerobot.envs.backends.embedded import EmbeddedBackend

        return EmbeddedBackend(**kwargs)
    if name == "scr":
        from torcs_lerobot.envs.backends.scr import ScrBackend

        return ScrBackend(**kwargs)
    if name == "torcs":
        from torcs_lerobot.envs.backends.torcs import TorcsBackend

        return TorcsBackend(**kwargs)
    raise ValueError(f"unknown backend {name!r}: choose one of {', '.join(BACKENDS)}")


__all__ = ["BACKENDS", "Backend", "make_backend"]
