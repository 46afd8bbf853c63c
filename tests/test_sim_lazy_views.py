"""Sensors computed on first read give what computing them every step gave, whenever they are read."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from torcs_lerobot.driving import merge_events, no_events
from torcs_lerobot.envs.backends.embedded import EmbeddedBackend
from torcs_lerobot.sim import CarControl, Simulator
from torcs_lerobot.tasks import make_scenario
from torcs_lerobot.tracks import load_track

STEPS = 120


def _control(step: int) -> CarControl:
    """Weaving with focus requests (a reading at most once per second), so every field changes."""
    return CarControl(steer=0.3 * np.sin(step / 8.0), accel=0.7, focus=(step % 7) * 10 - 30)


def _eager_sensors(scenario) -> list[np.ndarray]:
    """The reference: every step's sensors read right after the step."""
    sim = Simulator(load_track(scenario.track))
    sim.reset(scenario)
    values = [sim.sensors().as_vector()]
    for step in range(STEPS):
        sim.step(_control(step))
        values.append(sim.sensors().as_vector())
    return values


def test_views_read_late_or_never_give_their_own_steps_sensors():
    scenario = make_scenario("pass_left", 4)
    backend = EmbeddedBackend()
    views = [backend.reset(scenario, 4)]
    for step in range(STEPS):
        if step % 5 == 0:
            views[-1].sensors  # noqa: B018  (some views are read at once, as a 10 Hz env reads the last)
        views.append(backend.step(_control(step)))
    eager = _eager_sensors(scenario)
    for step in reversed(range(len(views))):  # read long after the simulator moved on
        np.testing.assert_array_equal(views[step].sensors, eager[step], err_msg=f"step {step}")
    assert any(np.any(values[-5:] != -1.0) for values in eager), "some focus reading must occur"
    assert dataclasses.replace(views[3], time=0.0).sensors.tolist() == eager[3].tolist()


def test_sensors_later_keeps_the_step_after_further_steps():
    scenario = make_scenario("lap", 0)
    sim = Simulator(load_track(scenario.track))
    sim.reset(scenario)
    sim.step(_control(0))
    later = sim.sensors_later()
    for step in range(1, 30):
        sim.step(_control(step))
    eager = _eager_sensors(scenario)
    np.testing.assert_array_equal(later().astype(np.float32), eager[1])


def test_hold_gives_the_last_steps_view_with_every_steps_events():
    """`Backend.hold(control, n)` builds one view for n control steps: the one stepping n times gives."""
    scenario = make_scenario("traffic", 2)
    held, stepped = EmbeddedBackend(), EmbeddedBackend()
    held.reset(scenario, 2)
    stepped.reset(scenario, 2)
    for step in range(40):
        control = CarControl(steer=0.4 * np.sin(step / 3.0), accel=1.0)
        view = held.hold(control, 5)
        reference = [stepped.step(control) for _ in range(5)]
        events = functools.reduce(merge_events, [v.events for v in reference])
        assert view.events == events
        assert view.time == reference[-1].time
        np.testing.assert_array_equal(view.sensors, reference[-1].sensors)
        np.testing.assert_array_equal(view.poses, reference[-1].poses)


def test_merging_no_events_is_a_step_where_nothing_happened():
    assert merge_events() == no_events()
    assert isinstance(merge_events().damage_delta, float)
