"""Embedded simulator: control steps/s (state only, one process) and straight-line physics vs TORCS.

One step = one 20 ms control step: 10 physics steps of 2 ms for every car, collisions, and reading
the ego's SCR sensors (19 rangefinders; computed on first read). Measured alone and with 3 scripted
opponents, best of 8 rounds.
Physics: full throttle from rest on asphalt (friction 1.2) with the automatic gearbox, 0-100 km/h
time and the top speed after 90 s. Reference values: the top speed simuv2's own equations give for
car1-trb1 (engine curve, 6th gear, body + wing drag, rolling resistance; simuv2 applies no drivetrain
efficiency to the drive torque), computed here independently of our kernels, and what real TORCS
measured (benchmarks/reference/torcs_car1_trb1.json, written by benchmarks/bench_torcs.py; its top
speed is on the banked oval michigan, where the corners, not the engine, set it).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from torcs_lerobot.sim import CarControl, CarParams, CarSpawn, OpponentPlan, Scenario, Simulator
from torcs_lerobot.sim.sanity import straight_line_run
from torcs_lerobot.tracks import load_track

TARGETS = {"steps_per_s_ego_only": 6667, "step_us_max": 150.0}  # env: >= 5,000 env steps/s incl. overhead
TORCS_REFERENCE = Path(__file__).parent / "reference" / "torcs_car1_trb1.json"


def _torcs_measured() -> dict[str, float | None]:
    """Real TORCS's straight-line numbers as bench_torcs.py last measured them (None if never run)."""
    keys = ("zero_to_100_s", "zero_to_100_s_shared_automatic_gearbox", "top_speed_kmh")
    if not TORCS_REFERENCE.is_file():
        return dict.fromkeys(keys)
    reference = json.loads(TORCS_REFERENCE.read_text())
    return {key: reference.get(key) for key in keys}


def _steps_per_s(n_opponents: int, steps: int = 500, rounds: int = 8) -> float:
    """Best rate over rounds of `steps` steps from a reset: the ego stays on the 800 m straight,
    where the rangefinders reach furthest (the most expensive sensor case)."""
    sim = Simulator(load_track("tl-street"))
    opponents = [
        OpponentPlan(spawn=CarSpawn(60.0 + 40.0 * i, 3.0 * (-1) ** i, 20.0), target_speed=25.0, lateral=3.0 * (-1) ** i)
        for i in range(n_opponents)
    ]
    scenario = Scenario(track="tl-street", ego=CarSpawn(10.0, 0.0, 20.0), opponents=opponents)
    control = CarControl(accel=0.2)
    sim.reset(scenario)
    sim.step(control)  # compile / load the numba caches
    best = 0.0
    for _ in range(rounds):
        sim.reset(scenario)
        started = time.perf_counter()
        for _ in range(steps):
            sim.step(control)
            sim.sensor_values()  # computed on first read: a step is counted with its sensors
        best = max(best, steps / (time.perf_counter() - started))
    return best


def simuv2_top_speed_kmh(params: CarParams | None = None, friction_rolling: float = 0.001) -> float:
    """Speed where 6th-gear wheel force equals drag + rolling resistance, with simuv2's formulas."""
    params = params or CarParams()
    p = params.to_record()[0]
    radius = p["wheel_radius"][2]
    ratio = params.gear_ratios[-1] * params.final_drive
    mass = params.mass + params.fuel_tank

    def net_force(v: float) -> float:
        rads = v / radius * ratio
        torque = 0.0 if rads >= p["revs_limiter"] else np.interp(rads, p["rpm_points"], p["torque_points"])
        downforce = (p["front_downforce"] + p["rear_downforce"]) * v * v
        return torque * ratio / radius - p["drag"] * v * v - friction_rolling * (mass * 9.81 + downforce)

    low, high = 30.0, p["revs_limiter"] / ratio * radius - 1e-6  # net force > 0 at low, < 0 at high
    for _ in range(60):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if net_force(middle) > 0.0 else (low, middle)
    return 0.5 * (low + high) * 3.6


def run() -> dict:
    ego_only = _steps_per_s(0)
    with_traffic = _steps_per_s(3)
    zero_to_100, top_speed = straight_line_run(90.0)
    return {
        "steps_per_s_ego_only": round(ego_only),
        "steps_per_s_3_opponents": round(with_traffic),
        "step_us_ego_only": round(1e6 / ego_only, 1),
        "step_us_3_opponents": round(1e6 / with_traffic, 1),
        "zero_to_100_s": round(float(zero_to_100), 2),
        "top_speed_kmh": round(float(top_speed), 1),
        "reference_top_speed_kmh_simuv2_equations": round(float(simuv2_top_speed_kmh()), 1),
        "reference_torcs_measured": _torcs_measured(),
        "targets": TARGETS,
        "load_average_1min_at_end": round(os.getloadavg()[0], 2),  # the machine may be shared
        "how": "tl-street straight, 500-step rounds from reset (best of 8), CarControl(accel=0.2); "
        "physics: one car on flat asphalt mu 1.2, full throttle, automatic gearbox",
    }


if __name__ == "__main__":
    print(run())
