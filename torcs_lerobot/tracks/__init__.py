"""TORCS tracks: XML parsing, sampled geometry with fast numba queries, corners, and our shipped tracks."""

from torcs_lerobot.tracks.corners import Corner, find_corners, longest_straight, next_corner, straight_before
from torcs_lerobot.tracks.geometry import TrackGeometry
from torcs_lerobot.tracks.loading import available_tracks, load_track, parse_track_xml

__all__ = [
    "Corner",
    "TrackGeometry",
    "available_tracks",
    "find_corners",
    "load_track",
    "longest_straight",
    "next_corner",
    "parse_track_xml",
    "straight_before",
]
