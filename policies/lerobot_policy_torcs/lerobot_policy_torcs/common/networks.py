"""The networks of InfoGAIL (Li, Song, Ermon 2017), written once for every policy type.

- `Trunk`: visual features [downsampled to `view_size`] -> two 3x3 conv layers (256 channels in
  InfoGAIL; `trunk_channels`, 32 by default on a CPU) (LeakyReLU) -> flatten, concatenated with an
  optional fovea's features (encoders.py), the auxiliary vector and the latent code -> MLP. The policy
  and the value baseline are each a trunk with their own head.
- `SquashedHead`: steer through tanh, accel and brake through sigmoid.
- `CriticTrunk`: the WGAN critic's network D(image, aux, action) on a small downsampled image (the
  official code feeds D 50x50; `downsample`); the posterior Q(c | image, aux, action[, c_prev]) is the same network
  with K outputs.
- `MLP`: the fully connected stacks (also DDPG's actor and critic).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

LEAKY_SLOPE = 0.2


class MLP(nn.Sequential):
    """Linear layers with LeakyReLU between them (none after the last)."""

    def __init__(self, in_dim: int, hidden_dims: tuple[int, ...], out_dim: int) -> None:
        layers: list[nn.Module] = []
        for hidden in hidden_dims:
            layers += [nn.Linear(in_dim, hidden), nn.LeakyReLU(LEAKY_SLOPE)]
            in_dim = hidden
        layers.append(nn.Linear(in_dim, out_dim))
        super().__init__(*layers)


def channels_last(x: torch.Tensor) -> torch.Tensor:
    """`x` in NHWC memory order, same values and shape: oneDNN's CPU convolutions ran 1.6-1.8x faster
    on it (forward and backward of the presets' CNN on 560 frames, one thread). Unchanged inside
    torch.func.vmap (TRPO's per-step Jacobians), which cannot batch NHWC tensors."""
    try:
        return x.contiguous(memory_format=torch.channels_last)
    except RuntimeError:  # "NYI: Tensor.clone(memory_format) inside vmap"
        return x


def downsample(image: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """(B, C, H, W) images resized to `size` as the critic and posterior see them (antialiased bilinear);
    images already at `size` pass through, so that a loop may downsample each frame once
    (training/buffer.py, `downsampled_for_critic`) instead of once per batch it is drawn in."""
    if tuple(image.shape[-2:]) == tuple(size):
        return image
    return F.interpolate(image, size=tuple(size), mode="bilinear", antialias=True, align_corners=False)


def output_shape(module: nn.Module, shape: tuple[int, ...]) -> tuple[int, ...]:
    """(C, H, W) of `module`'s output for one input of `shape` (sizes layers built on top of it)."""
    with torch.no_grad():
        return tuple(module(torch.zeros(1, *shape)).shape[1:])


def _flat_size(module: nn.Module, shape: tuple[int, ...]) -> int:
    return int(torch.tensor(output_shape(module, shape)).prod())


class Trunk(nn.Module):
    """features [-> SmallCNN] -> conv3x3(channels) x2 -> flatten ++ aux ++ code -> MLP -> out_dim."""

    def __init__(
        self,
        encoder: nn.Module | None,
        feature_shape: tuple[int, int, int],
        aux_dim: int,
        latent_dim: int,
        channels: int,
        hidden_dims: tuple[int, ...],
        out_dim: int,
        view_size: tuple[int, int] | None = None,
        fovea: nn.Module | None = None,
    ) -> None:
        """`view_size`: the encoder sees the frame downsampled to it (None: as given). `fovea`: a module
        that reads the frame as given and returns flat features, joined to the encoder's."""
        super().__init__()
        self.encoder = encoder if encoder is not None else nn.Identity()
        self.view_size = tuple(view_size) if view_size else None
        self.fovea = fovea
        view_shape = (feature_shape[0], *self.view_size) if self.view_size else feature_shape
        in_channels = output_shape(self.encoder, view_shape)[0]
        self.convs = nn.Sequential(
            nn.Conv2d(in_channels, channels, 3, padding=1), nn.LeakyReLU(LEAKY_SLOPE),
            nn.Conv2d(channels, channels, 3, padding=1), nn.LeakyReLU(LEAKY_SLOPE),
        )  # fmt: skip
        flat = _flat_size(nn.Sequential(self.encoder, self.convs), view_shape)
        flat += _flat_size(fovea, feature_shape) if fovea is not None else 0
        self.mlp = MLP(flat + aux_dim + latent_dim, hidden_dims, out_dim)

    def forward(self, features: torch.Tensor, aux: torch.Tensor, latent: torch.Tensor | None) -> torch.Tensor:
        view = downsample(features, self.view_size) if self.view_size else features
        parts = [self.convs(self.encoder(channels_last(view))).flatten(1)]
        if self.fovea is not None:
            parts.append(self.fovea(features))
        parts.append(aux)
        if latent is not None:
            parts.append(latent.to(aux.dtype))
        return self.mlp(torch.cat(parts, dim=1))


class SquashedHead(nn.Module):
    """Raw (B,3) outputs -> steer tanh in [-1,1], accel and brake sigmoid in [0,1]."""

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        return torch.cat([torch.tanh(raw[:, :1]), torch.sigmoid(raw[:, 1:])], dim=1)


def init_small_(layer: nn.Linear, std: float = 1e-4) -> None:
    """Output layers start near zero (the official code draws them from N(0, 1e-4))."""
    nn.init.normal_(layer.weight, std=std)
    nn.init.zeros_(layer.bias)


class CriticTrunk(nn.Module):
    """image (downsampled) -> conv 32/64/128 stride 2 -> flatten ++ aux ++ action [++ extra] -> MLP."""

    def __init__(
        self,
        image_size: tuple[int, int],
        channels: tuple[int, ...],
        aux_dim: int,
        action_dim: int,
        extra_dim: int,
        hidden_dims: tuple[int, ...],
        out_dim: int,
    ) -> None:
        super().__init__()
        self.image_size = tuple(image_size)
        layers: list[nn.Module] = []
        in_channels = 3
        for out_channels in channels:
            layers += [nn.Conv2d(in_channels, out_channels, 3, stride=2, padding=1), nn.LeakyReLU(LEAKY_SLOPE)]
            in_channels = out_channels
        self.convs = nn.Sequential(*layers)
        flat = _flat_size(self.convs, (3, *self.image_size))
        self.mlp = MLP(flat + aux_dim + action_dim + extra_dim, hidden_dims, out_dim)

    def forward(
        self, image: torch.Tensor, aux: torch.Tensor, action: torch.Tensor, extra: torch.Tensor | None = None
    ) -> torch.Tensor:
        parts = [self.convs(channels_last(downsample(image, self.image_size))).flatten(1), aux, action.to(aux.dtype)]
        if extra is not None:
            parts.append(extra.to(aux.dtype))
        return self.mlp(torch.cat(parts, dim=1))
