"""Text codec of the SCR protocol: state, action and init messages.

Messages are concatenated `(name v1 v2 ...)` groups. Numbers are written the way C++ `std::ostream`
writes a double by default (`%g`, 6 significant digits), so our servers are byte-compatible with
the original `scr_server`. Parsing is lenient, like the original parser: fields may come in any
order, unknown fields are ignored and broken groups are skipped. `scan_fields` and `read_action`
also say what was wrong, for servers that count malformed datagrams.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from torcs_lerobot.sim import CarControl

IDENTIFIED = "***identified***"
RESTART = "***restart***"
SHUTDOWN = "***shutdown***"

INIT_PREFIX = b"SCR"
N_TRACK_ANGLES = 19
# The original server's angles when the 19 init floats do not parse: -90, -80, ..., 90 degrees.
FALLBACK_ANGLES: tuple[float, ...] = tuple(-90.0 + 10.0 * i for i in range(N_TRACK_ANGLES))

ACTION_FIELDS = ("accel", "brake", "gear", "steer", "clutch", "focus", "meta")
# Valid range of each action field; the physics clamps to these anyway.
ACTION_RANGES: dict[str, tuple[float, float]] = {
    "accel": (0.0, 1.0),
    "brake": (0.0, 1.0),
    "gear": (-1.0, 6.0),
    "steer": (-1.0, 1.0),
    "clutch": (0.0, 1.0),
    "focus": (-180.0, 180.0),
    "meta": (0.0, 1.0),
}

VISION_SIZE = 64  # vtorcs's `img` field: a 64x64 RGB frame, rows bottom-up

_GROUP = re.compile(r"\(([^()]*)\)")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def format_number(value: float) -> str:
    """A number as C++ `std::cout << double` writes it: `%g`, 6 significant digits (`1e-05`, `-0`)."""
    return format(value, "g")


def encode_fields(fields: Mapping[str, Sequence[float] | float]) -> bytes:
    """`(name v1 v2 ...)` groups in the mapping's order, as a C string (with its trailing NUL)."""
    groups = []
    for name, values in fields.items():
        if isinstance(values, (int, float, np.number)):
            values = (values,)
        # One C-level %-format per group: 2x faster than formatting value by value.
        groups.append("(%s%s)" % (name, (" %g" * len(values)) % tuple(values)))  # noqa: UP031
    return ("".join(groups) + "\0").encode("ascii")


def message_text(data: bytes | str) -> str:
    """A datagram as text: everything before the first NUL (servers send C strings)."""
    if isinstance(data, bytes):
        data = data.decode("latin-1")
    return data.split("\0", 1)[0]


def scan_fields(data: bytes | str) -> tuple[dict[str, list[float]], set[str]]:
    """Parse every well-formed group, any order; also return the kinds of problems seen.

    Problems: "garbage" (text outside groups, e.g. a truncated group), "bad_name", "bad_value"
    (a token that is not a number; the group is skipped), "non_finite" (nan/inf values, kept).
    The first occurrence of a repeated name wins, as in the original parser.
    """
    text = message_text(data)
    fields = _simple_fields(text)
    if fields is None:
        return scan_groups(text)
    finite = all(map(math.isfinite, itertools.chain.from_iterable(fields.values())))
    return fields, set() if finite else {"non_finite"}


def parse_fields(data: bytes | str) -> dict[str, list[float]]:
    """`(name v1 v2 ...)` groups -> {name: values}; any order, garbage ignored."""
    text = message_text(data)
    fields = _simple_fields(text)
    return fields if fields is not None else scan_groups(text)[0]


def first_numbers(text: str, names: Sequence[str]) -> list[float] | None:
    """The first number of each named group, read straight from a state's text without converting the
    rest: a client shifting gears before it answers (`ScrClient.answer_next`). On what servers send,
    the numbers `read_state` reads; None when a group is missing or its numbers do not parse (then
    `read_state` decides)."""
    firsts = []
    for name in names:
        start = text.find("(" + name + " ")
        if start < 0:
            return None
        end = text.find(")", start)
        if end < 0:
            return None
        try:
            numbers = list(map(float, text[start + len(name) + 2 : end].split()))
        except ValueError:
            return None
        if not numbers:
            return None
        firsts.append(numbers[0])
    return firsts


class LazyFields(Mapping[str, list[float]]):
    """A state message's fields, each converted to floats on first access: a client reads a few
    fields of most states (a 10 Hz env step looks at all of them once in five control steps), and
    the conversion is most of the parsing. Reads exactly as `parse_fields`: a group whose numbers do
    not parse is absent. Built by `read_state` only for messages without repeated names, so the
    order of the fields is that of the groups."""

    def __init__(self, groups: list[str], layout: dict[str, int]) -> None:
        self._groups = groups  # each group's text between its parentheses, "name v1 v2 ..."
        self._layout = layout  # name -> its group's position (in group order); the name is followed by a space
        self._values: dict[str, list[float] | None] = {}

    def _value(self, name: str) -> list[float] | None:
        values = self._values
        if name not in values:
            position = self._layout.get(name)
            try:  # the group's numbers: its text after the name and its space
                values[name] = None if position is None else list(map(float, self._groups[position].split()[1:]))
            except ValueError:
                values[name] = None  # as scan_groups: a group with a bad value is skipped
        return values[name]

    def __getitem__(self, name: str) -> list[float]:
        value = self._value(name)
        if value is None:
            raise KeyError(name)
        return value

    def get(self, name: str, default: Any = None) -> Any:
        """As `Mapping.get`, without its KeyError round trip (the sensor vector reads every field)."""
        value = self._value(name)
        return default if value is None else value

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and self._value(name) is not None

    def concatenated(self, layout: Sequence[tuple[str, int]]) -> list[float] | None:
        """The values of the fields `layout` names, each of exactly its size, one after the other,
        in one conversion (a full sensor vector costs a third of field by field); None when a field
        is missing, of another size or does not parse, for the caller's field by field path."""
        groups, positions = self._groups, self._layout
        try:
            tokens = [groups[positions[name]].split() for name, _ in layout]  # each the name, then its numbers
            if list(map(len, tokens)) != [size + 1 for _, size in layout]:
                return None
            return [float(number) for group in tokens for number in group[1:]]
        except (KeyError, ValueError):
            return None

    def __iter__(self) -> Iterator[str]:
        return (name for name in self._layout if self._value(name) is not None)

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def __bool__(self) -> bool:
        return any(map(self.__contains__, self._layout))  # stops at the first field that parses

    def __repr__(self) -> str:
        return f"LazyFields({dict(self)!r})"


@dataclass(frozen=True)
class _Layout:
    """The group names of a state message, checked once: a server sends the same groups in every
    state, so a message whose groups start with the same `name ` prefixes needs no name checks."""

    prefixes: tuple[str, ...]  # "angle ", "curLapTime ", ...
    positions: dict[str, int]  # name -> its group's position


_last_layout: _Layout | None = None  # that of the last state read (one value: replacing it is atomic)


def _layout_of(groups: list[str]) -> _Layout | None:
    """The layout of these groups, None unless every name is valid, distinct and followed by a space."""
    positions: dict[str, int] = {}
    for position, group in enumerate(groups):
        name, space, _ = group.partition(" ")
        if not (space and name.isascii() and name.isidentifier()) or name in positions:
            return None
        positions[name] = position
    return _Layout(tuple(name + " " for name in positions), positions)


def read_state(data: bytes | str) -> Mapping[str, list[float]]:
    """`parse_fields` for clients: the same fields, converted lazily (`LazyFields`) when the message
    is well formed (the fast path's test) with distinct names, each followed by a space (what
    servers send), else parsed at once."""
    global _last_layout
    text = message_text(data)
    if text.startswith("(") and text.endswith(")"):
        groups = text[1:-1].split(")(")
        if text.count("(") == len(groups) == text.count(")"):
            layout = _last_layout
            if (
                layout is None
                or len(layout.prefixes) != len(groups)
                or not all(map(str.startswith, groups, layout.prefixes))
            ):
                layout = _layout_of(groups)
            if layout is not None:
                _last_layout = layout
                return LazyFields(groups, layout.positions)
    return parse_fields(text)


def scan_groups(text: str) -> tuple[dict[str, list[float]], set[str]]:
    """The general parser behind `scan_fields`: any text, group by group (the reference the fast
    path must agree with)."""
    fields: dict[str, list[float]] = {}
    problems: set[str] = set()
    if _GROUP.sub("", text).strip():
        problems.add("garbage")
    for match in _GROUP.finditer(text):
        name, *tokens = match.group(1).split() or [""]
        if not _NAME.match(name):
            problems.add("bad_name")
            continue
        try:
            values = [float(token) for token in tokens]
        except ValueError:
            problems.add("bad_value")
            continue
        if not all(math.isfinite(v) for v in values):
            problems.add("non_finite")
        fields.setdefault(name, values)
    return fields, problems


def _simple_fields(text: str) -> dict[str, list[float]] | None:
    """The fast path for what servers and clients actually send: `(name v ...)(name v ...)` with
    nothing between or around the groups, valid and distinct names, numbers only. None for anything else, which
    `scan_groups` then reads; for the messages taken here both give the same fields.

    As many `(` and `)` as parts proves that the parts are exactly `scan_groups`'s groups."""
    if not (text.startswith("(") and text.endswith(")")):
        return None
    parts = text[1:-1].split(")(")
    if text.count("(") != len(parts) or text.count(")") != len(parts):
        return None
    fields: dict[str, list[float]] = {}
    try:
        for part in parts:
            name, _, numbers = part.partition(" ")  # a name ending in other whitespace fails the next check
            if not (name.isascii() and name.isidentifier()) or name in fields:  # for ASCII exactly _NAME
                return None  # repeated names too: the general parser also reports problems in later groups
            fields[name] = list(map(float, numbers.split()))
    except ValueError:  # a token that is not a number
        return None
    return fields


def encode_action(control: CarControl) -> bytes:
    """An action message; `gear=None` / `focus=None` are left out (the server's defaults apply)."""
    fields: dict[str, float] = {
        "accel": control.accel,
        "brake": control.brake,
        "gear": control.gear,
        "steer": control.steer,
        "clutch": control.clutch,
        "focus": control.focus,
        "meta": control.meta,
    }
    return encode_fields({name: value for name, value in fields.items() if value is not None})


@dataclass
class ActionReading:
    """What a server got out of one datagram: the action (None if it holds no usable action field)
    and the kinds of problems found (for counting and logging)."""

    control: CarControl | None
    problems: set[str]


def read_action(data: bytes | str) -> ActionReading:
    """Lenient action decoding: missing fields take the SCR defaults (0, gear 1), non-finite or
    non-numeric fields are dropped, out-of-range values are clamped to the protocol's ranges."""
    fields, problems = scan_fields(data)
    values: dict[str, float] = {}
    for name in ACTION_FIELDS:
        if name not in fields or not fields[name]:
            continue
        value = fields[name][0]
        if not math.isfinite(value):
            continue
        low, high = ACTION_RANGES[name]
        if not low <= value <= high:
            problems.add("out_of_range")
            value = min(max(value, low), high)
        values[name] = value
    if not values:
        problems.add("no_action_fields")
        return ActionReading(None, problems)
    control = CarControl(
        steer=values.get("steer", 0.0),
        accel=values.get("accel", 0.0),
        brake=values.get("brake", 0.0),
        gear=int(values.get("gear", 1.0)),
        clutch=values.get("clutch", 0.0),
        focus=int(values.get("focus", 0.0)),
        meta=int(values.get("meta", 0.0)),
    )
    return ActionReading(control, problems)


def decode_action(data: bytes | str) -> CarControl:
    """An action message -> CarControl with the SCR defaults (all 0, gear 1) for missing fields."""
    control = read_action(data).control
    return control if control is not None else CarControl(gear=1, focus=0)


def encode_init(angles: Sequence[float], bot_id: str = "SCR") -> bytes:
    """The identification `SCR(init a1 ... a19)`: the 19 rangefinder angles in degrees."""
    if len(angles) != N_TRACK_ANGLES:
        raise ValueError(f"track_angles: expected {N_TRACK_ANGLES} angles in degrees, got {len(angles)}")
    if not bot_id.startswith("SCR"):
        raise ValueError(f"bot_id {bot_id!r}: SCR servers only answer ids starting with 'SCR' (e.g. 'SCR')")
    return (bot_id + "(init " + " ".join(map(format_number, angles)) + ")").encode("ascii")


def is_identification(data: bytes) -> bool:
    """The original server treats any datagram starting with `SCR` as an identification."""
    return data.startswith(INIT_PREFIX)


def parse_init(data: bytes | str) -> list[float] | None:
    """The 19 angles of an identification; None if it is not one. When 19 finite floats in
    [-180, 180] do not parse, the original server's fallback -90 + 10*i applies."""
    raw = data.encode("latin-1") if isinstance(data, str) else data
    if not is_identification(raw):
        return None
    values = parse_fields(raw).get("init", [])[:N_TRACK_ANGLES]
    if len(values) == N_TRACK_ANGLES and all(math.isfinite(v) and abs(v) <= 180.0 for v in values):
        return values
    return list(FALLBACK_ANGLES)


def decode_image(values: Sequence[float], size: int = VISION_SIZE) -> np.ndarray:
    """vtorcs's `img` field (size*size*3 integers, rows bottom-up) -> (size, size, 3) uint8, top row first."""
    pixels = np.asarray(values, dtype=np.float64)
    if pixels.size != size * size * 3:
        raise ValueError(
            f"img field: expected {size * size * 3} values for a {size}x{size} RGB frame, got {pixels.size}"
        )
    image = np.clip(pixels, 0, 255).astype(np.uint8).reshape(size, size, 3)
    return np.ascontiguousarray(image[::-1])
