"""Scenario -> TORCS race: the race file (track, laps, fuel and damage factors, starting grid,
drivers) and our robot's plan file (each car's spawn and traffic plan).

TORCS cannot place a car anywhere: it lines the cars up on a starting grid (`rows` columns across
the track, `distance to start`, `distance between columns`, `offset within a column`) and starts
them at rest after a countdown. We get as close to a Scenario as that allows:

1. a rolling start: our robot drives every car of ours from its grid slot so that it reaches its
   spawn (s, lateral, speed) at the hand-over time, accelerating uniformly (`RUN_UP_ACCEL`); only
   then does the SCR client get control, and the client's clock starts at 0;
2. the grid is fitted to the cars' run-up start points: every grid shape (rows, pole side, order)
   is tried and the grid distances are solved by least squares.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from torcs_lerobot.sim import Scenario
from torcs_lerobot.torcs.data import RaceTrack
from torcs_lerobot.torcs.install import ROBOT

RUN_UP_ACCEL = 3.0          # m/s^2 of the rolling start (car1-trb1 manages about 5 from rest)
MAX_OUR_CARS = 10           # interfaces of our robot: 0 = ego, 1..9 = traffic
MAX_ROWS = 8                # grid widths tried
LATERAL_WEIGHT = 0.25       # grid fit: a metre sideways costs less, the run-up corrects it
LAP_SPEED_BOUND = 100.0     # m/s: races get enough laps never to end before the scenario's time
PERMUTED_CARS = 5           # grid orders are all tried up to this many cars (else front to back)
TORCS_ROBOT_SPACING = 12.0  # m between TORCS's own robots lined up behind our cars


@dataclass(frozen=True)
class CarStart:
    """One car of ours: robot interface index, spawn at the hand-over, and traffic plan."""

    index: int
    s: float
    lateral: float
    speed: float
    target_speed: float = 0.0
    target_lateral: float = 0.0
    changes: tuple[tuple[float, float, float, float], ...] = ()  # (at_s, at_time, lateral, speed), NaN = none


@dataclass
class StartingGrid:
    rows: int = 1
    pole: str = "right"
    to_start: float = 10.0
    column_distance: float = 10.0
    column_offset: float = 0.0
    order: tuple[int, ...] = (0,)   # per grid slot: our interface index, or MAX_OUR_CARS + k for torcs_robots[k]

    def slot(self, position: int, length: float, width: float) -> tuple[float, float]:
        """(s, lateral) TORCS gives grid slot `position` (raceinit.cpp's initStartingGrid)."""
        row, column = divmod(position, self.rows)
        s = length - (self.to_start + row * self.column_distance + column * self.column_offset)
        to_right = width * (column + 1) / (self.rows + 1)
        if self.pole == "left":
            to_right = width - to_right
        return s, to_right - width / 2


@dataclass
class RaceSetup:
    track: RaceTrack
    length: float
    width: float
    cars: list[CarStart]
    grid: StartingGrid
    handover: float                 # race time (s) at which the SCR client takes over
    laps: int
    fuel_factor: float = 1.0
    damage_factor: float = 1.0
    torcs_robots: tuple[tuple[str, int], ...] = ()  # TORCS's own robots behind ours: (module, idx)
    name: str = "tl-race"
    display: str = "results only"   # "normal" in GUI mode: TORCS loads the cars' 3D models only then

    def race_xml(self) -> str:
        grid = self.grid
        drivers = [(ROBOT, i) if i < MAX_OUR_CARS else self.torcs_robots[i - MAX_OUR_CARS] for i in grid.order]
        driver_sections = "".join(
            f'<section name="{n}"><attnum name="idx" val="{idx}"/>'
            f'<attstr name="module" val={quoteattr(module)}/></section>'
            for n, (module, idx) in enumerate(drivers, start=1)
        )
        return f"""<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE params SYSTEM "params.dtd">
<params name={quoteattr(self.name)} type="param" mode="mw">
  <section name="Header"><attstr name="name" val={quoteattr(self.name)}/>
    <attstr name="description" val="torcs-lerobot"/><attnum name="priority" val="10"/></section>
  <section name="Tracks"><attnum name="maximum number" val="1"/>
    <section name="1"><attstr name="name" val={quoteattr(self.track.name)}/>
      <attstr name="category" val={quoteattr(self.track.category)}/></section>
  </section>
  <section name="Races"><section name="1"><attstr name="name" val="Quick Race"/></section></section>
  <section name="Quick Race">
    <attnum name="distance" val="0"/>
    <attstr name="type" val="race"/>
    <attstr name="starting order" val="drivers list"/>
    <attstr name="restart" val="no"/>
    <attnum name="laps" val="{self.laps}"/>
    <attstr name="display mode" val={quoteattr(self.display)}/>
    <attnum name="fuel consumption factor" val="{self.fuel_factor:.6g}"/>
    <attnum name="damage factor" val="{self.damage_factor:.6g}"/>
    <section name="Starting Grid">
      <attnum name="rows" val="{grid.rows}"/>
      <attstr name="pole position side" val="{grid.pole}"/>
      <attnum name="distance to start" val="{grid.to_start:.4f}"/>
      <attnum name="distance between columns" val="{grid.column_distance:.4f}"/>
      <attnum name="offset within a column" val="{grid.column_offset:.4f}"/>
      <attnum name="initial speed" val="0"/>
      <attnum name="initial height" val="0.2"/>
    </section>
  </section>
  <section name="Drivers"><attnum name="maximum number" val="40"/>{driver_sections}</section>
</params>
"""

    def plan_text(self) -> str:
        """Our robot's plan file (format in torcs/src/tl_scr.cpp, read_plan)."""
        lines = [f"handover {self.handover:.6f}"]
        for car in self.cars:
            changes = " ".join(" ".join(f"{v:.6f}" for v in change) for change in car.changes)
            lines.append(f"car {car.index} {car.s:.6f} {car.lateral:.6f} {car.speed:.6f} {car.target_speed:.6f} "
                         f"{car.target_lateral:.6f} {len(car.changes)} {changes}".rstrip())
        return "\n".join(lines) + "\n"

    def write(self, folder: Path) -> tuple[Path, Path]:
        """Write race.xml and plan.txt into `folder`."""
        race, plan = folder / "race.xml", folder / "plan.txt"
        race.write_text(self.race_xml())
        plan.write_text(self.plan_text())
        return race, plan


def _nan(value: float | None) -> float:
    return math.nan if value is None else float(value)


def scenario_cars(scenario: Scenario, length: float) -> list[CarStart]:
    """Ego (interface 0) and opponents (1..) with their s unwrapped around the ego's."""
    if len(scenario.opponents) >= MAX_OUR_CARS:
        raise ValueError(f"scenario has {len(scenario.opponents)} opponents; "
                         f"our TORCS robot drives at most {MAX_OUR_CARS - 1}")
    ego = scenario.ego
    cars = [CarStart(0, ego.s, ego.lateral, ego.speed)]
    for index, plan in enumerate(scenario.opponents, start=1):
        gap = (plan.spawn.s - ego.s + length / 2) % length - length / 2
        changes = tuple((_nan(c.at_s), _nan(c.at_time), float(c.lateral), _nan(c.speed)) for c in plan.changes)
        cars.append(CarStart(index, ego.s + gap, plan.spawn.lateral, plan.spawn.speed,
                             plan.target_speed, plan.lateral, changes))
    return cars


def fit_grid(targets: list[tuple[int, float, float]], length: float, width: float) -> StartingGrid:
    """The starting grid whose slots best match `targets` (index, s, lateral)."""
    best, best_cost = None, math.inf
    orders = (itertools.permutations(targets) if len(targets) <= PERMUTED_CARS
              else [sorted(targets, key=lambda t: -t[1])])
    for order in orders:
        behind = np.array([length - s for _, s, _ in order])
        for rows in range(1, MAX_ROWS + 1):
            positions = np.arange(len(order))
            design = np.stack([np.ones(len(order)), positions // rows, positions % rows], axis=1)
            distances, *_ = np.linalg.lstsq(design, behind, rcond=None)
            longitudinal = float(np.sum((design @ distances - behind) ** 2))
            for pole in ("right", "left"):
                grid = StartingGrid(rows, pole, *map(float, distances), order=tuple(i for i, _, _ in order))
                lateral = sum((grid.slot(p, length, width)[1] - lat) ** 2 for p, (_, _, lat) in enumerate(order))
                cost = longitudinal + LATERAL_WEIGHT * lateral
                if cost < best_cost - 1e-9:
                    best, best_cost = grid, cost
    return best


def race_for_scenario(scenario: Scenario, track: RaceTrack, length: float, width: float,
                      torcs_robots: tuple[tuple[str, int], ...] = ()) -> RaceSetup:
    """The race that starts `scenario` as closely as TORCS's starting grid and a rolling start allow."""
    cars = scenario_cars(scenario, length)
    top = max(car.speed for car in cars)
    handover = top / RUN_UP_ACCEL if top > 0 else 0.0
    # Where each car must stand so that a uniform acceleration brings it to its spawn at the hand-over.
    run_up = [(car.index, car.s - car.speed * handover / 2, car.lateral) for car in cars]
    # One lap shift for all, so that the grid lies within [0, length) (TORCS's grid cannot straddle the line).
    shift = math.floor(run_up[0][1] / length) * length
    run_up = [(i, s - shift, lat) for i, s, lat in run_up]
    overshoot = max(s for _, s, _ in run_up) - (length - 0.5)
    undershoot = min(s for _, s, _ in run_up)
    if overshoot > 0 or undershoot < 0:
        nudge = -overshoot if overshoot > 0 else -undershoot
        run_up = [(i, s + nudge, lat) for i, s, lat in run_up]
    # TORCS's own robots start in line behind our cars.
    last = min(s for _, s, _ in run_up)
    run_up += [(MAX_OUR_CARS + k, last - TORCS_ROBOT_SPACING * (k + 1), 0.0) for k in range(len(torcs_robots))]
    grid = fit_grid(run_up, length, width)
    laps = math.ceil((handover + scenario.max_time) * LAP_SPEED_BOUND / length) + 1
    return RaceSetup(track=track, length=length, width=width, cars=cars, grid=grid, handover=handover, laps=laps,
                     fuel_factor=1.0, damage_factor=scenario.damage_factor, torcs_robots=tuple(torcs_robots),
                     name=scenario.name.replace(":", "-") or "tl-race")
