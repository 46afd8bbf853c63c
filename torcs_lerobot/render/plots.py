"""Whole-track trajectory plot for `make demo` and reports.

Drawn on a bare matplotlib Figure (Agg canvas), so it works headless and leaves pyplot's global
backend alone.
"""

from pathlib import Path

import numpy as np

from torcs_lerobot.render import palette
from torcs_lerobot.render.topdown import quads_between, track_outlines


def plot_trajectories(
    track, trajectories: dict[str, np.ndarray], path, title: str | None = None, focus_margin: float | None = None
) -> Path:
    """Draw the whole track (road, edges, dashed centreline) and each named (n, 2) world-xy
    trajectory to a PNG at `path`; returns the path. With `focus_margin` (m) the view is cropped to
    the trajectories plus that margin, so a 6 m lane change stays visible on a 2 km track."""
    # Imported here: matplotlib costs about half a second that every env start would pay otherwise.
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    for name, xy in trajectories.items():
        xy = np.asarray(xy)
        if xy.ndim != 2 or xy.shape[1] < 2:
            raise ValueError(f"trajectory {name!r} must be an (n, 2) array of world x, y; got shape {xy.shape}")
    lines = track_outlines(track)
    road = quads_between(lines["right_edge"], lines["left_edge"])
    figure = Figure(figsize=(8, 8), dpi=110)
    axes = figure.subplots()
    axes.set_facecolor(np.array(palette.terrain_colour(track)) / 255.0)
    axes.add_collection(
        PolyCollection(
            road, facecolors=np.array(palette.road_colour(track.surface_friction)) / 255.0, edgecolors="none"
        )
    )
    for name in ("left_edge", "right_edge"):
        closed = np.vstack([lines[name], lines[name][:1]])
        axes.plot(closed[:, 0], closed[:, 1], color="white", linewidth=0.8)
    axes.plot(lines["centre"][:, 0], lines["centre"][:, 1], color="white", linewidth=0.5, linestyle=(0, (4, 6)))
    for name, xy in trajectories.items():
        xy = np.asarray(xy, dtype=np.float64)
        axes.plot(xy[:, 0], xy[:, 1], linewidth=1.6, label=name)
        axes.plot(xy[:1, 0], xy[:1, 1], marker="o", color=axes.lines[-1].get_color(), markersize=4)
    axes.plot(track.x[:1], track.y[:1], marker="s", color="black", markersize=5, label="start line")
    axes.set_aspect("equal")
    axes.autoscale_view()
    if focus_margin is not None and trajectories:
        points = np.vstack([np.asarray(xy, dtype=np.float64)[:, :2] for xy in trajectories.values()])
        low, high = points.min(axis=0) - focus_margin, points.max(axis=0) + focus_margin
        axes.set_xlim(low[0], high[0])
        axes.set_ylim(low[1], high[1])
    axes.set_xlabel("x (m)")
    axes.set_ylabel("y (m)")
    axes.set_title(title or f"{track.name}: {len(trajectories)} trajectories")
    axes.legend(loc="best", fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, bbox_inches="tight")
    return path
