"""The LeRobot v3 schema of a torcs-lerobot dataset: feature specs, the video codec, one frame.

Policies see `observation.*` (inputs) and `action` (targets). The latent label of each frame is
stored under `latent_label`, a key LeRobot routes to no policy input, so it can only be used for
evaluation.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from torcs_lerobot.envs.torcs_env import ACTION_NAMES, AUX_NAMES
from torcs_lerobot.sim import SCR_VECTOR_NAMES

IMAGE_KEY = "observation.image"
STATE_KEY = "observation.state"
SENSORS_KEY = "observation.sensors"
ACTION_KEY = "action"
LABEL_KEY = "latent_label"
LABEL_USE = (
    "evaluation only: the latent mode (side or lane) the expert drove; no policy input, and the "
    "per-frame task text names only the family"
)

# `observation.state` is the env's `agent_pos` (speeds in km/h as SCR reports them), named as the env names it.
STATE_NAMES = AUX_NAMES
DEFAULT_IMAGE_SIZE = (110, 200)  # height, width

# h264 decodes with both pyav and torchcodec (system FFmpeg), and x264 "ultrafast" is the quickest
# software encoder; g=2 keeps random access cheap for training, as LeRobot's defaults do.
VIDEO_CODEC = "h264"
# How the camera is stored (`torcs-record --video`):
# - "compact": 4:2:0 chroma at crf 23, the smallest files. Decoded frames are 2-3 of 255 off the rendered
#   ones on average, 6.6-7.9 in the band around the horizon where distant cars are (99th percentile 64-71).
# - "exact": 4:4:4 chroma, 10 bits, qp 0 (lossless): a rendered frame decodes to the same 8-bit pixels with
#   pyav and torchcodec, in 2-3x the bytes, at 1.6x the encoding time (under 1 ms a 110x200 frame). An
#   adversarial critic fed decoded expert frames and raw rollout frames learns to tell them apart by the
#   codec alone (held out: 96 % of the frames after 200 steps, 100 % after 1,000 on "compact" frames;
#   docs/recording.md), so part of its reward is about the codec, not the driving; with "exact" only the
#   driving is left to tell apart. (8-bit 4:4:4 at crf 0 is 1 level off after the colour conversion,
#   and the critic learnt that too.)
VIDEO_MODES = {
    "compact": {"pix_fmt": "yuv420p", "g": 2, "crf": 23, "preset": "ultrafast"},
    "exact": {"pix_fmt": "yuv444p10le", "g": 2, "crf": None, "preset": "ultrafast", "extra_options": {"qp": 0}},
}
DEFAULT_VIDEO = "compact"


def parse_image_size(text: str) -> tuple[int, int]:
    """'110x200' -> (110, 200) = (height, width); yuv420p video needs even sides."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if match is None:
        raise ValueError(f"bad --image-size {text!r}: write HEIGHTxWIDTH, e.g. 110x200")
    height, width = int(match.group(1)), int(match.group(2))
    if not (16 <= height <= 1080 and 16 <= width <= 1920) or height % 2 or width % 2:
        raise ValueError(
            f"bad --image-size {text!r}: height and width must be even and within 16..1080 x 16..1920, e.g. 110x200"
        )
    return height, width


def dataset_features(
    image_size: tuple[int, int] = DEFAULT_IMAGE_SIZE, label_names: Sequence[str] = ()
) -> dict[str, dict]:
    """Feature specs for `LeRobotDataset.create` (video shape HWC, names ending in `channels`).

    `latent_label` carries what its values mean in meta/info.json: `info.labels` maps each id to
    its meaning (e.g. {"0": "pass right", "1": "pass left"}), beside a note that it is evaluation only.
    """
    height, width = image_size
    label_info = {"labels": {str(index): name for index, name in enumerate(label_names)}, "use": LABEL_USE}
    return {
        IMAGE_KEY: {"dtype": "video", "shape": (height, width, 3), "names": ["height", "width", "channels"]},
        STATE_KEY: {"dtype": "float32", "shape": (len(STATE_NAMES),), "names": STATE_NAMES},
        SENSORS_KEY: {"dtype": "float32", "shape": (len(SCR_VECTOR_NAMES),), "names": list(SCR_VECTOR_NAMES)},
        ACTION_KEY: {"dtype": "float32", "shape": (len(ACTION_NAMES),), "names": ACTION_NAMES},
        LABEL_KEY: {"dtype": "int64", "shape": (1,), "names": ["label"], "info": label_info},
    }


def video_encoder(video: str = DEFAULT_VIDEO):
    """The named codec (never "auto": on a CPU machine it picks h264_nvenc and fails) in VIDEO_MODES[video]."""
    import av
    from lerobot.configs.video import RGBEncoderConfig

    av.logging.set_libav_level(av.logging.ERROR)  # x264 prints its settings for every episode otherwise
    return RGBEncoderConfig(vcodec=VIDEO_CODEC, **VIDEO_MODES[video])


@dataclass
class Frame:
    """One recorded frame, as the policy will see it plus its evaluation-only label."""

    image: np.ndarray  # (H, W, 3) uint8
    state: np.ndarray  # (10,)
    sensors: np.ndarray  # (79,)
    action: np.ndarray  # (3,) steer, accel, brake
    label: int
    task: str

    def as_lerobot(self) -> dict:
        """The dict `LeRobotDataset.add_frame` takes (dtypes are checked exactly there)."""
        return {
            IMAGE_KEY: np.ascontiguousarray(self.image, dtype=np.uint8),
            STATE_KEY: np.asarray(self.state, dtype=np.float32),
            SENSORS_KEY: np.asarray(self.sensors, dtype=np.float32),
            ACTION_KEY: np.asarray(self.action, dtype=np.float32),
            LABEL_KEY: np.array([self.label], dtype=np.int64),
            "task": self.task,
        }
