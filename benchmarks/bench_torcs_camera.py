"""TORCS's own camera (GUI mode under Xvfb, software OpenGL) beside our renderer, on real TORCS.

Measured in the same run, on pass_left (tl-street, the 7 s rolling start included in each reset):
- reset time of `torcs_lerobot/Torcs-v0` with camera="torcs" (launch TORCS's GUI, load the 3D
  track and cars, identify, run up, first frame) and with camera="ours" (headless TORCS);
- env steps/s (observations/s) at 10 Hz (5 control steps each, one frame drawn per observation)
  and at 50 Hz (a frame every control step), scripted pass_left expert, 110x200 pixels;
- the whole of a 10 x 60-frame recording at 10 Hz through the env (resets included, dataset
  writing not: `bench_record` measures that);
- how far ahead of the wall clock the simulation runs: stock TORCS's GUI paces the race to real
  time (1.0); our start-up library switches that off and draws only the frames asked for.
Targets are ratios: simulated seconds per wall second at 10 Hz >= REALTIME_TARGET.
"""

from __future__ import annotations

import json
import statistics
import time

import gymnasium as gym

from torcs_lerobot.experts import make_expert
from torcs_lerobot.torcs import torcs_missing_reason

TASK = "pass_left"
REALTIME_TARGET = 2.0  # simulated s per wall s with TORCS's camera at 10 Hz (stock GUI mode: 1.0)
TARGETS = {"camera_torcs_realtime_factor_10hz": REALTIME_TARGET}


def _env(camera: str, steps_per_obs: int):
    return gym.make(
        "torcs_lerobot/Torcs-v0", task=TASK, backend="torcs", camera=camera, control_steps_per_step=steps_per_obs
    )


def _episodes(camera: str, steps_per_obs: int, episodes: int, frames: int) -> dict:
    """Reset + `frames` expert-driven env steps, `episodes` times; wall clock of each part."""
    env = _env(camera, steps_per_obs)
    resets, stepping, simulated = [], 0.0, 0.0
    try:
        for seed in range(episodes):
            started = time.perf_counter()
            observation, info = env.reset(seed=seed)
            resets.append(time.perf_counter() - started)
            view = env.unwrapped.view
            scenario = env.unwrapped.scenario
            expert = make_expert("scripted", TASK)
            expert.reset(scenario, view)
            started = time.perf_counter()
            for _ in range(frames):
                control = expert.act(env.unwrapped.view)
                observation, _, terminated, truncated, _ = env.step([control.steer, control.accel, control.brake])
                if terminated or truncated:
                    break
            stepping += time.perf_counter() - started
            simulated += env.unwrapped.view.time - view.time
    finally:
        env.close()
    steps = episodes * frames
    return {
        "reset_s_median": round(statistics.median(resets), 3),
        "reset_s_first": round(resets[0], 3),
        "observations_per_s": round(steps / stepping, 1),
        "realtime_factor": round(simulated / stepping, 2),
        "total_s": round(sum(resets) + stepping, 1),
    }


def run() -> dict:
    missing = torcs_missing_reason(gui=True)
    if missing:
        return {"skipped": missing, "targets": TARGETS}
    result = {
        "camera_torcs_10hz": _episodes("torcs", 5, episodes=10, frames=60),
        "camera_ours_10hz": _episodes("ours", 5, episodes=10, frames=60),
        "camera_torcs_50hz": _episodes("torcs", 1, episodes=3, frames=150),
        "camera_ours_50hz": _episodes("ours", 1, episodes=3, frames=150),
    }
    torcs, ours = result["camera_torcs_10hz"], result["camera_ours_10hz"]
    result["ratios"] = {
        "reset_torcs_over_ours": round(torcs["reset_s_median"] / ours["reset_s_median"], 2),
        "observations_per_s_torcs_over_ours_10hz": round(torcs["observations_per_s"] / ours["observations_per_s"], 3),
        "observations_per_s_torcs_over_ours_50hz": round(
            result["camera_torcs_50hz"]["observations_per_s"] / result["camera_ours_50hz"]["observations_per_s"], 3
        ),
    }
    result["recording_10x60_frames_10hz_s"] = torcs["total_s"]
    result["targets"] = TARGETS
    result["meets_targets"] = torcs["realtime_factor"] >= REALTIME_TARGET
    return result


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
