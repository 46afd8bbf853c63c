"""`torcs-train`'s configuration (draccus, parsed the way lerobot-train parses its own).

    torcs-train --policy.type=infogail --dataset.root=DIR_LEFT,DIR_RIGHT --env.task=pass --output_dir=OUT

Defaults follow InfoGAIL's official code (Li, Song, Ermon 2017) where a CPU allows: GAE gamma 0.95,
lambda 0.97; TRPO max KL 0.01, damping 0.1, 10 CG iterations; codes alternated per rollout; a replay
buffer of 75 paths with 50 sampled. The critic, posterior and value step counts, the first paths and
the networks (the policy config's) are scaled down for a CPU (the official 500 x (120 - 20 i) critic
steps are hours there), as the presets (training/presets/) run them; a GPU user raises them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lerobot.configs.policies import PreTrainedConfig

from torcs_lerobot.cluster.runtime import check_ray_installed
from torcs_lerobot.tasks import check_task, family_of
from torcs_lerobot.training.expert import PERTURBATIONS, check_demonstrations
from torcs_lerobot.training.reward import RewardConfig
from torcs_lerobot.training.rollout import VECTORIZATIONS
from torcs_lerobot.training.segments import run_codes
from torcs_lerobot.training.selection import SelectionConfig
from torcs_lerobot.training.trpo import TrpoConfig

ADVERSARIAL_TYPES = ("gail", "infogail", "causal_infogail")
TYPES = (*ADVERSARIAL_TYPES, "ddpg")


@dataclass
class ExpertDatasetConfig:
    root: str = ""  # one or more recorded dataset folders, comma-separated (pass_left,pass_right)
    video_backend: str = "pyav"
    # torcs-record's --perturb-steer the settings were measured with (the presets: DART-style
    # demonstrations); datasets recorded otherwise get a warning at start-up. None: not checked.
    perturb_steer: float | None = None
    # and the --perturb-lane, --perturb-headway and --perturb-reaction (traffic: DART on the expert's
    # decisions), alike
    perturb_lane: float | None = None
    perturb_headway: float | None = None
    perturb_reaction: float | None = None
    # Also learn from each demonstration's mirror image (training/mirror.py): a corner's inside lane
    # in the other corner direction, a pass on the other side. Held in memory only; the datasets are
    # not changed. Read by the adversarial loop (BC initialisation, critic, posterior).
    mirror: bool = False


@dataclass
class TrainEnvConfig:
    task: str = "pass"
    backend: str = "embedded"
    num_envs: int = 10  # one per path of an iteration: the policy's forward pass batched over them
    # torcs (torcs_lerobot.envs.vector: workers holding several envs), async (gymnasium, one process per env),
    # sync, or ray: Ray actors holding num_envs / ray_workers envs each, on any node of a cluster (docs/ray.md)
    vectorization: str = "torcs"
    ray_address: str | None = None  # HOST:PORT of a Ray cluster's head; None: a local Ray instance
    ray_workers: int = 2  # rollout actors
    ray_cpus_per_worker: float = 1.0
    ray_timeout_s: float = 900.0  # a rollout call with no answer by then counts as lost and is driven again
    fps: int = 10  # the datasets' rate: 5 control steps of 20 ms per step
    max_frames: int = 60  # frames per rollout, the length of a demonstration
    image_size: tuple[int, int] = (110, 200)  # (height, width): the datasets' camera size
    # First rollout seed; None = just above the datasets' recorded seeds (all within TRAIN_SEEDS).
    first_seed: int | None = None


@dataclass
class BCInitConfig:
    checkpoint: str | None = None  # a torcs_bc pretrained_model folder to start the actor from
    steps: int = 2000  # else: supervised steps on the demonstrations before the loop (0 = none)
    batch_size: int = 64
    lr: float = 1e-3
    # Codes of a latent policy's BC steps: "random" (the official InfoGAIL code) or "inferred", labels
    # unseen: per demonstration by hard EM (bc_init.py); for causal_infogail per frame, `segments` runs
    # per demonstration by segmental k-means (segments.py). causal_infogail also takes "vae":
    # Directed-InfoGAIL's VAE pre-training (--loop.vae_*) instead of BC steps.
    codes: str = "inferred"
    segments: int = 2  # causal_infogail: sub-tasks per demonstration (mixed: a pass, then a corner)
    # causal_infogail: "fixed" when every demonstration drives its sub-task kinds in the same order
    # (mixed: always the pass first), so run j of a demonstration takes the j-th block of latent_dim /
    # segments codes; "free": any code in any run
    segment_order: str = "fixed"
    em_rounds: int = 5  # E-steps, spread evenly over `steps`
    # EM's start: k-means of the action sequences "as_recorded" (codes that tell mirror images apart,
    # as pass left / right) or "mirrored" (codes the same in a left- and a right-hand corner, as
    # inside / outside lane)
    kmeans: str = "as_recorded"
    posterior_steps: int = 300  # then Q(c | s, a) on the inferred codes
    # With inferred codes: a share of each BC batch from the first `first_frames` frames of every
    # demonstration (0 = frames drawn uniformly). Where the observation already shows the mode (the
    # lane taken, the side passed) the code adds nothing to the action, so most frames teach the
    # policy to ignore it; only the frames before the choice shows need it (turn: the first steering).
    first_frames: int = 0
    first_frames_share: float = 0.5


@dataclass
class AdversarialLoopConfig:
    iterations: int = 60
    paths_per_iteration: int = 10
    first_paths: int = 10  # the first iteration fills the replay buffer (official: 30)
    codes: str = "alternate"  # alternate 0,1,0,1 per rollout, or sample
    buffer_size: int = 75
    buffer_sample: int = 50
    critic_batch: int = 64
    critic_steps_first: int = 60
    critic_steps: int = 10
    posterior_batch: int = 64
    posterior_steps: int = 20
    # Q's cross-entropy on the rollouts' codes (InfoGAIL's) and on the demonstrations' inferred codes
    # (--loop.bc.codes=inferred; 0 = rollouts only, as in InfoGAIL). Any Q gives a lower bound on the
    # mutual information; one fitted to the demonstrations alone keeps each code's meaning even when
    # both codes' rollouts fall into one mode.
    posterior_rollout_weight: float = 1.0
    posterior_demo_weight: float = 1.0
    value_steps: int = 10
    value_batch: int = 64
    gamma: float = 0.95
    lam: float = 0.97
    update: str = "trpo"  # trpo or ppo
    trpo: TrpoConfig = field(default_factory=TrpoConfig)
    fisher_fraction: float = 0.25  # share of the steps the Fisher-vector products are computed on
    ppo_clip: float = 0.2
    ppo_epochs: int = 4
    ppo_batch: int = 128
    ppo_lr: float = 1e-4
    entropy_coef: float = 0.0
    # BC-regularised policy step: the surrogate minus bc_weight x the squared action error on a batch of
    # `bc_batch` demonstration frames (with their inferred codes). 0 = InfoGAIL's update alone. The
    # adversarial reward alone let the pass's merge back onto the slower car's line fade (docs/training.md).
    bc_weight: float = 0.0
    bc_batch: int = 128
    reward: RewardConfig = field(default_factory=RewardConfig)
    bc: BCInitConfig = field(default_factory=BCInitConfig)
    # Checkpoint selection on held-back training seeds (training/selection.py): checkpoints/best
    select: SelectionConfig = field(default_factory=SelectionConfig)
    # causal_infogail: VAE pre-training on windows of consecutive frames of the mixed runs
    vae_steps: int = 300
    vae_window: int = 10
    vae_batch: int = 16
    vae_lr: float = 3e-4  # Directed-InfoGAIL's Adam rate


@dataclass
class DdpgLoopConfig:
    """Off-policy schedule; gamma, tau and the learning rates are the policy's (--policy.gamma ...)."""

    steps: int = 20_000  # env steps
    warmup_steps: int = 1_000  # uniform-random actions first
    batch_size: int = 128
    buffer_size: int = 100_000
    noise_std: float = 0.1  # Gaussian exploration noise on the actor's action
    updates_per_step: int = 1
    log_every: int = 500  # env steps between metric rows


@dataclass
class TorcsTrainConfig:
    policy: PreTrainedConfig | None = None
    dataset: ExpertDatasetConfig = field(default_factory=ExpertDatasetConfig)
    env: TrainEnvConfig = field(default_factory=TrainEnvConfig)
    loop: AdversarialLoopConfig = field(default_factory=AdversarialLoopConfig)
    ddpg: DdpgLoopConfig = field(default_factory=DdpgLoopConfig)
    output_dir: str | None = None
    resume: bool = False
    seed: int = 1000
    save_freq: int = 10  # iterations (DDPG: metric rows) between checkpoints; the last is always saved
    # Wall-clock budget: stop after the iteration that passes it, and checkpoint (None: no limit).
    time_limit_min: float | None = None

    def validate(self) -> None:
        if self.policy is None:
            raise ValueError("give --policy.type (one of " + ", ".join(TYPES) + ")")
        if self.policy.type not in TYPES:
            raise ValueError(f"--policy.type={self.policy.type}: torcs-train trains {', '.join(TYPES)}")
        if not self.output_dir:
            raise ValueError("give --output_dir (checkpoints and metrics go there)")
        out = Path(self.output_dir)
        if self.resume and not (out / "checkpoints" / "last").exists():
            raise ValueError(f"--resume=true but {out}/checkpoints/last does not exist: train first or drop --resume")
        if not self.resume and (out / "checkpoints").exists():
            raise ValueError(f"--output_dir {out} already holds checkpoints: pass --resume=true or a new folder")
        if self.policy.type != "ddpg" and not self.dataset.root:
            raise ValueError("give --dataset.root: the recorded demonstrations (comma-separated folders)")
        if self.loop.update not in ("trpo", "ppo"):
            raise ValueError(f"--loop.update={self.loop.update}: choose trpo or ppo")
        if self.loop.bc.kmeans not in ("as_recorded", "mirrored"):
            raise ValueError(f"--loop.bc.kmeans={self.loop.bc.kmeans}: choose as_recorded or mirrored")
        causal = self.policy.type == "causal_infogail"
        if self.loop.bc.codes not in ("random", "inferred", *(("vae",) if causal else ())):
            raise ValueError(f"--loop.bc.codes={self.loop.bc.codes}: choose random or inferred"
                             + (" or vae" if causal else " (vae: causal_infogail only)"))  # fmt: skip
        if self.loop.bc.segments < 1:
            raise ValueError(f"--loop.bc.segments={self.loop.bc.segments}: give 1 or more runs per demonstration")
        if self.loop.bc.segment_order not in ("fixed", "free"):
            raise ValueError(f"--loop.bc.segment_order={self.loop.bc.segment_order}: choose fixed or free")
        if causal and self.loop.bc.codes == "inferred":  # the segmentation's codes (not the VAE's)
            run_codes(self.policy.latent_dim, self.loop.bc.segments, self.loop.bc.segment_order == "fixed")
        if self.loop.bc.first_frames < 0 or not 0.0 <= self.loop.bc.first_frames_share <= 1.0:
            raise ValueError(
                f"--loop.bc.first_frames={self.loop.bc.first_frames} and --loop.bc.first_frames_share="
                f"{self.loop.bc.first_frames_share}: give frames >= 0 and a share in [0, 1]"
            )
        if self.loop.bc_weight < 0 or self.loop.bc_batch < 1:
            raise ValueError(f"--loop.bc_weight={self.loop.bc_weight} and --loop.bc_batch={self.loop.bc_batch}: "
                             "give a weight >= 0 and a batch of 1 or more")  # fmt: skip
        self.loop.select.validate()
        if self.loop.codes not in ("alternate", "sample"):
            raise ValueError(f"--loop.codes={self.loop.codes}: choose alternate or sample")
        check_task(self.env.task)
        if self.env.vectorization not in VECTORIZATIONS:
            raise ValueError(f"--env.vectorization={self.env.vectorization}: choose one of {', '.join(VECTORIZATIONS)}")
        if self.env.vectorization == "ray":
            if self.policy.type == "ddpg":
                raise ValueError("--env.vectorization=ray: DDPG steps its envs one step at a time; use torcs or sync")
            check_ray_installed("--env.vectorization")
            if self.env.ray_workers < 1 or self.env.ray_cpus_per_worker <= 0:
                raise ValueError(
                    f"--env.ray_workers={self.env.ray_workers} and --env.ray_cpus_per_worker="
                    f"{self.env.ray_cpus_per_worker}: give 1 or more workers and a positive CPU share"
                )
        symmetric = getattr(self.policy, "mirror_symmetric", False) and getattr(self.policy, "latent_dim", 0) > 0
        if symmetric and family_of(self.env.task) not in ("turn", "lap"):
            raise ValueError(
                f"--policy.mirror_symmetric with codes on --env.task={self.env.task}: a code must mean the same in "
                "the mirror (a corner's inside lane), and this task's codes may name a side, which a mirror-"
                "averaged policy would drive as the average of both; use it on turn, or without codes"
            )
        if self.dataset.mirror and self.policy.type == "ddpg":
            raise ValueError("--dataset.mirror: DDPG learns from the env, not from the demonstrations; leave it off")
        if self.dataset.root:  # DDPG reads no frames: its camera size is free
            image_size = None if self.policy.type == "ddpg" else self.env.image_size
            perturbations = {key: getattr(self.dataset, key) for key in PERTURBATIONS}
            check_demonstrations(self.dataset.root, self.env.task, image_size, self.env.fps, perturbations)
