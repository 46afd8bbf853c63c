"""What an episode means: did it do what its task asked, which behaviour did it show, and where is
every car along the track.

Framework-free (numpy and numba only), one floor above `tasks` and below the env: the env judges its
own episodes, the experts read sub-task progress and traffic while they drive, the recorder labels
frames with them, and policy evaluation (`torcs_lerobot.evaluation`, far above) reads the env's
judgement through `info`. The judge reads only `DrivingView`s (rebuilt from `info["state"]` with
`DrivingView.from_state` when the episode ran in a vector env), so the embedded simulator, SCR servers
and real TORCS are judged alike. `progress` and `traffic` are the shared bookkeeping: which sub-task is
being driven, and where every car is along the track.
"""

from torcs_lerobot.episodes.judge import EpisodeOutcome, behaviour_of, judge_episode

__all__ = ["EpisodeOutcome", "behaviour_of", "judge_episode"]
