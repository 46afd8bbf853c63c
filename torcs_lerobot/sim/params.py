"""Car parameters of TORCS's car1-trb1 (the SCR competition car) and their packing for the kernels.

Every default below is read from the torcs-data 1.3.7 files
``/usr/share/games/torcs/cars/car1-trb1/car1-trb1.xml`` (the car) and
``/usr/share/games/torcs/categories/trb1.xml`` (its category; TORCS merges the two, the car's
values win). The section of each value is named in its comment. Constants that simuv2 hard-codes
(not in any XML) are marked "simuv2". `CarParams.from_torcs_xml` reads the same values from an
installed torcs-data, so the defaults can be checked against the files.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

TORCS_DATA_DIR = Path("/usr/share/games/torcs")
GRAVITY = 9.81  # simuv2 G
AIR_FACTOR = 0.645  # simuv2 aero.cpp: 0.5 * air density (1.29 kg/m3)
WING_FACTOR = 1.23  # simuv2 aero.cpp: wing Kx = -1.23 * area
RPM_TO_RAD_S = math.pi / 30.0

_GEAR_LABELS = ("r", "n", "1", "2", "3", "4", "5", "6")


@dataclass(frozen=True)
class CarParams:
    """Physical parameters of one car, SI units. Wheel order is TORCS's: FR, FL, RR, RL."""

    # Car
    mass: float = 1150.0  # Car/mass, kg (fuel mass is added: 1 l = 1 kg, as simuv2)
    length: float = 4.52  # Car/overall length, m (collision box)
    width: float = 1.94  # Car/overall width, m
    height: float = 1.1  # Car/body height, m
    gc_height: float = 0.25  # Car/GC height, m
    front_weight: float = 0.52  # Car/front-rear weight repartition
    mass_repartition: float = 0.62  # Car/mass repartition coefficient (yaw inertia)
    fuel_tank: float = 94.0  # Car/fuel tank, l
    # Axles and wheels (x from the car's reference point, y + = left)
    front_axle_x: float = 1.22  # Front Axle/xpos, m
    rear_axle_x: float = -1.42  # Rear Axle/xpos, m
    front_axle_inertia: float = 0.0056  # Front Axle/inertia, kg m2
    rear_axle_inertia: float = 0.0080  # Rear Axle/inertia, kg m2
    front_roll_center: float = 0.07  # Front Axle/roll center height, m
    rear_roll_center: float = 0.09  # Rear Axle/roll center height, m
    wheel_y: tuple[float, ...] = (-0.84, 0.84, -0.80, 0.80)  # <wheel>/ypos, m
    rim_diameter: tuple[float, ...] = (0.4572,) * 4  # <wheel>/rim diameter 18 in
    tire_width: tuple[float, ...] = (0.255, 0.255, 0.330, 0.330)  # <wheel>/tire width, m
    tire_ratio: tuple[float, ...] = (0.40, 0.40, 0.30, 0.30)  # <wheel>/tire height-width ratio
    wheel_inertia: tuple[float, ...] = (1.22,) * 4  # <wheel>/inertia, kg m2
    ride_height: tuple[float, ...] = (0.090, 0.090, 0.105, 0.105)  # <wheel>/ride height, m
    tire_mu: tuple[float, ...] = (1.6,) * 4  # <wheel>/mu
    tire_stiffness: tuple[float, ...] = (20.0,) * 4  # <wheel>/stiffness (Magic Formula B*C)
    tire_dynamic_friction: tuple[float, ...] = (0.80,) * 4  # <wheel>/dynamic friction 80 %
    camber: tuple[float, ...] = tuple(math.radians(c) for c in (-4.0, -4.0, -3.0, -3.0))  # <wheel>/camber
    tire_e_factor: float = 0.7  # simuv2 default of <wheel>/elasticity factor (Magic Formula E)
    load_factor_min: float = 0.8  # simuv2 default load sensitivity (lfMin)
    load_factor_max: float = 1.6  # simuv2 default load sensitivity (lfMax)
    # Brakes
    brake_front_share: float = 0.54  # Brake System/front-rear brake repartition
    brake_max_pressure: float = 29000e3  # Brake System/max pressure 29000 kPa, Pa
    brake_disk_diameter: tuple[float, ...] = (0.380, 0.380, 0.330, 0.330)  # <brake>/disk diameter, m
    brake_piston_area: tuple[float, ...] = (50e-4, 50e-4, 25e-4, 25e-4)  # <brake>/piston area, m2
    brake_mu: tuple[float, ...] = (0.4,) * 4  # <brake>/mu
    brake_inertia: tuple[float, ...] = (0.1241, 0.1241, 0.0714, 0.0714)  # <brake>/inertia, kg m2
    # Aerodynamics
    drag_cx: float = 0.35  # Aerodynamics/Cx
    front_area: float = 1.92  # Aerodynamics/front area, m2
    front_clift: float = 0.69  # Aerodynamics/front Clift
    rear_clift: float = 0.7  # Aerodynamics/rear Clift
    front_wing_area: float = 0.25  # Front Wing/area, m2
    front_wing_angle: float = math.radians(6.0)  # Front Wing/angle
    rear_wing_area: float = 0.7  # Rear Wing/area, m2
    rear_wing_angle: float = math.radians(14.0)  # Rear Wing/angle
    # Engine
    engine_rpm_points: tuple[float, ...] = tuple(float(r) for r in range(0, 10001, 1000))  # Engine/data points/rpm
    engine_torque_points: tuple[float, ...] = (
        100.0,
        160.0,
        190.0,
        280.0,
        350.0,
        405.0,
        443.0,
        465.0,
        483.0,
        415.0,
        360.0,
    )  # Engine/data points/Tq, N m
    revs_max: float = 10000.0  # Engine/revs maxi, rpm
    revs_limiter: float = 9152.0  # Engine/revs limiter, rpm
    tickover: float = 900.0  # Engine/tickover, rpm
    engine_inertia: float = 0.20  # Engine/inertia (category trb1.xml), kg m2
    engine_brake_coeff: float = 0.33  # simuv2 default Engine/brake coefficient
    fuel_cons_factor: float = 1.19  # Engine/fuel cons factor
    # Transmission
    shift_time: float = 0.15  # Gearbox/shift time, s
    # Gearbox/gears r, n, 1..6: ratio, efficiency, inertia
    gear_ratios: tuple[float, ...] = (-4.0, 0.0, 3.0, 1.9, 1.4, 1.1, 0.9, 0.77)
    gear_efficiency: tuple[float, ...] = (0.957, 1.0, 0.955, 0.957, 0.950, 0.983, 0.948, 0.940)
    gear_inertia: tuple[float, ...] = (0.0037, 0.0, 0.003, 0.0037, 0.0048, 0.0064, 0.0107, 0.0150)
    final_drive: float = 4.5  # Rear Differential/ratio
    differential_efficiency: float = 0.9625  # Rear Differential/efficiency (read; simuv2 applies none to the drive)
    differential_inertia: float = 0.0488  # Rear Differential/inertia, kg m2 (read; simuv2's wheels ignore it)
    driveshaft_inertia: float = 0.0091  # Drivetrain/inertia, kg m2 (read; simuv2's wheels ignore it)
    # Steering
    steer_lock: float = math.radians(21.0)  # Steer/steer lock, rad (0.3665)
    max_steer_speed: float = math.radians(360.0)  # Steer/max steer speed, rad/s

    @property
    def wheel_radius(self) -> tuple[float, ...]:
        """simuv2 wheel.cpp: rim diameter / 2 + tire width * height-width ratio."""
        return tuple(d / 2 + w * r for d, w, r in zip(self.rim_diameter, self.tire_width, self.tire_ratio))

    @property
    def gc_x(self) -> float:
        """Centre of gravity along the car (simuv2 car.cpp: axles weighted by the weight repartition)."""
        return self.front_axle_x * self.front_weight + self.rear_axle_x * (1 - self.front_weight)

    @property
    def yaw_inertia(self) -> float:
        """simuv2 car.cpp: Iz = m (width^2 + (k length)^2) / 12 with k the mass repartition coefficient."""
        k2 = self.mass_repartition**2
        return self.mass * (self.width**2 + k2 * self.length**2) / 12.0

    @classmethod
    def from_torcs_xml(
        cls,
        car_xml: str | Path = TORCS_DATA_DIR / "cars/car1-trb1/car1-trb1.xml",
        category_xml: str | Path = TORCS_DATA_DIR / "categories/trb1.xml",
    ) -> CarParams:
        """Read a car from torcs-data files (category values first, the car's override them)."""
        values: dict[tuple[str, str], float] = {}
        for path in (category_xml, car_xml):
            path = Path(path)
            if not path.is_file():
                raise FileNotFoundError(f"{path} not found: install torcs-data or pass the car/category XML paths")
            values.update(_read_attnums(path))

        def num(section: str, name: str) -> float:
            return values[(section, name)]

        def per_wheel(kind: str, name: str) -> tuple[float, ...]:
            sides = ("Front Right", "Front Left", "Rear Right", "Rear Left")
            return tuple(num(f"{side} {kind}", name) for side in sides)

        rpm = tuple(
            num(f"Engine/data points/{i}", "rpm") / RPM_TO_RAD_S
            for i in range(1, 100)
            if (f"Engine/data points/{i}", "rpm") in values
        )
        torque = tuple(num(f"Engine/data points/{i}", "Tq") for i in range(1, len(rpm) + 1))
        gears = [g for g in _GEAR_LABELS if g == "n" or (f"Gearbox/gears/{g}", "ratio") in values]
        return cls(
            mass=num("Car", "mass"),
            length=num("Car", "overall length"),
            width=num("Car", "overall width"),
            height=num("Car", "body height"),
            gc_height=num("Car", "GC height"),
            front_weight=num("Car", "front-rear weight repartition"),
            mass_repartition=num("Car", "mass repartition coefficient"),
            fuel_tank=num("Car", "fuel tank"),
            front_axle_x=num("Front Axle", "xpos"),
            rear_axle_x=num("Rear Axle", "xpos"),
            front_axle_inertia=num("Front Axle", "inertia"),
            rear_axle_inertia=num("Rear Axle", "inertia"),
            front_roll_center=num("Front Axle", "roll center height"),
            rear_roll_center=num("Rear Axle", "roll center height"),
            wheel_y=per_wheel("Wheel", "ypos"),
            rim_diameter=per_wheel("Wheel", "rim diameter"),
            tire_width=per_wheel("Wheel", "tire width"),
            tire_ratio=per_wheel("Wheel", "tire height-width ratio"),
            wheel_inertia=per_wheel("Wheel", "inertia"),
            ride_height=per_wheel("Wheel", "ride height"),
            tire_mu=per_wheel("Wheel", "mu"),
            tire_stiffness=per_wheel("Wheel", "stiffness"),
            tire_dynamic_friction=per_wheel("Wheel", "dynamic friction"),
            camber=per_wheel("Wheel", "camber"),
            brake_front_share=num("Brake System", "front-rear brake repartition"),
            brake_max_pressure=num("Brake System", "max pressure"),
            brake_disk_diameter=per_wheel("Brake", "disk diameter"),
            brake_piston_area=per_wheel("Brake", "piston area"),
            brake_mu=per_wheel("Brake", "mu"),
            brake_inertia=per_wheel("Brake", "inertia"),
            drag_cx=num("Aerodynamics", "Cx"),
            front_area=num("Aerodynamics", "front area"),
            front_clift=num("Aerodynamics", "front Clift"),
            rear_clift=num("Aerodynamics", "rear Clift"),
            front_wing_area=num("Front Wing", "area"),
            front_wing_angle=num("Front Wing", "angle"),
            rear_wing_area=num("Rear Wing", "area"),
            rear_wing_angle=num("Rear Wing", "angle"),
            engine_rpm_points=rpm,
            engine_torque_points=torque,
            revs_max=num("Engine", "revs maxi") / RPM_TO_RAD_S,
            revs_limiter=num("Engine", "revs limiter") / RPM_TO_RAD_S,
            tickover=num("Engine", "tickover") / RPM_TO_RAD_S,
            engine_inertia=num("Engine", "inertia"),
            fuel_cons_factor=num("Engine", "fuel cons factor"),
            shift_time=num("Gearbox", "shift time"),
            gear_ratios=tuple(0.0 if g == "n" else num(f"Gearbox/gears/{g}", "ratio") for g in gears),
            gear_efficiency=tuple(1.0 if g == "n" else num(f"Gearbox/gears/{g}", "efficiency") for g in gears),
            gear_inertia=tuple(0.0 if g == "n" else num(f"Gearbox/gears/{g}", "inertia") for g in gears),
            final_drive=num("Rear Differential", "ratio"),
            differential_efficiency=num("Rear Differential", "efficiency"),
            differential_inertia=num("Rear Differential", "inertia"),
            driveshaft_inertia=num("Drivetrain", "inertia"),
            steer_lock=num("Steer", "steer lock"),
            max_steer_speed=num("Steer", "max steer speed"),
        )

    def to_record(self) -> np.ndarray:
        """Pack into a 1-element structured array: what the numba kernels read (``p.mass`` ...)."""
        n_points = len(self.engine_rpm_points)
        if len(self.gear_ratios) != len(_GEAR_LABELS):
            raise ValueError(f"gear_ratios needs {len(_GEAR_LABELS)} entries (r, n, 1..6), got {len(self.gear_ratios)}")
        dtype = np.dtype(
            [
                ("mass", "f8"),
                ("length", "f8"),
                ("width", "f8"),
                ("gc_height", "f8"),
                ("gc_x", "f8"),
                ("yaw_inertia", "f8"),
                ("front_weight", "f8"),
                ("fuel_tank", "f8"),
                ("wheel_x", "f8", (4,)),
                ("wheel_y", "f8", (4,)),
                ("wheel_track", "f8", (4,)),
                ("mean_wheel_track", "f8"),
                ("wheel_radius", "f8", (4,)),
                ("pitch_arm", "f8"),
                ("roll_center", "f8", (4,)),
                ("wheel_inertia", "f8", (4,)),
                ("ride_height", "f8", (4,)),
                ("tire_mu", "f8", (4,)),
                ("mf_b", "f8", (4,)),
                ("mf_c", "f8", (4,)),
                ("mf_e", "f8"),
                ("camber_grip", "f8", (4,)),
                ("load_factor_min", "f8"),
                ("load_factor_max", "f8"),
                ("load_factor_k", "f8"),
                ("brake_torque", "f8", (4,)),
                ("drag", "f8"),
                ("front_downforce", "f8"),
                ("rear_downforce", "f8"),
                ("rpm_points", "f8", (n_points,)),
                ("torque_points", "f8", (n_points,)),
                ("revs_max", "f8"),
                ("revs_limiter", "f8"),
                ("tickover", "f8"),
                ("engine_inertia", "f8"),
                ("engine_brake_coeff", "f8"),
                ("fuel_cons_factor", "f8"),
                ("shift_time", "f8"),
                ("gear_ratio", "f8", (8,)),
                ("gear_efficiency", "f8", (8,)),
                ("gear_inertia", "f8", (8,)),
                ("final_drive", "f8"),
                ("rear_axle_inertia", "f8"),
                ("front_axle_inertia", "f8"),
                ("steer_lock", "f8"),
                ("max_steer_speed", "f8"),
            ]
        )
        record = np.zeros(1, dtype)[0]
        gc_x = self.gc_x
        record["mass"], record["length"], record["width"] = self.mass, self.length, self.width
        record["gc_height"], record["gc_x"], record["yaw_inertia"] = self.gc_height, gc_x, self.yaw_inertia
        record["front_weight"], record["fuel_tank"] = self.front_weight, self.fuel_tank
        record["wheel_x"] = np.array([self.front_axle_x] * 2 + [self.rear_axle_x] * 2) - gc_x
        record["wheel_y"] = self.wheel_y
        front_track, rear_track = abs(self.wheel_y[1] - self.wheel_y[0]), abs(self.wheel_y[3] - self.wheel_y[2])
        if min(front_track, rear_track) < 0.5:
            raise ValueError(f"wheel_y {self.wheel_y} gives an axle narrower than 0.5 m: FR, FL, RR, RL y positions")
        record["wheel_track"] = (front_track, front_track, rear_track, rear_track)
        record["mean_wheel_track"] = (front_track + rear_track) / 2  # simuv2 car.cpp wheeltrack
        record["wheel_radius"] = self.wheel_radius
        # simuv2 car.cpp: tyre forces pitch the car about GC height + ride height and roll it about the
        # axle's roll centre height (not the GC height), which sets the load transfers.
        record["pitch_arm"] = self.gc_height + sum(self.ride_height) / 4
        record["roll_center"] = (self.front_roll_center,) * 2 + (self.rear_roll_center,) * 2
        # simuv2 wheel.cpp adds the brake disk's inertia to the wheel's.
        record["wheel_inertia"] = np.add(self.wheel_inertia, self.brake_inertia)
        record["ride_height"], record["tire_mu"] = self.ride_height, self.tire_mu
        # simuv2 wheel.cpp: C = 2 - asin(dynamic friction) * 2 / pi, B = stiffness / C.
        mf_c = np.array([2.0 - math.asin(r) * 2.0 / math.pi for r in self.tire_dynamic_friction])
        record["mf_c"], record["mf_b"] = mf_c, np.asarray(self.tire_stiffness) / mf_c
        record["mf_e"] = self.tire_e_factor
        # simuv2 wheel.cpp: static camber scales the grip by 1 + 0.05 sin(-camber * 18).
        record["camber_grip"] = 1.0 + 0.05 * np.sin(-18.0 * np.asarray(self.camber))
        record["load_factor_min"], record["load_factor_max"] = self.load_factor_min, self.load_factor_max
        # simuv2 wheel.cpp: lfK = log((1 - lfMin) / (lfMax - lfMin)).
        record["load_factor_k"] = math.log((1 - self.load_factor_min) / (self.load_factor_max - self.load_factor_min))
        # simuv2 brake.cpp: torque = pressure * piston area * mu * disk radius, pressure split front/rear.
        share = np.array([self.brake_front_share] * 2 + [1 - self.brake_front_share] * 2)
        record["brake_torque"] = (
            self.brake_max_pressure
            * share
            * np.asarray(self.brake_piston_area)
            * np.asarray(self.brake_mu)
            * np.asarray(self.brake_disk_diameter)
            / 2
        )
        # simuv2 aero.cpp: body drag 0.645 Cx A v^2 plus wing drag 1.23 area sin(angle) v^2 (both wings);
        # downforce: body Clift v^2 times the ground effect factor at static ride height, wings 4x their drag.
        front_wing = WING_FACTOR * self.front_wing_area * math.sin(self.front_wing_angle)
        rear_wing = WING_FACTOR * self.rear_wing_area * math.sin(self.rear_wing_angle)
        record["drag"] = AIR_FACTOR * self.drag_cx * self.front_area + front_wing + rear_wing
        ground = 2.0 * math.exp(-3.0 * (1.5 * sum(self.ride_height)) ** 4)
        record["front_downforce"] = self.front_clift * ground + 4.0 * front_wing
        record["rear_downforce"] = self.rear_clift * ground + 4.0 * rear_wing
        record["rpm_points"] = np.asarray(self.engine_rpm_points) * RPM_TO_RAD_S
        record["torque_points"] = self.engine_torque_points
        record["revs_max"] = self.revs_max * RPM_TO_RAD_S
        record["revs_limiter"] = self.revs_limiter * RPM_TO_RAD_S
        record["tickover"] = self.tickover * RPM_TO_RAD_S
        record["engine_inertia"], record["engine_brake_coeff"] = self.engine_inertia, self.engine_brake_coeff
        record["fuel_cons_factor"], record["shift_time"] = self.fuel_cons_factor, self.shift_time
        record["gear_ratio"], record["gear_efficiency"] = self.gear_ratios, self.gear_efficiency
        record["gear_inertia"] = self.gear_inertia
        record["final_drive"] = self.final_drive
        # simuv2 transmission.cpp: a driven wheel carries its own and half its axle's inertia; the
        # differential's and drive shaft's inertias never reach the wheels' spin update.
        record["rear_axle_inertia"] = self.rear_axle_inertia
        record["front_axle_inertia"] = self.front_axle_inertia
        record["steer_lock"], record["max_steer_speed"] = self.steer_lock, self.max_steer_speed
        return np.array([record])


def _read_attnums(path: Path) -> dict[tuple[str, str], float]:
    """(section path, attribute name) -> value in SI units, from a TORCS params XML file."""
    text = path.read_text(encoding="utf-8", errors="replace")
    root = ET.fromstring(text[text.index("<params") :])
    found: dict[tuple[str, str], float] = {}

    def walk(node: ET.Element, prefix: str) -> None:
        for child in node:
            if child.tag == "section":
                name = child.get("name", "")
                walk(child, f"{prefix}/{name}" if prefix else name)
            elif child.tag == "attnum":
                found[(prefix, child.get("name", ""))] = _to_si(float(child.get("val", "0")), child.get("unit", ""))

    walk(root, "")
    return found


_UNITS = {
    "": 1.0,
    "m": 1.0,
    "kg": 1.0,
    "l": 1.0,
    "s": 1.0,
    "N.m": 1.0,
    "kg.m2": 1.0,
    "m2": 1.0,
    "mm": 1e-3,
    "cm2": 1e-4,
    "in": 0.0254,
    "kPa": 1e3,
    "deg": math.pi / 180,
    "deg/s": math.pi / 180,
    "rpm": RPM_TO_RAD_S,
    "%": 0.01,
    "lbs/in": 175.1268,
    "lbs/in/s": 175.1268,
    "km/h": 1 / 3.6,
}


def _to_si(value: float, unit: str) -> float:
    if unit not in _UNITS:
        raise ValueError(f"unknown TORCS unit {unit!r}")
    return value * _UNITS[unit]
