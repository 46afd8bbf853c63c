"""The automatic gearbox shared by the simulator (CarControl.gear=None) and SCR-backend clients."""

from __future__ import annotations

from numba import njit

from torcs_lerobot.sim.dynamics import auto_gear
from torcs_lerobot.sim.params import CarParams

_DEFAULT_CARS = CarParams().to_record()  # a (1,) array: numba types an array argument far faster than a record


@njit(cache=True)
def _auto_gear_of(cars, index: int, gear: int, rads: float, speed: float) -> int:
    return auto_gear(cars[index], gear, rads, speed)


def automatic_gear(gear: int, rpm_rad_s: float, speed: float, car: CarParams | None = None) -> int:
    """Next gear (1..6) for the current `gear`, engine speed `rpm_rad_s` (true rad/s, i.e. the SCR
    `rpm` field / 10) and forward `speed` (m/s): up when the engine nears the rev limiter, down when
    `speed` would turn the engine slowly in the lower gear (spinning wheels do not count, so the box
    does not hunt); first gear below 2 m/s or from neutral/reverse."""
    cars = _DEFAULT_CARS if car is None else car.to_record()
    return int(_auto_gear_of(cars, 0, int(gear), float(rpm_rad_s), float(speed)))
