"""Embedded TORCS-compatible simulator: car1-trb1 dynamics, scripted traffic, collisions, SCR sensors."""

from torcs_lerobot.sim.control import CarControl, StepEvents
from torcs_lerobot.sim.gearbox import automatic_gear
from torcs_lerobot.sim.params import CarParams
from torcs_lerobot.sim.scenario import CarSpawn, LaneChange, OpponentPlan, Scenario
from torcs_lerobot.sim.sensors import SCR_FIELDS, SCR_VECTOR_NAMES, SNAKEOIL_ANGLES, ScrSensors
from torcs_lerobot.sim.simulator import Simulator

__all__ = [
    "CarControl",
    "CarParams",
    "CarSpawn",
    "LaneChange",
    "OpponentPlan",
    "SCR_FIELDS",
    "SCR_VECTOR_NAMES",
    "SNAKEOIL_ANGLES",
    "Scenario",
    "ScrSensors",
    "Simulator",
    "StepEvents",
    "automatic_gear",
]
