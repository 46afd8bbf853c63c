"""Can the SCR opponent sectors tell a car ahead in the ego's lane from one in the other lane?

    python -m benchmarks.traffic_sectors [--first-seed 9000] [--episodes 6] [--output FILE]

Drives the scripted traffic expert on training seeds and, for every car 20-80 m ahead, notes the SCR
opponent sector that shows it (36 sectors of 10 degrees, the ego's own SCR readings) and whether it is
in the ego's lane. The expert changes lanes when a slower car is within
`TRAFFIC_LOOKAHEAD` m ahead in its lane; where the two lanes' cars share sectors 17 and 18 (straight
ahead), that decision cannot be read from the sectors, only from the camera. Prints, per range, how
often the best rule on the sector alone names the car's lane, and writes the counts as JSON.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

from torcs_lerobot.episodes.traffic import TrafficTracker
from torcs_lerobot.experts import drive_episode, frame_env, make_expert
from torcs_lerobot.experts.scripted import TRAFFIC_LOOKAHEAD
from torcs_lerobot.tasks import LANE_OFFSET, TRAIN_SEEDS, make_scenario

RANGES = ((20, 35), (35, 50), (50, 65), (65, 80))  # m ahead, centre to centre along the track


def sector_of(sectors: np.ndarray, distance: float) -> int | None:
    """The opponent sector whose reading is this car's centre-to-centre distance (what the ego's SCR
    sensors show of it), or None where a nearer car in the same sector hides it."""
    match = np.flatnonzero(np.abs(sectors - distance) < 1e-3)
    return int(match[0]) if len(match) else None


def count_sectors(seeds, max_frames: int = 500) -> dict:
    """{range: {"same": Counter(sector), "other": Counter(sector)}} over the expert's frames on `seeds`."""
    env = frame_env("traffic", episode_steps=max_frames)
    counts = {r: {"same": Counter(), "other": Counter()} for r in RANGES}
    for seed in seeds:
        expert, scenario = make_expert("scripted", "traffic"), make_scenario("traffic", seed)
        rollout = drive_episode(expert, env, scenario, max_frames, seed)
        tracker = TrafficTracker(rollout.views[0].track)
        for view, traffic in zip(rollout.views, tracker.update_many(rollout.views)):
            sectors = view.fields("opponents")
            for car in range(1, len(view.poses)):
                lane = "same" if abs(traffic.lateral[car] - traffic.lateral[0]) < LANE_OFFSET - 0.5 else "other"
                sector = sector_of(sectors, float(np.hypot(*(view.poses[car, :2] - view.poses[0, :2]))))
                for low, high in RANGES:
                    if low <= traffic.gap(car) < high and sector is not None:
                        counts[(low, high)][lane][sector] += 1
    env.close()
    return counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--first-seed", type=int, default=9000)
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--output", type=Path, default=None, help="JSON file for the counts")
    args = parser.parse_args()
    seeds = range(args.first_seed, args.first_seed + args.episodes)
    if seeds.start not in TRAIN_SEEDS or seeds[-1] not in TRAIN_SEEDS:
        parser.error(f"seeds {seeds.start}..{seeds[-1]} leave TRAIN_SEEDS {TRAIN_SEEDS}: lower --first-seed")
    counts = count_sectors(seeds)
    rows = []
    for (low, high), lanes in counts.items():
        same, other = lanes["same"], lanes["other"]
        total = sum(same.values()) + sum(other.values())
        # the best any rule on the sector alone can do: each sector read as the lane most of its cars are in
        by_sector = sum(max(same[sector], other[sector]) for sector in {*same, *other}) / max(total, 1)
        by_majority = max(sum(same.values()), sum(other.values())) / max(total, 1)
        rows.append({"ahead_m": [low, high], "same_lane_sectors": dict(sorted(same.items())),
                     "other_lane_sectors": dict(sorted(other.items())),
                     "lane_from_sector_accuracy": round(by_sector, 3),
                     "lane_from_majority_accuracy": round(by_majority, 3)})  # fmt: skip
        print(f"{low}-{high} m ahead: the sector tells the car's lane in {by_sector:.0%} of {total} readings "
              f"(always the commoner lane: {by_majority:.0%}); ego's lane {dict(sorted(same.items()))}, "
              f"other lane {dict(sorted(other.items()))}")  # fmt: skip
    if args.output:
        report = {"seeds": [seeds.start, seeds[-1]], "traffic_lookahead_m": TRAFFIC_LOOKAHEAD, "ranges": rows}
        args.output.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
