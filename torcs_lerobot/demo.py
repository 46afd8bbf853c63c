"""`make demo`: drive one episode of every stated task with the scripted expert on the embedded simulator.

Writes, under --output: one mp4 of the camera view per task, a top-down plot of the trajectories per
track, and a json summary; prints where they are. Later issues grow this into record -> train -> evaluate.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from torcs_lerobot.episodes import judge_episode
from torcs_lerobot.experts import make_expert
from torcs_lerobot.experts.rollout import drive_episode, frame_env
from torcs_lerobot.render import CameraRenderer, plot_trajectories, write_mp4
from torcs_lerobot.tasks import STATED_TASKS, make_scenario, task_spec

FOCUS_MARGIN_M = 15.0  # around the manoeuvres in their trajectory plots
LONG_DRIVES = ("lap", "traffic")  # plotted on the whole track


def demo_episode(task: str, seed: int) -> dict:
    """One scripted episode at the task's own fps and length: camera frames, ego path and outcome."""
    spec = task_spec(task)
    scenario = make_scenario(task, seed)
    rollout = drive_episode(make_expert("scripted", task), frame_env(task), scenario, spec.frames, seed)
    track = rollout.views[0].track
    camera = CameraRenderer(track)
    outcome = judge_episode(task, scenario, rollout.views)
    return {
        "task": task,
        "track": spec.track,
        "fps": spec.fps,
        "frames": [camera.render(view.poses, view.dims, 0) for view in rollout.views],
        "path": np.array([view.poses[0, :2] for view in rollout.views]),
        "dist_raced": rollout.views[-1].field("distRaced"),
        "success": outcome.success,
        "reason": outcome.reason,
        "geometry": track,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=Path("outputs/demo"), help="where to write the results")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    args.output.mkdir(parents=True, exist_ok=True)

    started = time.perf_counter()
    episodes = [demo_episode(task, args.seed) for task in tqdm(STATED_TASKS, desc="demo episodes", unit="task")]
    written: list[Path] = []
    for episode in episodes:
        written.append(write_mp4(episode["frames"], args.output / f"camera_{episode['task']}.mp4", episode["fps"]))
    # Manoeuvres of one track share a plot cropped to them (pass left next to pass right); the long
    # drives (lap, traffic) get the whole track each.
    groups: dict[str, list[dict]] = {}
    for episode in episodes:
        groups.setdefault(episode["task"] if episode["task"] in LONG_DRIVES else episode["track"], []).append(episode)
    for name, group in groups.items():
        paths = {episode["task"]: episode["path"] for episode in group}
        margin = None if name in LONG_DRIVES else FOCUS_MARGIN_M
        written.append(
            plot_trajectories(
                group[0]["geometry"], paths, args.output / f"trajectories_{name}.png", focus_margin=margin
            )
        )
    summary = [
        {key: episode[key] for key in ("task", "track", "fps", "dist_raced", "success", "reason")}
        | {"frames": len(episode["frames"])}
        for episode in episodes
    ]
    summary_path = args.output / "summary.json"
    summary_path.write_text(json.dumps(summary, indent=2))
    written.append(summary_path)

    print(f"\nDemo finished in {time.perf_counter() - started:.1f} s on the embedded simulator.")
    for row in summary:
        verdict = "ok" if row["success"] else f"FAILED ({row['reason']})"
        where = f"{row['task']:<13} {row['track']:<11} {row['frames']:>4} frames"
        print(f"  {where}  {row['dist_raced']:7.1f} m  {verdict}")
    print("Results:")
    for path in written:
        print(f"  {path}")


if __name__ == "__main__":
    main()
