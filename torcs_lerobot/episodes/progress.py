"""Which sub-task of a scenario is being driven, frame by frame.

The scripted expert, the human driver and `judge_episode` all advance through a scenario's
sub-tasks (`Scenario.subtasks`) with the same rules, so the per-frame labels a
dataset stores and the judge's verdict agree:
- a pass is complete once the ego is ahead of the slower car (car 1) by a car length plus
  `PASS_MARGIN` and back on its line (`SETTLE_TOLERANCE`);
- a turn is complete once the ego has driven past the end of the corner that lay ahead of it when
  the turn began.
"""

from __future__ import annotations

from torcs_lerobot.episodes.traffic import Traffic
from torcs_lerobot.tasks import subtask_id, task_label
from torcs_lerobot.tracks import Corner, TrackGeometry, next_corner

PASS_MARGIN = 1.0  # m between the ego's tail and the passed car's nose when the pass counts
SETTLE_TOLERANCE = 1.0  # m, |ego lateral - passed car's lateral| to count as back in its lane
PASSED_CAR = 1


def pass_clearance(traffic: Traffic) -> float:
    """Centre-to-centre gap at which the ego is clear ahead of the passed car."""
    return (traffic.length[0] + traffic.length[PASSED_CAR]) / 2 + PASS_MARGIN


def pass_done(traffic: Traffic) -> bool:
    ahead = -traffic.gap(PASSED_CAR) >= pass_clearance(traffic)
    settled = abs(traffic.lateral[0] - traffic.lateral[PASSED_CAR]) < SETTLE_TOLERANCE
    return ahead and settled


class SubtaskProgress:
    """Steps through `subtasks` as their completion rules fire; `index == len(subtasks)` when all are done."""

    def __init__(self, subtasks: tuple[str, ...], track: TrackGeometry) -> None:
        self.subtasks = subtasks
        self.track = track
        self.index = 0
        self.corner: Corner | None = None  # the corner of the current turn sub-task
        self.started_at: list[float] = []  # time each sub-task began

    @property
    def current(self) -> str | None:
        return self.subtasks[self.index] if self.index < len(self.subtasks) else None

    @property
    def last(self) -> str | None:
        """The sub-task being driven, or the final one once all are done."""
        return self.subtasks[min(self.index, len(self.subtasks) - 1)] if self.subtasks else None

    def update(self, traffic: Traffic) -> str | None:
        while self.current is not None:
            if len(self.started_at) <= self.index:
                self.started_at.append(traffic.time)
                if self.current.startswith("turn"):
                    self.corner = next_corner(self.track, float(traffic.s[0]))
            if not self._done(self.current, traffic):
                break
            self.index += 1
        return self.current

    def _done(self, subtask: str, traffic: Traffic) -> bool:
        if subtask.startswith("pass"):
            return pass_done(traffic)
        return traffic.s[0] >= self.corner.end


def frame_label(task: str, progress: SubtaskProgress) -> int:
    """The latent label of the current frame: the task's code, or in `mixed` the sub-task id."""
    if task == "mixed":
        return subtask_id(progress.last)
    return task_label(task)
