"""Metric rows as JSON lines and CSV (one row per iteration) and one line per rollout episode, appended so
that a resumed run continues."""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class MetricsLog:
    def __init__(self, output_dir: Path) -> None:
        self.jsonl = output_dir / "metrics.jsonl"
        self.csv = output_dir / "metrics.csv"
        output_dir.mkdir(parents=True, exist_ok=True)

    def write(self, row: dict) -> None:
        row = {key: _plain(value) for key, value in row.items()}
        with self.jsonl.open("a") as f:
            f.write(json.dumps(row) + "\n")
        new = not self.csv.exists()
        with self.csv.open("a", newline="") as f:
            # The first row fixes the columns; later keys go to the JSON lines only.
            columns = list(row) if new else next(csv.reader(self.csv.open()))
            writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
            if new:
                writer.writeheader()
            writer.writerow(row)

    def rows(self) -> list[dict]:
        if not self.jsonl.exists():
            return []
        return [json.loads(line) for line in self.jsonl.read_text().splitlines() if line.strip()]


class PhaseTimes:
    """Wall seconds each phase of an iteration took (rollouts, critic, posterior, ...), for the metrics
    row: where a training run's time goes (docs/training.md, "Where an iteration's time goes")."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, phase: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[phase] = self.seconds.get(phase, 0.0) + time.perf_counter() - start

    def row(self) -> dict[str, float]:
        """`seconds_<phase>` columns, and the iteration's phases cleared for the next one."""
        row = {f"seconds_{phase}": value for phase, value in self.seconds.items()}
        self.seconds = {}
        return row


def log_episodes(output_dir: Path, iteration: int, paths) -> None:
    """One JSON line per rollout episode: its seed, code and the behaviour the judge says it showed."""
    with (output_dir / "episodes.jsonl").open("a") as f:
        for p in paths:
            f.write(
                json.dumps(
                    {
                        "iteration": iteration,
                        "seed": p.seed,
                        "code": p.code,
                        "behaviour": p.behaviour,
                        "dist_raced": p.dist_raced,
                        "frames": len(p),
                        "failures": p.failures,
                    }
                )
                + "\n"
            )


def _plain(value):
    """numpy/torch scalars -> float; NaN -> None (valid JSON)."""
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
