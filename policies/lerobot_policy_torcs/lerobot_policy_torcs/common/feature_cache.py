"""Frozen-encoder features computed once per dataset and kept in a safetensors file.

With `encoder="resnet50"` the encoder never changes, so the online loop can compute every frame's
res4 map once and pass it as `observation.image_features` (FEATURES_KEY) next to the preprocessed
batch; the policy then skips the ResNet. Features are stored as float16 (half the size; they are
post-ReLU activations) and keyed by the dataset's global frame `index`.
"""

from __future__ import annotations

from pathlib import Path

import torch
from safetensors.torch import load_file, save_file
from torch import Tensor
from torch.utils.data import DataLoader, Dataset

from lerobot_policy_torcs.common.config import IMAGE_KEY


@torch.no_grad()
def build_feature_cache(policy, preprocessor, dataset: Dataset, path: str | Path, batch_size: int = 32) -> Path:
    """Encode every frame of `dataset` with `policy.frozen_encoder` (after `preprocessor`) into `path`."""
    if getattr(policy, "frozen_encoder", None) is None:
        raise ValueError("the policy has no frozen encoder to cache: build it with --policy.encoder=resnet50")
    indices, features = [], []
    for raw in DataLoader(dataset, batch_size=batch_size, shuffle=False):
        indices.append(raw["index"].reshape(-1).long())
        batch = preprocessor(raw)
        features.append(policy.frozen_encoder(batch[IMAGE_KEY]).to(torch.float16).cpu())
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_file({"index": torch.cat(indices), "features": torch.cat(features).contiguous()}, str(path))
    return path


class FeatureCache:
    """Look cached features up by dataset frame index."""

    def __init__(self, path: str | Path) -> None:
        tensors = load_file(str(path))
        order = torch.argsort(tensors["index"])
        self.index = tensors["index"][order]
        self.features = tensors["features"][order]

    def __len__(self) -> int:
        return len(self.index)

    def lookup(self, index: Tensor, dtype: torch.dtype = torch.float32) -> Tensor:
        """(B, C, h, w) features of the frames `index` (B,); a clear error for frames not cached."""
        index = index.reshape(-1).long().cpu()
        rows = torch.searchsorted(self.index, index).clamp_max(len(self.index) - 1)
        missing = self.index[rows] != index
        if missing.any():
            raise KeyError(
                f"frames {index[missing][:5].tolist()} are not in the feature cache: rebuild it for this dataset"
            )
        return self.features[rows].to(dtype)
