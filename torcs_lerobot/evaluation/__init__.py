"""Evaluation: did an episode do what its task asked, and which behaviour did it show?

The judge reads only `DrivingView`s (rebuilt from `info["state"]` with `DrivingView.from_state` when
the episode ran in a vector env), so the recorder, `torcs-eval` and the online loop judge the
embedded simulator, SCR servers and real TORCS alike. `progress` and `traffic` are the shared
bookkeeping: which sub-task is being driven, and where every car is along the track.
"""

from torcs_lerobot.evaluation.judge import EpisodeOutcome, behaviour_of, judge_episode

__all__ = ["EpisodeOutcome", "behaviour_of", "judge_episode"]
