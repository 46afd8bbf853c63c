"""Load a recorded dataset with stock LeRobot and look at one frame and the episode metadata.

python examples/load_dataset.py outputs/datasets/pass_left
"""

import sys

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from torcs_recording.store import read_episode_sidecar

root = sys.argv[1] if len(sys.argv) > 1 else "outputs/datasets/pass_left"
dataset = LeRobotDataset("local/pass_left", root=root)
print(dataset)
frame = dataset[0]
print("image", tuple(frame["observation.image"].shape), "state", frame["observation.state"].tolist()[:3], "...")
print("action", frame["action"].tolist(), "task:", frame["task"])
print("latent label (evaluation only):", int(frame["latent_label"]))
for record in read_episode_sidecar(root):
    print(f"episode {record['episode_index']}: seed {record['seed']}, label {record['label']}, track {record['track']}")

# Training reads it through a DataLoader, two-frame action chunks for example:
chunks = LeRobotDataset("local/pass_left", root=root, delta_timestamps={"action": [0.0, 0.1]})
batch = next(iter(torch.utils.data.DataLoader(chunks, batch_size=8, shuffle=True)))
print("batch action", tuple(batch["action"].shape), "padded:", batch["action_is_pad"].any().item())
