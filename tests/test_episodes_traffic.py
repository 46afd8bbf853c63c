"""TrafficTracker: a whole episode tracked in one pass (the judge's way) is exactly the episode
tracked view by view (the experts' way), and both agree with the track's own `locate`."""

import dataclasses

import numpy as np
import pytest

from torcs_lerobot.episodes.traffic import KMH, TrafficTracker, wrap_distance
from torcs_lerobot.experts import make_expert
from torcs_lerobot.experts.rollout import drive_episode, frame_env
from torcs_lerobot.tasks import make_scenario

FIELDS = ("time", "s", "lateral", "speed", "angle", "length", "width")


def _episode_views(task: str, seed: int, frames: int) -> list:
    expert = make_expert("scripted", task)
    return drive_episode(expert, frame_env(task), make_scenario(task, seed), frames, seed=seed).views


@pytest.fixture(scope="module", params=["pass_left", "traffic"])
def views(request):
    """A scripted episode's views, with one view given twice (act and label both look at it) and the
    last ones holding fewer cars (the tracker starts those cars' counts again)."""
    views = _episode_views(request.param, seed=3, frames=60)
    fewer = [dataclasses.replace(view, poses=view.poses[:1], dims=view.dims[:1]) for view in views[50:]]
    return [*views[:20], views[19], *views[20:50], *fewer]


def _same(a, b) -> bool:
    return all(np.array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f)), equal_nan=True) for f in FIELDS)


def test_a_whole_episode_in_one_pass_is_the_episode_view_by_view(views):
    at_once = TrafficTracker(views[0].track).update_many(views)
    one_by_one_tracker = TrafficTracker(views[0].track)
    one_by_one = [one_by_one_tracker.update(view) for view in views]
    assert len(at_once) == len(views)
    mismatched = [i for i, (a, b) in enumerate(zip(at_once, one_by_one)) if not _same(a, b)]
    assert mismatched == []
    assert at_once[20] is at_once[19]  # the same view again: the same Traffic
    # and in pieces: a run, then the rest, continues where the first left off
    split = TrafficTracker(views[0].track)
    pieces = split.update_many(views[:7]) + split.update_many(views[7:])
    assert all(_same(a, b) for a, b in zip(pieces, one_by_one))


def test_tracked_distances_speeds_and_offsets_are_the_tracks(views):
    traffic = TrafficTracker(views[0].track).update_many(views)
    track, length = views[0].track, views[0].track.length
    for view, state in zip(views, traffic):
        for car, (x, y, _, _) in enumerate(view.poses):
            s, lateral, _ = track.locate(float(x), float(y))
            assert abs(wrap_distance(state.s[car] - s, length)) < 1e-6
            assert state.lateral[car] == pytest.approx(lateral, abs=1e-6)
        assert state.speed[0] == pytest.approx(view.field("speedX") * KMH)
        assert (state.length, state.width) == (pytest.approx(view.dims[:, 0]), pytest.approx(view.dims[:, 1]))
    # the other cars' speeds: the distance they moved between two views over the time between them
    first, second = traffic[30], traffic[31]
    assert len(first.s) > 1
    moved = (second.s[1:] - first.s[1:]) / (second.time - first.time)
    np.testing.assert_allclose(second.speed[1:], moved)
    assert np.isnan(traffic[0].speed[1:]).all()  # unknown until a second view
