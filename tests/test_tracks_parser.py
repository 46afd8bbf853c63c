"""TORCS track XML parsing: units, spirals, profile steps, v3 keys, entities, and the 38 TORCS tracks."""

import math
from pathlib import Path

import numpy as np
import pytest

from torcs_lerobot.tracks import load_track, parse_track_xml
from torcs_lerobot.tracks.layout import build_layout
from torcs_lerobot.tracks.params import read_params

TORCS_TRACKS_DIR = Path("/usr/share/games/torcs/tracks")

# TORCS 1.3.7's own lengths (docs/tracks.md, from torcs-data), m.
TORCS_LENGTHS = {
    "road/aalborg": 2587.5,
    "road/alpine-1": 6355.6,
    "road/alpine-2": 3773.6,
    "road/brondehach": 3919.3,
    "road/corkscrew": 3608.5,
    "road/e-track-1": 3243.6,
    "road/e-track-2": 5380.5,
    "road/e-track-3": 4208.4,
    "road/e-track-4": 7041.7,
    "road/e-track-6": 4441.3,
    "road/eroad": 3260.4,
    "road/forza": 5784.1,
    "road/g-track-1": 2057.6,
    "road/g-track-2": 3185.8,
    "road/g-track-3": 2843.1,
    "road/ole-road-1": 6282.8,
    "road/ruudskogen": 3274.2,
    "road/spring": 22129.8,
    "road/street-1": 3823.0,
    "road/wheel-1": 4328.5,
    "road/wheel-2": 6205.5,
    "oval/a-speedway": 1908.3,
    "oval/b-speedway": 3999.1,
    "oval/c-speedway": 3294.4,
    "oval/d-speedway": 3427.4,
    "oval/e-speedway": 4103.8,
    "oval/e-track-5": 1621.7,
    "oval/f-speedway": 3703.8,
    "oval/g-speedway": 2977.6,
    "oval/michigan": 2311.8,
    "dirt/dirt-1": 1072.9,
    "dirt/dirt-2": 1760.9,
    "dirt/dirt-3": 2205.9,
    "dirt/dirt-4": 3260.4,
    "dirt/dirt-5": 1072.9,
    "dirt/dirt-6": 3147.5,
    "dirt/mixed-1": 1014.2,
    "dirt/mixed-2": 1412.9,
}
needs_torcs_data = pytest.mark.skipif(
    not TORCS_TRACKS_DIR.is_dir(), reason=f"torcs-data not installed ({TORCS_TRACKS_DIR} missing)"
)


def write_track(
    path: Path, segments: str, main_extra: str = "", version: int = 4, prolog: str = "", surfaces: str = ""
) -> Path:
    path.write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
{prolog}
<params name="test" type="trackdef" mode="mw">
  <section name="Surfaces">{surfaces}</section>
  <section name="Header"><attstr name="category" val="road"/><attnum name="version" val="{version}"/></section>
  <section name="Main Track">
    <attnum name="width" unit="m" val="10"/>
    <attstr name="surface" val="asphalt"/>
    {main_extra}
    <section name="{"Track Segments" if version >= 4 else "segments"}">{segments}</section>
  </section>
</params>""")
    return path


def test_units_are_converted_to_si(tmp_path):
    segments = """
      <section name="a"><attstr name="type" val="str"/><attnum name="lg" unit="ft" val="1000"/></section>
      <section name="b"><attstr name="type" val="lft"/><attnum name="radius" val="20"/>
        <attnum name="arc" val="1.5"/></section>
      <section name="c"><attstr name="type" val="rgt"/><attnum name="radius" unit="m" val="30"/>
        <attnum name="arc" unit="deg" val="45"/><attnum name="grade" unit="%" val="5"/></section>"""
    layout = build_layout(read_params(write_track(tmp_path / "t.xml", segments)), "t")
    assert layout.total_length == pytest.approx(304.801 + 20 * 1.5 + 30 * math.pi / 4)  # arc 1.5 is rad
    _, _, heading = layout.end_pose()
    assert heading == pytest.approx(1.5 - math.pi / 4)
    assert layout.z1[-1] - layout.z0[0] == pytest.approx(0.05 * 30 * math.pi / 4)  # 5 % grade on "c"


def test_profile_steps_split_segments(tmp_path):
    segments = """
      <section name="a"><attstr name="type" val="str"/><attnum name="lg" val="100"/></section>
      <section name="b"><attstr name="type" val="str"/><attnum name="lg" val="100"/>
        <attnum name="profil steps" val="3"/></section>
      <section name="c"><attstr name="type" val="str"/><attnum name="lg" val="100"/>
        <attstr name="profil" val="linear"/></section>
      <section name="d"><attstr name="type" val="str"/><attnum name="lg" val="100"/>
        <attnum name="profil steps length" val="50"/></section>"""
    main = '<attnum name="profil steps length" val="15"/>'
    layout = build_layout(read_params(write_track(tmp_path / "t.xml", segments, main)), "t")
    # int(100 / 15) + 1 = 7, then 3, then 1 (linear), then int(100 / 50) + 1 = 3
    assert len(layout.length) == 7 + 3 + 1 + 3
    assert layout.length[:7] == pytest.approx([100 / 7] * 7)


def test_spiral_turns_follow_torcs_rule(tmp_path):
    segments = """
      <section name="a"><attstr name="type" val="lft"/><attnum name="radius" val="100"/>
        <attnum name="end radius" val="50"/><attnum name="arc" unit="deg" val="90"/>
        <attnum name="profil steps" val="5"/></section>"""
    layout = build_layout(read_params(write_track(tmp_path / "t.xml", segments)), "t")
    radii = np.array([100.0, 87.5, 75.0, 62.5, 50.0])  # radius changes by (50 - 100) / (5 - 1)
    step = 75.0 * math.pi / 2 / 5
    step *= (math.pi / 2) / np.sum(step / radii)  # rescaled so the arcs sum to 90 deg
    assert 1 / layout.curvature == pytest.approx(radii)
    assert layout.length == pytest.approx([step] * 5)
    assert layout.end_pose()[2] == pytest.approx(math.pi / 2)


def test_version_3_flat_side_keys(tmp_path):
    main = """<attnum name="lside width" val="5"/><attstr name="lside surface" val="sand"/>
              <attnum name="rside width" val="3"/><attstr name="rside surface" val="grass"/>"""
    segments = """
      <section name="a"><attstr name="type" val="str"/><attnum name="lg" val="100"/></section>
      <section name="b"><attstr name="type" val="str"/><attnum name="lg" val="100"/>
        <attnum name="rside end width" val="7"/></section>"""
    surfaces = """<section name="List">
      <section name="sand"><attnum name="friction" val="0.6"/></section>
      <section name="grass"><attnum name="friction" val="0.4"/></section></section>"""
    track = parse_track_xml(write_track(tmp_path / "t.xml", segments, main, version=3, surfaces=surfaces))
    assert np.all(track.left_side_width == 5.0) and np.all(track.left_side_friction == 0.6)
    assert np.all(track.right_side_width[track.s < 100] == 3.0)
    assert track.right_side_width[-1] == pytest.approx(7.0, abs=0.05)  # ramps over segment b
    assert np.all(track.right_side_friction == 0.4)
    assert track.y[0] == pytest.approx(5.0 + 7.0)  # shifted by the right side at its widest: y_min = -7


def test_version_4_sides_and_borders_shift_the_frame(tmp_path):
    main = """<section name="Right Side"><attnum name="width" val="4"/></section>
              <section name="Right Border"><attnum name="width" val="1"/></section>
              <section name="Left Side"><attnum name="width" val="2"/></section>"""
    segments = """
      <section name="a"><attstr name="type" val="str"/><attnum name="lg" val="100"/></section>
      <section name="b"><attstr name="type" val="rgt"/><attnum name="radius" val="50"/>
        <attnum name="arc" unit="deg" val="180"/>
        <section name="Left Side"><attnum name="end width" val="6"/></section></section>"""
    track = parse_track_xml(write_track(tmp_path / "t.xml", segments, main))
    assert track.right_side_width[0] == pytest.approx(5.0)  # border + side
    assert track.left_side_width[-1] == pytest.approx(6.0, abs=0.1)
    # lowest point: bottom of the right-hand half circle, outer (left) side at its max width 6
    # centre y = 5 - 50, minus (50 + 5 + 6) -> y_min = -106; start centreline at y = 5 before the shift
    assert track.y[0] == pytest.approx(5.0 + 106.0, abs=1e-6)
    assert track.x[0] == pytest.approx(0.0)  # nothing lies behind the start line
    assert track.surface_friction == pytest.approx(0.8)  # undefined surface: TORCS's default


def test_external_entities_are_inlined_or_stripped(tmp_path):
    (tmp_path / "surf.xml").write_text(
        '<?xml version="1.0"?>\n<section name="asphalt"><attnum name="friction" val="1.3"/></section>'
    )
    prolog = """<!DOCTYPE params SYSTEM "params.dtd" [
<!ENTITY default-surfaces SYSTEM "surf.xml">
<!ENTITY default-objects SYSTEM "missing.xml">
]>"""
    segments = '<section name="a"><attstr name="type" val="str"/><attnum name="lg" val="100"/></section>'
    path = write_track(
        tmp_path / "t.xml", segments, prolog=prolog, surfaces="&default-surfaces; &default-objects; &undeclared;"
    )
    assert parse_track_xml(path).surface_friction == pytest.approx(1.3)


def test_repeated_attribute_keeps_the_first_value(tmp_path):
    segments = """<section name="a"><attstr name="type" val="str"/><attnum name="lg" val="100"/>
      <attnum name="lg" val="300"/></section>"""
    assert parse_track_xml(write_track(tmp_path / "t.xml", segments)).length == pytest.approx(100.0)


def test_bad_input_names_the_problem(tmp_path):
    bad = write_track(tmp_path / "bad.xml", '<section name="a"><attstr name="type" val="zigzag"/></section>')
    with pytest.raises(ValueError, match="zigzag"):
        parse_track_xml(bad)
    (tmp_path / "junk.xml").write_text("not xml")
    with pytest.raises(ValueError, match="junk.xml"):
        parse_track_xml(tmp_path / "junk.xml")
    with pytest.raises(ValueError, match="does not exist"):
        load_track(str(tmp_path / "absent.xml"))


@needs_torcs_data
@pytest.mark.parametrize("name", sorted(TORCS_LENGTHS))
def test_torcs_track_parses_with_torcs_length(name):
    track = load_track(name)
    assert track.length == pytest.approx(TORCS_LENGTHS[name], abs=0.5)
    layout = build_layout(read_params(TORCS_TRACKS_DIR / name / f"{name.split('/')[1]}.xml"), name)
    x_end, y_end, _ = layout.end_pose()
    assert math.hypot(x_end - layout.x0[0], y_end - layout.y0[0]) < 0.5  # TORCS's tracks close too
    assert track.x.min() > 0 and track.y.min() > 0 and track.z.min() >= -1e-9


@needs_torcs_data
def test_queries_on_a_torcs_track_with_spirals_and_elevation():
    track = load_track("road/alpine-1")
    assert np.ptp(track.z) > 10.0
    rng = np.random.default_rng(1)
    for s, lateral in zip(rng.uniform(0, track.length, 200), rng.uniform(-4.0, 4.0, 200)):
        x, y, _ = track.to_world(s, lateral)
        s_found, lat_found, _ = track.locate(x, y)
        assert abs((s_found - s + track.length / 2) % track.length - track.length / 2) < 1e-6
        assert lat_found == pytest.approx(lateral, abs=1e-6)
        left, right = track.ray_distances(x, y, track.heading_at(s) + np.array([math.pi / 2, -math.pi / 2]))
        assert left + right == pytest.approx(track.width, abs=0.05)


# Centreline points of TORCS 1.3.7's own track loader (track.so's TrackBuildv1, segment vertices
# averaged across the track): (s, x, y, z) at the start line and at a segment start mid-lap.
TORCS_POINTS = {
    "road/g-track-1": [(0.0, 89.176, 13.780, 2.380), (1030.555, 655.124, 554.438, 3.894)],
    "road/alpine-1": [(0.0, 437.550, 660.263, 0.0), (3176.132, 192.129, 86.968, 103.057)],
    "road/forza": [(0.0, 627.645, 1169.466, 3.529), (2893.275, 1898.613, 177.774, 17.104)],
    "road/e-track-1": [(0.0, 439.307, 16.155, 0.760), (1618.686, 469.434, 385.963, 13.072)],
    "oval/michigan": [(0.0, 492.625, 9.002, 0.762), (1162.947, 485.568, 419.384, 0.0)],
    "dirt/mixed-2": [(0.0, 145.109, 124.858, 0.637), (705.311, 147.697, 28.276, 0.637)],
    # "curve 5" repeats "profil end tangent": TORCS keeps the first value
    "road/ruudskogen": [(0.0, 334.890, 412.328, 16.840), (411.674, 580.428, 500.676, 18.264)],
    # v3 file: TORCS's offset includes the mirrored right-side points of its right turns
    "dirt/dirt-4": [(0.0, 590.981, 783.117, 7.769), (1630.669, 461.493, 1398.883, 10.511)],
}


@needs_torcs_data
@pytest.mark.parametrize("name", sorted(TORCS_POINTS))
def test_world_frame_matches_torcs_loader(name):
    track = load_track(name)
    for s, x, y, z in TORCS_POINTS[name]:
        x_ours, y_ours, _ = track.to_world(s, 0.0)
        assert math.hypot(x_ours - x, y_ours - y) < 0.05
        assert track.z_at(s) == pytest.approx(z, abs=0.05)
