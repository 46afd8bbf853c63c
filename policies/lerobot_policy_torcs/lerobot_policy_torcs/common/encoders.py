"""Visual encoders: a small CNN trained end to end, or ImageNet ResNet-50 cut after res4 (frozen), and a
fovea (a full-resolution band of the frame beside a downsampled whole).

InfoGAIL (Li, Song, Ermon 2017) feeds its policy the output of ResNet-50's last res4 block
(`activation_40` in Keras; a 7x13x1024 map for a 110x200 frame). Both encoders have stride 16, so the
trunk above them sees maps of the same size.
"""

from __future__ import annotations

import logging

import torch
from torch import nn

from lerobot_policy_torcs.common.config import VisualPolicyConfig
from lerobot_policy_torcs.common.networks import channels_last

RESNET_CHANNELS = 1024
logger = logging.getLogger(__name__)


class SmallCNN(nn.Module):
    """Stride-2 3x3 convolutions (5x5 first), LeakyReLU: a stride-16 map like ResNet's res4."""

    def __init__(self, channels: tuple[int, ...]) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        in_channels = 3
        for i, out_channels in enumerate(channels):
            kernel = 5 if i == 0 else 3
            layers += [nn.Conv2d(in_channels, out_channels, kernel, stride=2, padding=kernel // 2), nn.LeakyReLU(0.2)]
            in_channels = out_channels
        self.layers = nn.Sequential(*layers)
        self.out_channels = in_channels

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.layers(image)


def fovea_box(height: int, width: int, band: tuple[float, float, float, float]) -> tuple[int, int, int, int]:
    """Pixel rows and columns (top, bottom, left, right) of `band`, given as fractions of a frame."""
    top, bottom, left, right = band
    return round(top * height), round(bottom * height), round(left * width), round(right * width)


class Fovea(nn.Module):
    """A band of the frame read at full resolution by its own SmallCNN, flattened.

    Why: a car 45 m ahead, where the traffic experts decide to change lanes, sits on the horizon. In a
    110x200 frame it is about 5x3 pixels and 15 pixels off the centre when it is in the other lane; in
    the 56x100 frame a CPU-sized CNN reads it is 2x1 pixels. The band keeps those pixels at a fraction
    of the cost of running the CNN on the whole full-resolution frame.
    """

    def __init__(
        self, image_shape: tuple[int, int, int], band: tuple[float, float, float, float], channels: tuple[int, ...]
    ) -> None:
        super().__init__()
        self.box = fovea_box(image_shape[1], image_shape[2], band)
        top, bottom, left, right = self.box
        if bottom <= top or right <= left:
            raise ValueError(
                f"--policy.fovea={list(band)} holds no pixel of a {image_shape[1]}x{image_shape[2]} frame: widen it"
            )
        self.cnn = SmallCNN(channels)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        top, bottom, left, right = self.box
        return self.cnn(channels_last(image[..., top:bottom, left:right])).flatten(1)


class ResNet50Res4(nn.Module):
    """torchvision's ResNet-50 up to `layer3` (the res4 blocks), frozen and always in eval mode."""

    out_channels = RESNET_CHANNELS

    def __init__(self, weights: str | None) -> None:
        super().__init__()
        from torchvision.models import ResNet50_Weights, resnet50

        net = resnet50(weights=ResNet50_Weights[weights] if weights else None)
        self.layers = nn.Sequential(net.conv1, net.bn1, net.relu, net.maxpool, net.layer1, net.layer2, net.layer3)
        self.requires_grad_(False)
        self.eval()

    def train(self, mode: bool = True) -> ResNet50Res4:
        return super().train(False)  # frozen: batch-norm statistics stay ImageNet's

    @torch.no_grad()
    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.layers(image)


def make_frozen_encoder(config: VisualPolicyConfig) -> ResNet50Res4 | None:
    """The frozen ResNet-50 for `encoder="resnet50"`, else None (the trunk then owns a SmallCNN).

    When the ImageNet weights cannot be fetched (no network, no torch hub cache) it says so in one line
    and builds `config.encoder_fallback` instead, writing that choice back into the config so that a
    saved checkpoint describes the network it holds.
    """
    if config.encoder != "resnet50":
        return None
    try:
        return ResNet50Res4(config.encoder_weights)
    except (OSError, RuntimeError) as error:  # URLError is an OSError; a truncated download a RuntimeError
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        logger.warning(
            "ResNet-50 weights %s could not be fetched (%s): using the %s fallback",
            config.encoder_weights,
            reason,
            config.encoder_fallback,
        )
        config.encoder = config.encoder_fallback
        if config.encoder == "resnet50":
            config.encoder_weights = None
            return ResNet50Res4(None)
        return None
