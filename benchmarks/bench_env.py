"""Embedded env throughput against the bare simulator, and many envs stepping together.

Overhead (one process): control steps/s of `gym.make('torcs_lerobot/Torcs-v0')` against the bare
simulator doing the same driving, state only and with the 110x200 camera, at 50 Hz (1 control step
per env step) and 10 Hz (5). The bare simulator: `Simulator.step` for each control step, reading
the SCR sensors once per env step (what any user needs), and with the camera `CameraRenderer.render`
once per env step. Both drive the same 500 control steps from the same reset (tl-street's straight,
fixed action) on the same simulator instance, in rounds that alternate which goes first; the best
round of each counts. Rates are per second of this process's CPU time (`time.process_time`), so
other load on a shared machine does not skew them.
Targets: env >= 0.8x the bare simulator in all four settings.

Vector: env steps/s of `make_vector_env(N)` (one share of envs per core: the caller's and a
worker's, shared memory, frames rendered by whichever process is free; and, for comparison, 2
workers with an idle caller, and 16 envs whose frames are rendered where they step) and of gymnasium's
`AsyncVectorEnv` against one env in one process, all at 10 Hz with the camera, fixed action,
autoreset; measured in VECTOR_ROUNDS rounds, in which each vector env is measured right beside one
env (one before the other, in turn by round). The target is on the median over rounds of those
paired ratios: the host's load moves from second to second, and a slow spell then sinks one pair,
not the result. The ratios of the best rates are reported too.
Target: N envs >= 1.5x one env on 2 cores.
Parallel speed-up needs idle cores, so the CPU time per env step of each loop (all its processes,
psutil) is reported too, with the speed-up it implies on 2 idle cores; check the load average.
`two_processes_one_env_each` is one env here and one in a second process over the same time: the
ceiling that this machine's 2 cores gave in each round (the host's other load moves it).
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import psutil

import torcs_lerobot  # noqa: F401  (registers the env)
from torcs_lerobot.envs import ENV_ID
from torcs_lerobot.envs.vector import make_vector_env
from torcs_lerobot.render import CameraRenderer
from torcs_lerobot.sim import CarControl, CarSpawn, Scenario

TARGETS = {"env_vs_bare_simulator": 0.8, "vector_vs_one_env_2_cores": 1.5}
SCENARIO = Scenario(track="tl-street", ego=CarSpawn(10.0, 0.0, 20.0), name="bench: tl-street straight")
ACTION = np.array([0.0, 0.2, 0.0], dtype=np.float32)
CONTROL = CarControl(steer=0.0, accel=0.2, brake=0.0)
CONTROL_STEPS = 500  # per round: 10 s of driving on the 800 m straight
ROUNDS = 10
VECTOR_SECONDS = 1.0  # per loop and pair
VECTOR_ROUNDS = 5


def _loops(control_steps_per_step: int, camera: bool) -> tuple[Callable[[], float], Callable[[], float]]:
    """(bare, env): CPU seconds for CONTROL_STEPS control steps from a reset, of the bare simulator
    (+ camera) and of the env. The bare loop drives the env's own simulator: two instances of the
    same simulator differ by up to 10 % in CPU time here (where their memory lies), which would
    swamp the env's overhead."""
    env = gym.make(
        ENV_ID, task="lap", observe_image=camera, render_mode=None, control_steps_per_step=control_steps_per_step
    )
    env.reset(seed=0, options={"scenario": SCENARIO})
    sim = env.unwrapped.backend.simulator
    renderer = CameraRenderer(sim.track, height=110, width=200) if camera else None

    def bare() -> float:
        sim.reset(SCENARIO)
        started = time.process_time()
        for _ in range(CONTROL_STEPS // control_steps_per_step):
            for _ in range(control_steps_per_step):
                sim.step(CONTROL)
            sim.sensor_values()
            if renderer is not None:
                renderer.render(sim.car_poses(), sim.car_dims, 0)
        return time.process_time() - started

    def stepped() -> float:
        env.reset(seed=0, options={"scenario": SCENARIO})
        started = time.process_time()
        for _ in range(CONTROL_STEPS // control_steps_per_step):
            env.step(ACTION)
        return time.process_time() - started

    return bare, stepped


def _overhead() -> dict:
    settings = {f"{hz}hz_{kind}": (50 // hz, kind == "camera") for hz in (50, 10) for kind in ("state_only", "camera")}
    loops = {name: _loops(*setting) for name, setting in settings.items()}
    for bare, env in loops.values():  # warm-up: numba kernels loaded, caches filled
        bare(), env()
    best = {name: [float("inf"), float("inf")] for name in loops}
    for round_ in range(ROUNDS):
        for name, pair in loops.items():
            for which in (0, 1) if round_ % 2 == 0 else (1, 0):  # each goes first in every other round
                best[name][which] = min(best[name][which], pair[which]())
    result = {}
    for name, (bare_s, env_s) in best.items():
        result[name] = {
            "bare_simulator_control_steps_per_s": round(CONTROL_STEPS / bare_s),
            "env_control_steps_per_s": round(CONTROL_STEPS / env_s),
            "env_vs_bare": round(bare_s / env_s, 3),
        }
    return result


def _cpu_seconds() -> float:
    """CPU time of this process and all its children (the vector envs' workers; idle ones add ~0)."""
    me = psutil.Process()
    return sum(sum(process.cpu_times()[:2]) for process in [me, *me.children(recursive=True)])


def _vector_loops() -> dict[str, tuple[object, Callable[[], tuple[float, float]]]]:
    """name -> (env, measure): measure() steps for about VECTOR_SECONDS and gives env steps/s and
    the CPU seconds (all processes) per env step."""
    kwargs = {"task": "lap", "observe_image": True, "render_mode": None, "control_steps_per_step": 5}

    def stepping(step: Callable[[], object], num_envs: int) -> Callable[[], tuple[float, float]]:
        def measure() -> tuple[float, float]:
            steps, cpu, started = 0, _cpu_seconds(), time.perf_counter()
            while (elapsed := time.perf_counter() - started) < VECTOR_SECONDS:
                step()
                steps += num_envs
            return steps / elapsed, (_cpu_seconds() - cpu) / steps

        return measure

    single = gym.make(ENV_ID, **kwargs)
    single.reset(seed=0)

    def single_step() -> None:
        _, _, terminated, truncated, _ = single.step(ACTION)
        if terminated or truncated:
            single.reset()

    loops: dict[str, tuple[object, Callable[[], tuple[float, float]]]] = {"one_env": (single, stepping(single_step, 1))}
    for num_envs in (2, 4, 8, 16):
        for name, options in (("caller_and_1_worker", {"num_workers": 1}),
                              ("2_workers", {"num_workers": 2, "step_in_caller": False})):  # fmt: skip
            ours = make_vector_env(num_envs, **options, **kwargs)
            ours.reset(seed=0)
            actions = np.tile(ACTION, (num_envs, 1))
            loops[f"ours_{num_envs}_envs_{name}"] = (ours, stepping(lambda e=ours, a=actions: e.step(a), num_envs))
    unshared = make_vector_env(16, num_workers=1, share_frames=False, **kwargs)
    unshared.reset(seed=0)
    actions_16 = np.tile(ACTION, (16, 1))
    loops["without_shared_frames_16_envs_caller_and_1_worker"] = (
        unshared,
        stepping(lambda: unshared.step(actions_16), 16),
    )
    async_envs = gym.make_vec(
        ENV_ID, num_envs=2, vectorization_mode="async", vector_kwargs={"context": "spawn"}, **kwargs
    )
    async_envs.reset(seed=0)
    loops["gymnasium_async_2_envs"] = (async_envs, stepping(lambda: async_envs.step(np.tile(ACTION, (2, 1))), 2))
    elsewhere = _OneEnvElsewhere(kwargs)

    def one_env_here_and_elsewhere() -> tuple[float, float]:
        elsewhere.start()
        rate, cpu_per_step = stepping(single_step, 1)()
        other_steps, other_seconds = elsewhere.result()
        steps = rate * VECTOR_SECONDS + other_steps
        return rate + other_steps / other_seconds, cpu_per_step * rate * VECTOR_SECONDS / steps

    loops["two_processes_one_env_each"] = (elsewhere, one_env_here_and_elsewhere)
    return loops


class _OneEnvElsewhere:
    """One env stepping in a second process while this one steps its own: what 2 cores give two
    independent processes, the most any vector env could reach in the same round."""

    def __init__(self, kwargs: dict) -> None:
        context = multiprocessing.get_context("spawn")
        self._pipe, child = context.Pipe()
        self._process = context.Process(target=_step_one_env_on_request, args=(child, kwargs), daemon=True)
        self._process.start()

    def start(self) -> None:
        self._pipe.send(VECTOR_SECONDS)

    def result(self) -> tuple[int, float]:
        return self._pipe.recv()

    def close(self) -> None:
        self._pipe.send(None)
        self._process.join(10)


def _step_one_env_on_request(pipe, kwargs: dict) -> None:
    """Step one env for the seconds asked, answering (steps, seconds), until asked None."""
    env = gym.make(ENV_ID, **kwargs)
    env.reset(seed=0)
    while (seconds := pipe.recv()) is not None:
        steps, started = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - started) < seconds:
            _, _, terminated, truncated, _ = env.step(ACTION)
            steps += 1
            if terminated or truncated:
                env.reset()
        pipe.send((steps, elapsed))
    env.close()


def _vector() -> dict:
    loops = _vector_loops()
    try:
        rates: dict[str, list[float]] = {name: [] for name in loops}
        cpu = dict.fromkeys(loops, float("inf"))
        per_round: dict[str, list[float]] = {name: [] for name in loops if name != "one_env"}
        for _, measure in loops.values():
            measure()  # warm-up
        for round_ in range(VECTOR_ROUNDS):
            for name in per_round:  # each beside one env, measured right before or after it (in turn)
                pair = {}
                for which in ("one_env", name) if round_ % 2 == 0 else (name, "one_env"):
                    pair[which], cpu_per_step = loops[which][1]()
                    rates[which].append(pair[which])
                    cpu[which] = min(cpu[which], cpu_per_step)
                per_round[name].append(pair[name] / pair["one_env"])
    finally:
        for env, _ in loops.values():
            env.close()
    best = {name: max(measured) for name, measured in rates.items()}
    return {
        "env_steps_per_s": {name: round(rate, 1) for name, rate in best.items()},
        "vs_one_env": {name: round(float(np.median(ratios)), 3) for name, ratios in per_round.items()},
        "vs_one_env_per_round": {name: [round(ratio, 3) for ratio in ratios] for name, ratios in per_round.items()},
        "vs_one_env_of_best_rates": {
            name: round(rate / best["one_env"], 3) for name, rate in best.items() if name != "one_env"
        },
        "cpu_ms_per_env_step_all_processes": {name: round(1000 * seconds, 3) for name, seconds in cpu.items()},
        # What 2 idle cores would give: 2 processes busy at once, each env step costing its CPU time.
        "estimate_vs_one_env_on_2_idle_cores": {
            name: round(2 * cpu["one_env"] / seconds, 3) for name, seconds in cpu.items() if name != "one_env"
        },
    }


def run() -> dict:
    overhead = _overhead()
    vector = _vector()
    ours = [ratio for name, ratio in vector["vs_one_env"].items() if name.startswith("ours")]
    return {
        "overhead": overhead,
        "vector_10hz_camera": vector,
        "cores": len(os.sched_getaffinity(0)),
        "load_average_1min_at_end": round(os.getloadavg()[0], 2),
        "targets": TARGETS,
        "meets_targets": {
            "env_vs_bare_simulator": min(r["env_vs_bare"] for r in overhead.values())
            >= TARGETS["env_vs_bare_simulator"],
            "vector_vs_one_env_2_cores": max(ours) >= TARGETS["vector_vs_one_env_2_cores"],
        },
        "how": __doc__.split("\n\n", 1)[1].replace("\n", " "),
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))
