"""Configuration fields every torcs policy type shares, and the inputs each type declares.

The type configs (`TorcsBCConfig`, `GAILConfig`, ...) subclass these dataclasses and register
themselves with `PreTrainedConfig.register_subclass`; these bases are never registered.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamConfig
from torcs_lerobot.envs.mirror_columns import REVERSED
from torcs_lerobot.envs.torcs_env import AUX_NAMES
from torcs_lerobot.sim import SCR_VECTOR_NAMES

IMAGE_KEY = "observation.image"
STATE_KEY = "observation.state"
SENSORS_KEY = "observation.sensors"
ACTION_KEY = "action"
# Frozen-encoder features computed once per dataset (see `feature_cache.py`); a batch may carry them
# instead of running the frozen encoder again. Derived from the image only.
FEATURES_KEY = "observation.image_features"
ACTION_DIM = 3  # steer, accel, brake
ENCODERS = ("cnn", "resnet50")


@dataclass
class TorcsPolicyConfig(PreTrainedConfig):
    """What every type has: the declared inputs, the normalisation, the optimiser preset."""

    # Images and the 10-d auxiliary vector are standardised with the dataset's statistics
    # (lerobot-train swaps ImageNet statistics in for images by default); actions stay in their
    # physical ranges, which the squashed heads produce directly.
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.MEAN_STD,
            "STATE": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )
    optimizer_lr: float = 1e-4
    optimizer_weight_decay: float = 0.0

    # The keys this type reads; every other key is dropped by the preprocessor.
    def input_keys(self) -> tuple[str, ...]:
        return (IMAGE_KEY, STATE_KEY)

    @property
    def sensor_indices(self) -> list[int]:
        """Columns of observation.sensors appended to observation.state by the preprocessor (none here)."""
        return []

    @property
    def held_state_columns(self) -> list[int]:
        """Columns of observation.state the preprocessor holds at their demonstration mean (none here)."""
        return []

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> None:
        return None

    @property
    def reward_delta_indices(self) -> None:
        return None

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(lr=self.optimizer_lr, weight_decay=self.optimizer_weight_decay)

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        """Keep only the declared inputs (LeRobot fills in every `observation.*` of the dataset)."""
        missing = [key for key in self.input_keys() if key not in (self.input_features or {})]
        if missing:
            raise ValueError(
                f"policy {self.type!r} needs the inputs {missing}: train on a torcs-record dataset "
                f"(it has {sorted(self.input_features or {})})"
            )
        self.input_features = {key: self.input_features[key] for key in self.input_keys()}
        if ACTION_KEY not in (self.output_features or {}):
            raise ValueError(f"policy {self.type!r} needs an {ACTION_KEY!r} output feature of shape (3,)")
        if tuple(self.output_features[ACTION_KEY].shape) != (ACTION_DIM,):
            raise ValueError(f"policy {self.type!r}: action must have shape (3,) (steer, accel, brake)")


@dataclass
class VisualPolicyConfig(TorcsPolicyConfig):
    """Image-based policies: the visual encoder and the latent code (Li, Song, Ermon 2017)."""

    # "cnn": a small CNN trained end to end (offline default). "resnet50": ImageNet ResNet-50 cut after
    # its last res4 block (1024 channels, stride 16: 7x13 for 110x200), frozen.
    encoder: str = "cnn"
    # torchvision weights name for resnet50; None builds it untrained (e.g. to load a checkpoint).
    encoder_weights: str | None = "IMAGENET1K_V1"
    # What to build when the ResNet-50 weights cannot be fetched: "cnn" or "resnet50" (untrained).
    encoder_fallback: str = "cnn"
    # Sized for a CPU (what the presets and the learning benchmark train); InfoGAIL's own sizes, for a
    # GPU: --policy.cnn_channels=[32,64,128,128] --policy.trunk_channels=256 --policy.hidden_dims=[256,128]
    cnn_channels: tuple[int, ...] = (16, 32, 32, 32)
    trunk_channels: int = 32
    hidden_dims: tuple[int, ...] = (128, 64)
    # Number of latent codes K (one-hot); 0 = no code.
    latent_dim: int = 0
    # Fixed code index for evaluation; None samples one per episode (recorded in policy.current_latent).
    latent_code: int | None = None
    # SCR variables (names of torcs_lerobot.sim.SCR_VECTOR_NAMES) taken from observation.sensors and
    # appended to the auxiliary vector after normalisation. () keeps InfoGAIL's inputs (image + 10-d).
    # E.g. the 19 `track_*` range finders: a corner 30 m ahead lies within about 2 pixel rows of the
    # horizon in a 56x100 driver's-eye camera, so its direction cannot be read from the image alone.
    state_sensors: tuple[str, ...] = ()
    # false: the t-1 and t-2 actions of observation.state are held at their demonstration mean, so the
    # policy cannot copy its own last action (the copycat failure of behaviour cloning with action
    # history: de Haan et al. 2019, "Causal confusion in imitation learning"; Wen et al. 2020).
    previous_actions: bool = True
    # The CNN sees the whole frame downsampled to this (height, width); None: as recorded. With `fovea`,
    # e.g. view_size=[56,100] on 110x200 recordings: the CNN's cost of a 56x100 frame.
    view_size: tuple[int, int] | None = None
    # A band of the frame (top, bottom, left, right, as fractions of its height and width) that a second
    # SmallCNN reads at full resolution, e.g. [0.35,0.55,0.25,0.75]: the horizon ahead, where a car 45 m
    # away is a few pixels wide (encoders.Fovea says why). None: no fovea.
    fovea: tuple[float, float, float, float] | None = None
    # true: the mean action is the average of the actor's on what the ego sees and, mirrored back, on its
    # mirror image (common/symmetry.py), so a left-hand corner and a right-hand one are driven alike by
    # construction. For tasks whose codes mean the same in the mirror (turn's inside and outside lanes),
    # not pass or mixed, whose codes name a side. Doubles the actor's forward cost.
    mirror_symmetric: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if (self.view_size or self.fovea) and self.encoder != "cnn":
            raise ValueError(
                f"--policy.view_size and --policy.fovea work with --policy.encoder=cnn (got {self.encoder!r})"
            )
        if self.view_size is not None and (len(self.view_size) != 2 or min(self.view_size) < 8):
            raise ValueError(f"bad --policy.view_size={list(self.view_size)}: give [height,width], each >= 8")
        if self.fovea is not None:
            top, bottom, left, right = self.fovea if len(self.fovea) == 4 else (0, 0, 0, 0)
            if not (0 <= top < bottom <= 1 and 0 <= left < right <= 1):
                raise ValueError(
                    f"bad --policy.fovea={list(self.fovea)}: give [top,bottom,left,right] as fractions of the "
                    "frame, with 0 <= top < bottom <= 1 and 0 <= left < right <= 1, e.g. [0.35,0.55,0.25,0.75]"
                )
        for name in ("encoder", "encoder_fallback"):
            if getattr(self, name) not in ENCODERS:
                raise ValueError(f"bad --policy.{name}={getattr(self, name)!r}: choose one of {', '.join(ENCODERS)}")
        if self.latent_dim < 0:
            raise ValueError(f"bad --policy.latent_dim={self.latent_dim}: give 0 (no code) or K >= 2")
        if self.latent_code is not None and not 0 <= self.latent_code < self.latent_dim:
            raise ValueError(
                f"bad --policy.latent_code={self.latent_code}: give an index in 0..{self.latent_dim - 1} or null"
            )
        unknown = [name for name in self.state_sensors if name not in SCR_VECTOR_NAMES]
        if unknown:
            raise ValueError(
                f"bad --policy.state_sensors: {unknown} are not SCR variables; choose from "
                f"{', '.join(SCR_VECTOR_NAMES)}"
            )
        if self.mirror_symmetric:
            self._check_mirrorable()

    def _check_mirrorable(self) -> None:
        """A frozen encoder's features cannot be flipped, and a ray vector's mirror needs all its rays."""
        if self.encoder != "cnn":
            raise ValueError(
                f"--policy.mirror_symmetric works with --policy.encoder=cnn (got {self.encoder!r}): a frozen "
                "encoder's cached features have no mirror image"
            )
        for field_name in REVERSED:
            chosen = [name for name in self.state_sensors if name.startswith(f"{field_name}_")]
            every = [name for name in SCR_VECTOR_NAMES if name.startswith(f"{field_name}_")]
            if chosen and sorted(chosen) != sorted(every):
                raise ValueError(
                    f"--policy.mirror_symmetric: --policy.state_sensors has {len(chosen)} of the {len(every)} "
                    f"{field_name}_* rays, and a ray's mirror is its opposite ray: give all of "
                    f"{every[0]}..{every[-1]} or none"
                )

    def input_keys(self) -> tuple[str, ...]:
        return (*super().input_keys(), SENSORS_KEY) if self.state_sensors else super().input_keys()

    @property
    def sensor_indices(self) -> list[int]:
        """Where `state_sensors` sit in observation.sensors."""
        return [SCR_VECTOR_NAMES.index(name) for name in self.state_sensors]

    @property
    def held_state_columns(self) -> list[int]:
        """The previous actions' columns (AUX_NAMES: steer, accel, brake at t-1, then at t-2) unless kept."""
        return [] if self.previous_actions else [i for i, name in enumerate(AUX_NAMES) if name.endswith(("t-1", "t-2"))]

    @property
    def image_shape(self) -> tuple[int, int, int]:
        return tuple(self.input_features[IMAGE_KEY].shape)

    @property
    def state_dim(self) -> int:
        """The auxiliary vector the networks see: observation.state, then the `state_sensors`."""
        return int(self.input_features[STATE_KEY].shape[0]) + len(self.state_sensors)


@dataclass
class AdversarialConfig(VisualPolicyConfig):
    """GAIL-family training knobs the online loop reads (its schedule lives in the loop)."""

    # Gaussian exploration around the squashed mean: log std per action dimension, learned (at -2 half the
    # pass rollouts left the track).
    log_std_init: float = -3.0
    # The brake's own starting log std (None: log_std_init). The env clips the brake at 0, so symmetric
    # noise around a near-zero brake is a one-sided drag of about 0.4 std: at std 0.05 a traffic policy's
    # rollouts braked 0.02 on average and covered 530-580 m where its mean action drove 710-850 m, so
    # the loop never met the speeds at which its mean collides.
    brake_log_std_init: float | None = None  # -6 in the causal_infogail_mixed preset (docs/training.md)
    # select_action returns the mean unless this is true (then it samples and clips to the bounds).
    stochastic_actions: bool = False
    # WGAN critic: gradient penalty weight (Gulrajani et al. 2017); 0 uses weight clipping at +-critic_clip
    # (Arjovsky et al. 2017), as the official InfoGAIL code does.
    gradient_penalty: float = 0.0
    critic_clip: float = 0.01
    critic_lr: float = 5e-5
    posterior_lr: float = 1e-4
    value_lr: float = 1e-4
    # D and Q see the image downsampled to this size (the official code feeds them 50x50).
    critic_image_size: tuple[int, int] = (50, 50)
    critic_channels: tuple[int, ...] = (16, 32, 32)  # CPU-sized; the official code's: [32,64,128]
    critic_hidden_dims: tuple[int, ...] = (256, 128)
