"""The image policy every visual type shares: frozen or end-to-end encoder, trunk, squashed heads,
the latent code's bookkeeping, the supervised (BC) loss and `select_action`.

`LatentActorMixin` is mixed into `PreTrainedPolicy` subclasses (torcs_bc, gail, infogail,
causal_infogail); it expects `self.config` to be a `VisualPolicyConfig`.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from lerobot.configs import PreTrainedConfig
from torch import Tensor, nn

from lerobot_policy_torcs.common.config import (
    ACTION_DIM,
    ACTION_KEY,
    FEATURES_KEY,
    IMAGE_KEY,
    STATE_KEY,
    VisualPolicyConfig,
)
from lerobot_policy_torcs.common.encoders import Fovea, SmallCNN, make_frozen_encoder
from lerobot_policy_torcs.common.networks import SquashedHead, Trunk, init_small_, output_shape
from lerobot_policy_torcs.common.symmetry import ACTION_MIRROR_SIGN, state_mirror_map

HUB_KWARGS = ("force_download", "resume_download", "proxies", "token", "cache_dir", "local_files_only", "revision")


def make_trunk(config: VisualPolicyConfig, frozen: nn.Module | None, out_dim: int) -> Trunk:
    """A trunk on the frozen encoder's map, or on the image through its own SmallCNN (at `view_size`,
    beside a `fovea` where the config asks for them)."""
    encoder = None if frozen is not None else SmallCNN(config.cnn_channels)
    shape = output_shape(frozen, config.image_shape) if frozen is not None else config.image_shape
    fovea = Fovea(config.image_shape, config.fovea, config.cnn_channels) if config.fovea else None
    trunk = Trunk(
        encoder, shape, config.state_dim, config.latent_dim, config.trunk_channels, config.hidden_dims, out_dim,
        view_size=config.view_size, fovea=fovea,
    )  # fmt: skip
    init_small_(trunk.mlp[-1])
    return trunk


def one_hot(index: Tensor, k: int) -> Tensor:
    return F.one_hot(index, k).float()


class LatentActorMixin:
    """Actor mean, latent code per episode, BC loss, select_action. Call `_build_actor()` in __init__."""

    config: VisualPolicyConfig
    current_latent: Tensor | None

    def _build_actor(self, dataset_stats: dict | None = None) -> None:
        self.frozen_encoder = make_frozen_encoder(self.config)
        self.actor = make_trunk(self.config, self.frozen_encoder, ACTION_DIM)
        self.squash = SquashedHead()
        self.current_latent = None
        if self.config.mirror_symmetric:
            weight, bias = state_mirror_map(self.config, dataset_stats)
            self.register_buffer("mirror_weight", weight)
            self.register_buffer("mirror_bias", bias)
            self.register_buffer("action_mirror_sign", torch.tensor(ACTION_MIRROR_SIGN), persistent=False)

    def set_mirror_stats(self, stats: dict) -> None:
        """Rebuild the mirror map from the statistics the preprocessor normalises with (the online loop's
        are aggregated over several datasets; the constructor only sees the first one's)."""
        weight, bias = state_mirror_map(self.config, stats)
        self.mirror_weight.copy_(weight)
        self.mirror_bias.copy_(bias)

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path, *, config: VisualPolicyConfig | None = None, **kwargs):
        """The checkpoint holds the frozen encoder's weights: build it untrained (no download, works
        offline) and let the checkpoint fill it in; the config keeps its weights name."""
        if config is None:
            hub = {k: kwargs[k] for k in HUB_KWARGS if k in kwargs}
            config = PreTrainedConfig.from_pretrained(pretrained_name_or_path, **hub)
        weights, config.encoder_weights = config.encoder_weights, None
        try:
            policy = super().from_pretrained(pretrained_name_or_path, config=config, **kwargs)
        finally:
            config.encoder_weights = weights
        return policy

    # -- inputs ---------------------------------------------------------------------------------
    def visual_input(self, batch: dict[str, Tensor]) -> Tensor:
        """What the trunks read: cached or freshly computed frozen features, or the image itself."""
        if self.frozen_encoder is None:
            return batch[IMAGE_KEY]
        if FEATURES_KEY in batch:
            return batch[FEATURES_KEY]
        return self.frozen_encoder(batch[IMAGE_KEY])

    def network_action(self, batch: dict[str, Tensor], latent: Tensor | None) -> Tensor:
        """(B,3) the actor network's own output: steer in [-1,1] (tanh), accel and brake in [0,1] (sigmoid)."""
        return self.squash(self.actor(self.visual_input(batch), batch[STATE_KEY], latent))

    def mean_action(self, batch: dict[str, Tensor], latent: Tensor | None) -> Tensor:
        """(B,3) the policy's mean action: the network's, or with `mirror_symmetric` its average with the
        mirrored-back action on the mirror image (common/symmetry.py)."""
        if not self.config.mirror_symmetric:
            return self.network_action(batch, latent)
        visual, state = self.visual_input(batch), batch[STATE_KEY]
        mirrored_state = state @ self.mirror_weight.T + self.mirror_bias
        both = self.squash(
            self.actor(
                torch.cat([visual, visual.flip(-1)]),
                torch.cat([state, mirrored_state]),
                None if latent is None else latent.repeat(2, 1),
            )
        )
        action, of_mirror = both.chunk(2)
        return (action + of_mirror * self.action_mirror_sign) / 2

    # -- latent code ----------------------------------------------------------------------------
    def sample_latent(self, batch_size: int) -> Tensor | None:
        """(B,K) uniformly drawn one-hot codes; None when the type has no code."""
        if self.config.latent_dim == 0:
            return None
        index = torch.randint(self.config.latent_dim, (batch_size,), device=self._device())
        return one_hot(index, self.config.latent_dim)

    def reset(self, batch_size: int = 1) -> None:
        """New episode: the fixed `latent_code`, else a freshly sampled one, in `current_latent` (B,K)."""
        if self.config.latent_dim == 0:
            self.current_latent = None
        elif self.config.latent_code is not None:
            index = torch.full((batch_size,), self.config.latent_code, device=self._device())
            self.current_latent = one_hot(index, self.config.latent_dim)
        else:
            self.current_latent = self.sample_latent(batch_size)

    def episode_latent(self, batch_size: int) -> Tensor | None:
        """The current episode's code for a batch of `batch_size` envs (one row is broadcast)."""
        if self.config.latent_dim == 0:
            return None
        if self.current_latent is None or len(self.current_latent) not in (1, batch_size):
            self.reset(batch_size)
        return self.current_latent.expand(batch_size, -1)

    # -- LeRobot policy API ---------------------------------------------------------------------
    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        """Supervised loss: MSE of the mean action against the demonstrated one, with random codes
        for latent types (the BC initialisation of the official InfoGAIL code)."""
        latent = self.sample_latent(len(batch[ACTION_KEY]))
        mse = self.imitation_error(batch, latent).mean() / ACTION_DIM
        return mse, {"mse": float(mse.detach())}

    def imitation_error(self, batch: dict[str, Tensor], latent: Tensor | None) -> Tensor:
        """(B,) squared error of the network's action under `latent` against the demonstrated action,
        summed over the action's dimensions: the BC loss, and how well a code explains a frame.

        The network's, not the mirror-averaged mean's: fitted through the average at the turn preset's BC
        learning rate (1e-3), the accel and brake outputs ran into their sigmoids' saturation within 20-60
        steps and stayed there; at 1e-4 it stayed 20x higher after 2,000 steps (0.008 against 0.0004) and the codes were
        not learnt (docs/training.md, "Mirror-symmetric driving"). With `--dataset.mirror` the network is
        fitted to the demonstrations and their mirror images, so it is near symmetric before the average."""
        return (self.network_action(batch, latent) - batch[ACTION_KEY]).pow(2).sum(dim=1)

    def act(self, batch: dict[str, Tensor], latent: Tensor | None) -> Tensor:
        """The action to drive: the mean (types with exploration noise override this)."""
        return self.mean_action(batch, latent)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], latent: Tensor | None = None, **kwargs) -> Tensor:
        """(B,3) actions for the envs of `batch`, with `latent` or the episode's code."""
        self._check_image(batch)
        if latent is None:
            latent = self.episode_latent(len(batch[STATE_KEY]))
        return self.act(batch, latent)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        return self.select_action(batch)[:, None]

    def actor_parameters(self) -> list[nn.Parameter]:
        return [p for p in self.actor.parameters() if p.requires_grad]

    def get_optim_params(self) -> list[nn.Parameter]:
        """lerobot-train optimises the supervised loss, which only the actor's parameters shape."""
        return self.actor_parameters()

    # -- helpers --------------------------------------------------------------------------------
    def _device(self) -> torch.device:
        return next(self.actor.parameters()).device

    def _check_image(self, batch: dict[str, Tensor]) -> None:
        if FEATURES_KEY in batch:
            return
        got, want = tuple(batch[IMAGE_KEY].shape[-2:]), tuple(self.config.image_shape[-2:])
        if got != want:
            raise ValueError(
                f"observation.image is {got[0]}x{got[1]} but the policy was trained on {want[0]}x{want[1]}: "
                f"make the env render that size (lerobot-eval: --env.image_height={want[0]} --env.image_width={want[1]})"
            )
