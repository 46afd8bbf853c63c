"""Which column each column of an SCR, observation.state or action vector mirrors to.

A drive reflected about the track's centre line sees the SCR variables that carry a side negated
(angle, trackPos, speedY, the steering in the action and the action history), the ray-like ones
reversed (track range finders, focus rays, the 36 opponent sectors: sector i looks where sector
35 - i looked) and the wheels of each axle swapped; every other column (speedX, rpm, gear, ...) is
kept. The names are torcs-record's; a foreign dataset's own side-carrying column would be kept too.

Shared by `--dataset.mirror` (torcs_lerobot.training.mirror: mirror images of the demonstrations) and
`--policy.mirror_symmetric` (the policies' mirror-averaged mean action), so the two agree by
construction.
"""

from __future__ import annotations

import numpy as np

NEGATED = {"angle", "trackPos", "speedY", "steer", "steer_t-1", "steer_t-2"}
REVERSED = ("track", "focus", "opponents")  # vector fields whose element i mirrors to element size-1-i
AXLE_SWAP = {f"wheelSpinVel_{i}": f"wheelSpinVel_{i ^ 1}" for i in range(4)}  # FR <-> FL, RR <-> RL


def mirror_names(names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(source column, sign) per column of a vector with these `names`, so that
    mirrored = vector[:, source] * sign."""
    position = {name: i for i, name in enumerate(names)}
    sizes = {field: sum(name.startswith(f"{field}_") for name in names) for field in REVERSED}
    source, sign = [], []
    for name in names:
        field, _, index = name.rpartition("_")
        if field in REVERSED and index.isdigit():
            partner = f"{field}_{sizes[field] - 1 - int(index)}"
        else:
            partner = AXLE_SWAP.get(name, name)
        source.append(position[partner])
        sign.append(-1.0 if name in NEGATED else 1.0)
    return np.asarray(source), np.asarray(sign, dtype=np.float32)
