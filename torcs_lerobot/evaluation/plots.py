"""PNG plots of training and evaluation: the curves InfoGAIL shows and top-down trajectories by code."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from torcs_lerobot.render import plot_trajectories


def _curve(rows: list[dict], keys: dict[str, str], ylabel: str, title: str, path: Path) -> Path | None:
    """One line per metric key (label -> key) against the iteration; None when no row has any key."""
    series = {label: [(r["iteration"], r[key]) for r in rows if r.get(key) is not None] for label, key in keys.items()}
    series = {label: points for label, points in series.items() if points}
    if not series:
        return None
    figure = Figure(figsize=(6, 4), dpi=110)
    axes = figure.subplots()
    for label, points in series.items():
        x, y = np.array(points, dtype=float).T
        axes.plot(x, y, marker=".", label=label)
    axes.set_xlabel("iteration")
    axes.set_ylabel(ylabel)
    axes.set_title(title)
    axes.grid(alpha=0.3)
    axes.legend()
    figure.tight_layout()
    figure.savefig(path)
    return path


def plot_training_curves(rows: list[dict], out_dir: str | Path, name: str = "") -> list[Path]:
    """Success per code (the judge's, on training-seed rollouts, and the checkpoint selection's score where
    the run selected), discounted return, mean distance per code and posterior accuracy per iteration
    (metrics.jsonl rows)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    codes = sorted({int(key[len("dist_code") :]) for r in rows for key in r if key.startswith("dist_code")})
    prefix = f"{name} " if name else ""
    # mixed: its scenarios state sides no input shows; the rate on the sides the driver chose is the one to read
    own_sides = any(r.get("success_own_sides_rate") != r.get("success_rate") for r in rows)
    paths = [
        _curve(rows, {"all": "success_rate",
                      **({"all, on the sides the driver chose": "success_own_sides_rate"} if own_sides else {}),
                      **{f"code {c}": f"success_code{c}" for c in codes},
                      "checkpoint selection (held-back seeds, no noise)": "select_score"}, "success rate",
               f"{prefix}success per code (training rollouts)", out_dir / "success_per_iteration.png"),
        _curve(rows, {"mean over paths": "return_discounted"}, "discounted return (training reward)",
               f"{prefix}discounted return", out_dir / "return_per_iteration.png"),
        _curve(rows, {"all": "dist_mean", **{f"code {c}": f"dist_code{c}" for c in codes}}, "distance raced (m)",
               f"{prefix}mean distance per code", out_dir / "distance_per_iteration.png"),
        _curve(rows, {"Q on demonstrations": "posterior_acc_demos", "code -> behaviour": "code_behaviour_acc"},
               "accuracy", f"{prefix}posterior and code accuracy", out_dir / "accuracy_per_iteration.png"),
    ]  # fmt: skip
    return [p for p in paths if p is not None]


def plot_code_trajectories(track, trajectories: dict[str, np.ndarray], path: str | Path, title: str) -> Path:
    """Top-down view of rollouts (one per code) beside the experts', cropped to the manoeuvre."""
    return plot_trajectories(track, trajectories, path, title=title, focus_margin=15.0)
