"""SCR codec: C++ number formatting, lenient parsing, actions, identification, vtorcs images."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from torcs_lerobot.scr.codec import (
    FALLBACK_ANGLES,
    decode_action,
    decode_image,
    encode_action,
    encode_fields,
    encode_init,
    first_numbers,
    format_number,
    message_text,
    parse_fields,
    parse_init,
    read_action,
    read_state,
    scan_fields,
    scan_groups,
)
from torcs_lerobot.scr.codec import _simple_fields as fast_path
from torcs_lerobot.sim import SNAKEOIL_ANGLES, CarControl, Simulator
from torcs_lerobot.tasks import make_scenario
from torcs_lerobot.tracks import load_track

# Expected strings printed by g++ 13 (`std::cout << double`) on this machine.
CPP_COUT = [
    (1e-05, "1e-05"),
    (-0.0, "-0"),
    (0.1, "0.1"),
    (123456789.0, "1.23457e+08"),
    (3.14159265, "3.14159"),
    (1.0, "1"),
    (100000.0, "100000"),
    (1e6, "1e+06"),
    (0.0001, "0.0001"),
    (999999.5, "1e+06"),
    (0.000123456789, "0.000123457"),
    (-1.5e-7, "-1.5e-07"),
    (2587.5, "2587.5"),
    (94.0, "94"),
    (1.0 / 3.0, "0.333333"),
]


@pytest.mark.parametrize(("value", "expected"), CPP_COUT)
def test_format_number_matches_cpp_ostream(value, expected):
    assert format_number(value) == expected


def test_format_number_of_integers_and_numpy_floats():
    assert format_number(-1) == "-1"
    assert format_number(np.float32(0.1)) == "0.1"
    assert format_number(np.float64(-0.98)) == "-0.98"


def test_encode_fields_exact_bytes_with_trailing_nul():
    message = encode_fields({"angle": [1e-05], "gear": 1, "track": [200.0, -0.0, 12.345678]})
    assert message == b"(angle 1e-05)(gear 1)(track 200 -0 12.3457)\0"


def test_parse_fields_any_order_strips_nul_and_ignores_garbage():
    fields = parse_fields(b"(speedX 3.5)(angle -0)junk(track 1 2 3)(bad x y)(trunc 1 2\0(after 1)")
    assert fields == {"speedX": [3.5], "angle": [-0.0], "track": [1.0, 2.0, 3.0]}
    assert math.copysign(1.0, fields["angle"][0]) == -1.0


def test_scan_fields_reports_problem_kinds():
    _, problems = scan_fields("(accel nan)(steer x)(9bad 1)tail(br")
    assert problems == {"non_finite", "bad_value", "bad_name", "garbage"}
    assert scan_fields("()( )(\t)") == ({}, {"bad_name"})
    assert scan_fields(b"(accel 1)(steer 0.5)") == ({"accel": [1.0], "steer": [0.5]}, set())


def test_parse_fields_first_occurrence_wins():
    assert parse_fields("(steer 0.1)(steer 0.9)") == {"steer": [0.1]}


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@given(
    st.dictionaries(
        st.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,12}", fullmatch=True),
        st.lists(finite, min_size=0, max_size=40),
        max_size=12,
    )
)
def test_fields_round_trip_to_six_significant_digits(fields):
    message = encode_fields(fields)
    parsed = parse_fields(message)
    assert fields == {} or fast_path(message_text(message)) is not None  # what we send takes the fast path
    assert parsed == {name: [float(format_number(v)) for v in values] for name, values in fields.items()}
    assert list(parsed) == list(fields)


def test_action_defaults_when_fields_are_missing():
    assert decode_action(b"") == CarControl(steer=0.0, accel=0.0, brake=0.0, gear=1, clutch=0.0, focus=0, meta=0)
    assert decode_action(b"(steer -0.25)").gear == 1


def test_action_any_order_and_types():
    control = decode_action(b"(meta 0)(focus -30)(clutch 0.5)(steer -0.25)(gear 3)(brake 0.1)(accel 0.75)\0")
    assert control == CarControl(steer=-0.25, accel=0.75, brake=0.1, gear=3, clutch=0.5, focus=-30, meta=0)
    assert isinstance(control.gear, int) and isinstance(control.focus, int) and isinstance(control.meta, int)


def test_action_round_trip():
    control = CarControl(steer=0.123456, accel=1.0, brake=0.0, gear=-1, clutch=0.25, focus=45, meta=1)
    assert decode_action(encode_action(control)) == control


def test_encode_action_leaves_out_automatic_gear_and_no_focus():
    message = encode_action(CarControl(steer=0.5, accel=1.0))
    assert message == b"(accel 1)(brake 0)(steer 0.5)(clutch 0)(meta 0)\0"
    assert decode_action(message).gear == 1


def test_read_action_clamps_and_drops_non_finite():
    reading = read_action(b"(accel 7)(steer -3)(gear 99)(brake nan)(clutch inf)")
    assert reading.control == CarControl(steer=-1.0, accel=1.0, brake=0.0, gear=6, clutch=0.0, focus=0, meta=0)
    assert {"out_of_range", "non_finite"} <= reading.problems


@pytest.mark.parametrize(
    "datagram", [b"", b"\xff\xfe\x00garbage", b"(foo 1)(bar 2)", b"(accel nan)", b"(accel", b"(accel one)"]
)
def test_read_action_without_usable_field_gives_none(datagram):
    reading = read_action(datagram)
    assert reading.control is None and "no_action_fields" in reading.problems


def test_init_round_trip_snakeoil_angles():
    message = encode_init(SNAKEOIL_ANGLES)
    assert message == b"SCR(init -45 -19 -12 -7 -4 -2.5 -1.7 -1 -0.5 0 0.5 1 1.7 2.5 4 7 12 19 45)"
    assert parse_init(message) == [float(a) for a in SNAKEOIL_ANGLES]
    assert parse_init(encode_init(SNAKEOIL_ANGLES, bot_id="SCR-VIS")) == [float(a) for a in SNAKEOIL_ANGLES]


@pytest.mark.parametrize(
    "datagram",
    [
        b"SCR",
        b"SCR(init 1 2 3)",
        b"SCRbot(init " + b"nan " * 19 + b")",
        b"SCR(init " + b"500 " * 19 + b")",
        b"SCR(init " + b"x " * 19 + b")",
    ],
)
def test_init_fallback_angles_when_19_floats_do_not_parse(datagram):
    assert parse_init(datagram) == list(FALLBACK_ANGLES)
    assert FALLBACK_ANGLES[0] == -90.0 and FALLBACK_ANGLES[9] == 0.0 and FALLBACK_ANGLES[-1] == 90.0


def test_parse_init_rejects_non_identification():
    assert parse_init(b"(accel 1)") is None
    assert parse_init(b" SCR(init 0)") is None


def test_encode_init_rejects_bad_input():
    with pytest.raises(ValueError, match="19 angles"):
        encode_init([0.0] * 18)
    with pytest.raises(ValueError, match="start"):
        encode_init(SNAKEOIL_ANGLES, bot_id="bot")


def test_decode_image_flips_bottom_up_rows():
    rows = np.arange(64, dtype=np.uint8)[:, None, None] * np.ones((64, 64, 3), dtype=np.uint8)  # row r has value r
    values = rows.reshape(-1).tolist()  # as vtorcs sends: first row is the bottom of the picture
    image = decode_image(values)
    assert image.shape == (64, 64, 3) and image.dtype == np.uint8
    assert image[0, 0, 0] == 63 and image[-1, 0, 0] == 0
    with pytest.raises(ValueError, match="12288"):
        decode_image([0] * 100)


hostile_text = st.lists(
    st.one_of(
        st.sampled_from(
            [
                "(",
                ")",
                " ",
                "\0",
                "accel",
                "gear",
                "init",
                "SCR",
                "nan",
                "-inf",
                "1e400",
                "1e-05",
                "-0",
                "0x1",
                "1_0",
                "\t",
                "é",
            ]
        ),
        st.text(max_size=6),
    ),
    max_size=30,
).map("".join)


@given(st.one_of(st.binary(max_size=400), hostile_text.map(lambda text: text.encode("utf-8", "surrogatepass"))))
def test_decoders_never_raise_on_hostile_input(data):
    reading = read_action(data)
    if reading.control is not None:
        control = reading.control
        assert 0 <= control.accel <= 1 and 0 <= control.brake <= 1 and -1 <= control.steer <= 1
        assert -1 <= control.gear <= 6 and all(math.isfinite(v) for v in (control.accel, control.steer, control.clutch))
    angles = parse_init(b"SCR" + data)
    assert len(angles) == 19 and all(math.isfinite(a) and abs(a) <= 180 for a in angles)


# -- the fast path (well-formed messages) must read exactly what the general parser reads ----------

# A state as the original scr_server writes it (TORCS during the countdown: negative curLapTime,
# focus -1, racePos 1), and vtorcs-style spacing quirks the general parser tolerates.
TORCS_STATE = (
    b"(angle 0.00325284)(curLapTime -0.982)(damage 0)(distFromStart 2579.85)(distRaced 0)(fuel 94)(gear 0)"
    b"(lastLapTime 0)(opponents" + b" 200" * 36 + b")(racePos 1)(rpm 942.478)(speedX -0.000236935)"
    b"(speedY 0.0100536)(speedZ -0.0164291)(track 7.33318 7.6172 8.21574 9.27876 10.7546 12.1006 13.1584 "
    b"14.6227 15.8718 17.4934 19.6066 22.5546 27.3316 34.6913 48.1307 86.3416 200 18.2034 8.02085)"
    b"(trackPos -0.333363)(wheelSpinVel 0 0 0 0)(z 0.345255)(focus -1 -1 -1 -1 -1)\0"
)
QUIRKY = [
    b"(speedX  3.5)(angle 0)",
    b"(speedX 3.5 )(angle 0)",
    b" (speedX 3.5)",
    b"(speedX 3.5)\n",
    b"(speedX\t3.5)",
    b"(a 1)(a 2)",
    b"(a x)(a 2)",
    b"(a 1)()(b 2)",
    b"(a 1)x(b 2)",
    b"((a 1))",
    b"(a 1))((b 2)",
    b"(1a 2)",
    b"(a nan)(b -inf)(c 1e400)",
    b"(a 1_0)",
    b"(a 0x1)",
    b"(\xe9 1)",
    b"(a\xa02)",
    b"(a 1)(b",
    b"a 1)",
    b"",
    b"(a)",
    b"(inf 1)",
    b"(a 1)\0(b 2)",
]


def _same_as_general_parser(data: bytes | str) -> None:
    general_fields, general_problems = scan_groups(message_text(data))
    fields, problems = scan_fields(data)
    assert repr(fields) == repr(general_fields)  # repr: nan and the sign of zero count, and the order
    assert problems == general_problems
    assert repr(parse_fields(data)) == repr(general_fields)
    for name in ["accel", "steer", "track", "a", "b", "inf", "x", "nope", *general_fields]:  # lazily, field by field
        state = read_state(data)
        assert (name in state) == (name in general_fields)
        assert repr(state.get(name)) == repr(general_fields.get(name))
    state = read_state(data)
    assert bool(state) == bool(general_fields)
    assert repr(dict(state)) == repr(general_fields) and len(state) == len(general_fields)


def _server_state() -> bytes:
    scenario = make_scenario("lap", 0)
    simulator = Simulator(load_track(scenario.track))
    simulator.reset(scenario)
    fields = simulator.sensors().as_message_fields()
    fields["poses"] = simulator.car_poses().ravel().tolist()
    return encode_fields(fields)


@pytest.mark.parametrize("datagram", [TORCS_STATE, *QUIRKY])
def test_fast_path_reads_recorded_and_quirky_messages_like_the_general_parser(datagram):
    _same_as_general_parser(datagram)


def test_fast_path_reads_our_server_state_like_the_general_parser():
    state = _server_state()
    _same_as_general_parser(state)
    assert type(read_state(state)).__name__ == "LazyFields"  # what servers send is converted lazily
    assert fast_path(message_text(state)) is not None and fast_path(message_text(TORCS_STATE)) is not None
    assert len(parse_fields(state)["track"]) == 19 and len(parse_fields(TORCS_STATE)["opponents"]) == 36


group_names = st.sampled_from(["accel", "steer", "track", "inf", "nan", "_x", "1a", "a-b", "", "é", "a b"])
group_tokens = st.lists(
    st.one_of(
        st.sampled_from(
            ["1", "-0", "1e-05", "nan", "-inf", "1e400", "1_0", "0x1", "x", "", " ", "\t", "\xa0", "(", ")"]
        ),
        finite.map(format_number),
    ),
    max_size=6,
)
groups = st.tuples(group_names, group_tokens).map(lambda group: "(" + " ".join([group[0], *group[1]]) + ")")


@given(
    st.one_of(
        st.lists(groups, max_size=8).map("".join),
        hostile_text,
        st.binary(max_size=200).map(lambda data: data.decode("latin-1")),
    )
)
def test_fast_path_agrees_with_the_general_parser_on_any_text(text):
    _same_as_general_parser(text)
    _same_as_general_parser(text.encode("latin-1", "replace"))


@given(
    st.dictionaries(
        st.sampled_from(["gear", "gearX", "rpm", "speed", "speedX", "track", "angle"]),
        st.lists(finite, min_size=1, max_size=4),
        min_size=1,
    )
)
def test_first_numbers_read_what_read_state_reads(fields):
    """What the client's gearbox reads before converting a state: names that prefix others included."""
    text = message_text(encode_fields(fields))
    assert first_numbers(text, list(fields)) == [read_state(text)[name][0] for name in fields]
    assert first_numbers(text, [*fields, "nope"]) is None


def test_first_numbers_of_real_states_and_broken_groups():
    gearbox = ("gear", "rpm", "speedX")
    for state in (message_text(TORCS_STATE), message_text(_server_state())):
        assert first_numbers(state, gearbox) == [read_state(state)[name][0] for name in gearbox]
    assert first_numbers("(gear x)(rpm 1)(speedX 2)", gearbox) is None  # read_state decides: the group is skipped
    assert first_numbers("(gear)(rpm 1)(speedX 2)", gearbox) is None
