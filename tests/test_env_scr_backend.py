"""The env over the SCR backend, driving a real `torcs-scr-server` subprocess on 127.0.0.1."""

from __future__ import annotations

import numpy as np
import pytest
from _scr_fixtures import free_udp_port, scr_server

from torcs_lerobot.driving import SCR_FIELD_SLICES
from torcs_lerobot.envs.backends.scr import sensor_vector
from torcs_lerobot.envs.torcs_env import TorcsEnv
from torcs_lerobot.scr.codec import encode_fields, parse_fields, read_state
from torcs_lerobot.sim import SCR_VECTOR_NAMES, CarControl, Simulator
from torcs_lerobot.tasks import make_scenario
from torcs_lerobot.tracks import load_track


@pytest.fixture
def scr_port():
    # lock-step-like (every state answered), as recording needs
    with scr_server("pass_left", seed=4, timeout_us=1_000_000) as port:
        yield port


def test_env_drives_an_scr_server_and_sees_every_car(scr_port):
    env = TorcsEnv(
        task="pass_left", backend="scr", image_size=(55, 100), backend_kwargs={"port": scr_port, "timeout": 30.0}
    )
    observation, _ = env.reset(seed=4)
    assert env.view.poses.shape[0] >= 2  # ego and the car to pass, from our `poses` field
    for _ in range(50):
        observation, reward, terminated, truncated, info = env.step([0.0, 0.5, 0.0])
        assert not terminated, info["events"]
    assert info["dist_raced"] > 5.0
    speed = observation["sensors"][SCR_VECTOR_NAMES.index("speedX")]
    assert speed > 10.0
    assert observation["pixels"].shape == (55, 100, 3) and observation["pixels"].std() > 5.0
    # a restart through `meta 1` gives a fresh episode on the same server
    env.reset(seed=4)
    assert env.view.field("distRaced") == pytest.approx(0.0, abs=1.0)
    env.close()


def test_unreachable_server_names_host_and_port():
    env = TorcsEnv(task="lap", backend="scr", backend_kwargs={"port": free_udp_port(), "timeout": 1.0})
    with pytest.raises(Exception, match=r"127\.0\.0\.1"):
        env.reset(seed=0)
    env.close()


def test_scr_backend_matches_embedded_sensors(scr_port):
    """The same scenario over SCR and in-process: the first observation agrees to SCR's 6 digits."""
    remote = TorcsEnv(
        task="pass_left", backend="scr", observe_image=False, backend_kwargs={"port": scr_port, "timeout": 30.0}
    )
    local = TorcsEnv(task="pass_left", observe_image=False)
    far, _ = remote.reset(seed=4)
    near, _ = local.reset(seed=4)
    np.testing.assert_allclose(far["sensors"], near["sensors"], rtol=1e-4, atol=1e-3)
    remote.close()
    local.close()


def test_sensor_vector_in_one_conversion_reads_as_field_by_field():
    """The one-pass conversion of a received state gives what field-by-field parsing gives, and a
    state with a short, a missing or a broken field takes the field-by-field path (zeros there)."""
    sim = Simulator(load_track("tl-street"))
    sim.reset(make_scenario("pass_left", 1))
    sim.step(CarControl(accel=0.5))
    fields = sim.sensors().as_message_fields()
    message = encode_fields(fields)
    np.testing.assert_array_equal(sensor_vector(read_state(message)), sensor_vector(parse_fields(message)))
    odd = encode_fields({**fields, "track": fields["track"][:5], "wheelSpinVel": [1.0, 2.0, 3.0, 4.0, 5.0]})
    odd = odd.replace(b"(focus", b"(fcs").replace(b"(rpm ", b"(rpm x")
    vector = sensor_vector(read_state(odd))
    np.testing.assert_array_equal(vector, sensor_vector(parse_fields(odd)))
    assert vector[SCR_FIELD_SLICES["track"]][5:].tolist() == [0.0] * 14
    assert vector[SCR_FIELD_SLICES["rpm"]].tolist() == [0.0]


@pytest.mark.parametrize("control_steps", [1, 5])
def test_scr_backend_ends_on_the_same_collision_as_the_embedded_one(scr_port, control_steps):
    """Full throttle into the slower car: over SCR (the held steps answered at once, their events
    read meanwhile) the episode ends at the same env step, with a car collision, as in-process."""
    ends = {}
    for backend, kwargs in (("embedded", {}), ("scr", {"port": scr_port, "timeout": 30.0})):
        env = TorcsEnv(
            task="pass_left",
            backend=backend,
            observe_image=False,
            control_steps_per_step=control_steps,
            backend_kwargs=kwargs,
        )
        env.reset(seed=4)
        for step in range(1, 400 // control_steps):
            _, _, terminated, _, info = env.step([0.0, 1.0, 0.0])
            if terminated:
                ends[backend] = (step, info["failures"], info["state"]["events"]["car_collision"])
                break
        env.close()
    assert ends["scr"] == ends["embedded"]
    assert ends["scr"][1:] == (["collision"], True)
