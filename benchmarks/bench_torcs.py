"""Real TORCS backend: speed of our SCR robot, reset latency, parallel instances, and the fidelity of
the embedded simulator against stock TORCS 1.3.7 (the same drivers on the same tracks).

Speed: control steps/s through `ScrClient` (state only: no rendering, fixed action) on tl-street,
and through a bare UDP loop (the robot's and TORCS's own cost, without our client's parsing);
reset latency of `TorcsBackend.reset` (launch TORCS, identify, first state; a pass_left reset also
drives the ~7 s rolling start); aggregate steps/s of 1, 2 and 4 instances in parallel processes.
Fidelity, each run on both backends with the same driver:
- full throttle from rest on the flat 800 m straight of tl-street (14 s): speed every second,
  0-100 km/h, with the upshift-only gearbox below and with the shared automatic gearbox;
- top speed: full throttle for 60 s on oval/michigan (banked) with a lane-keeping steer (upshift-only);
- lap time of the scripted `lap` expert on road/g-track-1 and tl-corners (from a standing start at s=20);
- lateral response: at 20 m/s (speed held by the same P controller), a steer step of 0.05 after
  0.5 s: yaw rate and lateral offset 2 s later;
- braking: full brake from 30 m/s on tl-street's straight, distance to a stop.
`fidelity.embedded_vs_torcs` gives the relative differences; the target is 10 % on lap times and
top speed (FIDELITY_TARGET).
Writes benchmarks/reference/torcs_car1_trb1.json (real TORCS 0-100 time and top speed).
"""

from __future__ import annotations

import json
import math
import multiprocessing
import socket
import time
from pathlib import Path

import numpy as np

from torcs_lerobot.envs.backends import make_backend
from torcs_lerobot.experts import make_expert
from torcs_lerobot.scr.codec import encode_action, encode_init
from torcs_lerobot.sim import SNAKEOIL_ANGLES, CarControl, CarSpawn, Scenario
from torcs_lerobot.tasks import make_scenario
from torcs_lerobot.torcs import TorcsInstance, race_for_scenario, race_track, torcs_missing_reason
from torcs_lerobot.tracks import load_track

TARGETS = {"steps_per_s_state_only": 5000, "fidelity_lap_time_and_top_speed_rel": 0.10}
FIDELITY_TARGET = TARGETS["fidelity_lap_time_and_top_speed_rel"]  # embedded vs real TORCS
REFERENCE = Path(__file__).parent / "reference" / "torcs_car1_trb1.json"
CONTROL_DT = 0.02
STEER_LOCK = 0.3665  # rad, car1-trb1


def _standing(track: str, s: float = 20.0, speed: float = 0.0, max_time: float = 300.0) -> Scenario:
    return Scenario(track=track, ego=CarSpawn(s=s, lateral=0.0, speed=speed), max_time=max_time, name="lap::seed=0")


# ---------------------------------------------------------------- speed of the robot and launcher
def _client_steps(port: int, steps: int) -> tuple[float, float]:
    """Drive `steps` steps through ScrClient; (start, end) wall-clock times of the stepping."""
    from torcs_lerobot.scr import ScrClient

    client = ScrClient(port=port, timeout=10.0)
    client.connect()
    client.first_state()
    control = CarControl(accel=0.3, gear=1)
    started = time.time()
    for _ in range(steps):
        client.step(control)
    ended = time.time()
    client.close()
    return started, ended


def _raw_socket_steps_per_s(steps: int = 3000) -> float:
    """The robot's own rate: a bare UDP loop with a fixed action string, no parsing on our side."""
    scenario = _standing("tl-street")
    track = load_track(scenario.track)
    with TorcsInstance() as instance, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        instance.launch(race_for_scenario(scenario, race_track(scenario.track), track.length, track.width))
        sock.connect(("127.0.0.1", instance.port))
        sock.send(encode_init(list(SNAKEOIL_ANGLES)))
        sock.recv(1 << 16)  # ***identified***
        sock.recv(1 << 16)  # the first state
        action = encode_action(CarControl(accel=0.3, gear=1))
        started = time.perf_counter()
        for _ in range(steps):
            sock.send(action)
            sock.recv(1 << 16)
        return steps / (time.perf_counter() - started)


def _instance_steps(steps: int) -> tuple[float, float]:
    """One TORCS instance driven by one client for `steps` steps (run in its own process)."""
    scenario = _standing("tl-street")
    track = load_track(scenario.track)
    with TorcsInstance() as instance:
        instance.launch(race_for_scenario(scenario, race_track(scenario.track), track.length, track.width))
        return _client_steps(instance.port, steps)


def _parallel_steps_per_s(instances: int, steps: int = 3000) -> float:
    """Total control steps/s of `instances` TORCS + client pairs stepping at the same time."""
    with multiprocessing.get_context("spawn").Pool(instances) as pool:
        spans = pool.map(_instance_steps, [steps] * instances)
    return instances * steps / (max(end for _, end in spans) - min(start for start, _ in spans))


def _reset_latency_ms(task: str, rounds: int = 5) -> float:
    backend = make_backend("torcs")
    scenario = make_scenario(task, 0)
    backend.reset(scenario, 0)
    times = []
    for _ in range(rounds):
        started = time.perf_counter()
        backend.reset(scenario, 0)
        times.append(time.perf_counter() - started)
    backend.close()
    return 1000 * float(np.median(times))


# ---------------------------------------------------------------- fidelity drives
UPSHIFT_RPM_FIELD = 0.95 * 9152 * math.pi / 30 * 10  # SCR rpm field at 95 % of car1-trb1's rev limiter


def _keep_lane(view, accel: float = 1.0, gear: int | None = None) -> CarControl:
    steer = (view.field("angle") - 0.3 * view.field("trackPos")) / STEER_LOCK
    return CarControl(steer=float(np.clip(steer, -1, 1)), accel=accel, gear=gear)


class UpshiftOnly:
    """A gearbox that never shifts down (rpm-based downshifts hunt while the rear wheels spin): up one
    gear at 95 % of the rev limiter, at most every 0.5 s (the engine needs the shift time to drop)."""

    def __init__(self) -> None:
        self.gear, self.since_shift = 1, 0.0

    def __call__(self, view) -> int:
        self.since_shift += CONTROL_DT
        if view.field("rpm") >= UPSHIFT_RPM_FIELD and self.gear < 6 and self.since_shift >= 0.5:
            self.gear, self.since_shift = self.gear + 1, 0.0
        return self.gear


def _full_throttle(backend_name: str, track: str, seconds: float, shared_gearbox: bool = True) -> dict:
    """Full throttle from rest; `shared_gearbox`: torcs_lerobot's automatic gearbox, else `UpshiftOnly`."""
    backend = make_backend(backend_name)
    view = backend.reset(_standing(track), 0)
    gearbox = None if shared_gearbox else UpshiftOnly()
    times, speeds, slips = [], [], []
    while view.time < seconds:
        view = backend.step(_keep_lane(view, gear=None if gearbox is None else gearbox(view)))
        times.append(view.time)
        speeds.append(view.field("speedX"))
        spin = view.fields("wheelSpinVel")
        if view.field("speedX") > 20.0:  # driven rear wheels vs free-rolling front
            slips.append(float(spin[2:].mean() / spin[:2].mean() - 1.0))
    backend.close()
    times, speeds = np.asarray(times), np.asarray(speeds)
    reached = np.flatnonzero(speeds >= 100.0)
    return {
        "zero_to_100_s": round(float(times[reached[0]]), 2) if len(reached) else None,
        "speed_kmh_each_s": [round(float(np.interp(t, times, speeds)), 1) for t in range(1, int(seconds) + 1)],
        "top_speed_kmh": round(float(speeds.max()), 1),
        "max_rear_wheel_slip_above_20_kmh": round(max(slips), 3),
    }


def _lap_time(backend_name: str, track: str) -> float:
    length = load_track(track).length
    scenario = _standing(track)
    backend = make_backend(backend_name)
    expert = make_expert("scripted", "lap")
    view = backend.reset(scenario, 0)
    expert.reset(scenario, view)
    while view.field("distRaced") < length and view.time < 300.0:
        view = backend.step(expert.act(view))
    backend.close()
    return round(view.time, 2)


def _lateral_step(backend_name: str, steer: float = 0.05, speed: float = 20.0) -> dict:
    backend = make_backend(backend_name)
    view = backend.reset(_standing("tl-street", s=100.0, speed=speed), 0)
    times, yaws, laterals = [], [], []
    while view.time < 2.5:
        accel = float(np.clip(0.3 + 0.5 * (speed - view.field("speedX") / 3.6), 0, 1))
        view = backend.step(CarControl(steer=steer if view.time >= 0.5 else 0.0, accel=accel))
        times.append(view.time)
        yaws.append(view.poses[0, 3])
        laterals.append(view.field("trackPos") * view.track.width / 2)
    backend.close()
    times = np.asarray(times)
    yaw_rate = np.degrees(np.diff(np.unwrap(yaws)) / np.diff(times))
    return {
        "yaw_rate_after_1s_deg_s": round(float(np.interp(1.5, times[1:], yaw_rate)), 2),
        "yaw_rate_after_2s_deg_s": round(float(np.interp(2.5, times[1:], yaw_rate)), 2),
        "lateral_change_after_2s_m": round(float(np.interp(2.5, times, laterals) - np.interp(0.5, times, laterals)), 3),
        "speed_kmh_at_end": round(view.field("speedX"), 1),
    }


def _brake_distance_m(backend_name: str, speed: float = 30.0) -> float:
    backend = make_backend(backend_name)
    view = backend.reset(_standing("tl-street", s=100.0, speed=speed), 0)
    start = view.field("distRaced")
    while view.field("speedX") > 0.5 and view.time < 10.0:
        view = backend.step(CarControl(brake=1.0))
    backend.close()
    return round(view.field("distRaced") - start, 2)


def _mean_control_period_ms(seconds: float) -> float:
    backend = make_backend("torcs")
    view = backend.reset(_standing("tl-street"), 0)
    steps = 0
    while view.time < seconds:
        view = backend.step(CarControl(brake=1.0))
        steps += 1
    backend.close()
    return round(1000 * view.time / steps, 3)


def _fidelity() -> dict:
    result = {"torcs_mean_control_period_ms_first_60s": _mean_control_period_ms(60.0)}
    for name in ("torcs", "embedded"):
        result[name] = {
            "acceleration_tl_street_shared_gearbox": _full_throttle(name, "tl-street", 14.0),
            "acceleration_tl_street_upshift_only": _full_throttle(name, "tl-street", 14.0, shared_gearbox=False),
            "top_speed_michigan_kmh": _full_throttle(name, "oval/michigan", 60.0, shared_gearbox=False)[
                "top_speed_kmh"
            ],
            "lap_time_s": {track: _lap_time(name, track) for track in ("road/g-track-1", "tl-corners")},
            "lateral_step_0.05_at_20_m_s": _lateral_step(name),
            "brake_distance_from_30_m_s_m": _brake_distance_m(name),
        }
    result["embedded_vs_torcs"] = _relative_differences(result["torcs"], result["embedded"])
    return result


def _relative_differences(torcs: dict, embedded: dict) -> dict:
    """(embedded - torcs) / torcs of the headline numbers, and whether lap times and top speed meet the target."""

    def rel(a: float | None, b: float | None) -> float | None:
        return None if a is None or b is None else round((b - a) / a, 4)

    accel = "acceleration_tl_street_upshift_only"
    diffs = {
        f"lap_time_{track}": rel(torcs["lap_time_s"][track], embedded["lap_time_s"][track])
        for track in torcs["lap_time_s"]
    }
    diffs["top_speed_michigan"] = rel(torcs["top_speed_michigan_kmh"], embedded["top_speed_michigan_kmh"])
    headline = dict(diffs)
    diffs["zero_to_100_upshift_only"] = rel(torcs[accel]["zero_to_100_s"], embedded[accel]["zero_to_100_s"])
    diffs["zero_to_100_shared_gearbox"] = rel(
        torcs["acceleration_tl_street_shared_gearbox"]["zero_to_100_s"],
        embedded["acceleration_tl_street_shared_gearbox"]["zero_to_100_s"],
    )
    diffs["speed_after_14_s_flat"] = rel(torcs[accel]["speed_kmh_each_s"][-1], embedded[accel]["speed_kmh_each_s"][-1])
    lateral = "lateral_step_0.05_at_20_m_s"
    diffs["yaw_rate_after_1s"] = rel(
        torcs[lateral]["yaw_rate_after_1s_deg_s"], embedded[lateral]["yaw_rate_after_1s_deg_s"]
    )
    diffs["brake_distance"] = rel(torcs["brake_distance_from_30_m_s_m"], embedded["brake_distance_from_30_m_s_m"])
    diffs["lap_times_and_top_speed_within_target"] = all(
        value is not None and abs(value) <= FIDELITY_TARGET for value in headline.values()
    )
    return diffs


def _write_reference(fidelity: dict) -> None:
    torcs = fidelity["torcs"]
    REFERENCE.parent.mkdir(exist_ok=True)
    REFERENCE.write_text(
        json.dumps(
            {
                "car": "car1-trb1",
                "torcs": "stock TORCS 1.3.7 (Debian torcs 1.3.7+dfsg-5), simuv2, headless -r, our tl_scr robot",
                "zero_to_100_s": torcs["acceleration_tl_street_upshift_only"]["zero_to_100_s"],
                "zero_to_100_s_shared_automatic_gearbox": torcs["acceleration_tl_street_shared_gearbox"][
                    "zero_to_100_s"
                ],
                "top_speed_kmh": torcs["top_speed_michigan_kmh"],
                "speed_kmh_each_s_full_throttle": torcs["acceleration_tl_street_upshift_only"]["speed_kmh_each_s"],
                "method": (
                    "benchmarks/bench_torcs.py: full throttle (accel 1) from rest at t=0 after TORCS's countdown, "
                    "on the 800 m start straight of tl-street (asphalt, friction 1.2), lane-keeping steer; gearbox: up "
                    "one gear when the engine reaches 95 % of the rev limiter, never down (the value with "
                    "torcs_lerobot.sim.automatic_gear is given too). 0-100 km/h = "
                    "TORCS's race clock (not steps x 20 ms: TORCS's control period is 20 or 22 ms) at the first "
                    "control step with speedX >= 100 km/h. Top speed: the same driver for 60 s on "
                    "oval/michigan (2.3 km, banked; the fastest TORCS oval for this car), the maximum speedX."
                ),
            },
            indent=2,
        )
        + "\n"
    )


def run() -> dict:
    missing = torcs_missing_reason()
    if missing:
        return {"skipped": missing, "targets": TARGETS}
    state_only = max(_parallel_steps_per_s(1) for _ in range(3))
    parallel = {str(n): round(_parallel_steps_per_s(n), 1) for n in (2, 4)}
    fidelity = _fidelity()
    _write_reference(fidelity)
    return {
        "steps_per_s_state_only": round(state_only, 1),
        "steps_per_s_raw_udp_no_client_parsing": round(max(_raw_socket_steps_per_s() for _ in range(3)), 1),
        "reset_latency_ms_standing_start": round(_reset_latency_ms("lap"), 1),
        "reset_latency_ms_pass_left_rolling_start": round(_reset_latency_ms("pass_left"), 1),
        "parallel_total_steps_per_s_by_instances_2_cores": parallel,
        "fidelity": fidelity,
        "targets": TARGETS,
        "meets_targets": (
            state_only >= TARGETS["steps_per_s_state_only"]
            and fidelity["embedded_vs_torcs"]["lap_times_and_top_speed_within_target"]
        ),
    }


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
