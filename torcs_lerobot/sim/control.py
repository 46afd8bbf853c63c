"""What a driver sends each control step, and what the simulator reports back about the step."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class CarControl:
    """One control step's command, with the SCR action semantics."""

    steer: float = 0.0  # [-1, 1], +1 = full left; +-1 is the steer lock (21 deg on car1-trb1)
    accel: float = 0.0  # [0, 1]
    brake: float = 0.0  # [0, 1]
    gear: int | None = None  # -1..6 (0 = neutral); None = our automatic gearbox (`automatic_gear`)
    clutch: float = 0.0  # [0, 1], 1 = pedal fully pressed (engine disconnected)
    focus: int | None = None  # degrees, the SCR focus request (None = no request)
    meta: int = 0  # 1 = restart request (handled by the SCR server / env, not the physics)


@dataclass
class StepEvents:
    """What happened to the ego car during one control step."""

    car_collision: bool = False  # touched another car
    wall_collision: bool = False  # hit a barrier
    damage_delta: float = 0.0  # damage points gained this step
    off_track: bool = False  # abs(trackPos) > 1 at the end of the step
