"""The policy types on batches of a recorded pass_left + pass_right dataset: what reaches the model,
gradients, learning on a fixed batch, save/load, action bounds, and the online-loop API."""

from __future__ import annotations

import logging
import urllib.error

import lerobot_policy_torcs
import pytest
import torch
from _policy_fixtures import MERGED_REPO, pass_datasets  # noqa: F401  (session fixture)
from lerobot_policy_torcs.common.actor import one_hot
from lerobot_policy_torcs.common.config import ACTION_KEY, FEATURES_KEY, IMAGE_KEY, SENSORS_KEY, STATE_KEY

TYPES = lerobot_policy_torcs.POLICY_TYPES
ADVERSARIAL = ("gail", "infogail", "causal_infogail")
LATENT = ("infogail", "causal_infogail")
# Keys every LeRobot transition carries back into the batch, with their empty defaults.
TRANSITION_DEFAULTS = {"next.reward": 0.0, "next.done": False, "next.truncated": False, "info": {}}


@pytest.fixture(scope="module")
def dataset(pass_datasets):  # noqa: F811
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(MERGED_REPO, root=pass_datasets["merged"], video_backend="pyav")


@pytest.fixture(scope="module")
def raw_batch(dataset):
    """16 frames drawn from both datasets: both latent labels and both task texts are present."""
    indices = list(range(0, len(dataset), len(dataset) // 16))[:16]
    items = [dataset[i] for i in indices]
    batch = {key: torch.stack([item[key] for item in items]) for key in items[0] if key != "task"}
    batch["task"] = [item["task"] for item in items]
    assert set(batch["latent_label"].flatten().tolist()) == {0, 1}
    return batch


def build(policy_type: str, dataset, **overrides):
    """A policy made by LeRobot's factory from the dataset, and its processors. Adversarial types get
    a 24x24 critic image (the default is 50x50) to keep the tests quick."""
    from lerobot.policies.factory import make_policy, make_policy_config, make_pre_post_processors

    torch.manual_seed(0)
    if policy_type in ADVERSARIAL:
        overrides = {"critic_image_size": (24, 24), **overrides}
    config = make_policy_config(policy_type, device="cpu", push_to_hub=False, **overrides)
    policy = make_policy(config, ds_meta=dataset.meta)
    preprocessor, postprocessor = make_pre_post_processors(config, dataset_stats=dataset.meta.stats)
    return policy, preprocessor, postprocessor


def clone(batch: dict) -> dict:
    return {k: (v.clone() if isinstance(v, torch.Tensor) else list(v)) for k, v in batch.items()}


@pytest.mark.parametrize("policy_type", TYPES)
def test_only_declared_inputs_reach_the_model(policy_type, dataset, raw_batch):
    policy, preprocessor, _ = build(policy_type, dataset)
    batch = preprocessor(clone(raw_batch))
    declared = set(policy.config.input_features)
    assert declared == ({SENSORS_KEY} if policy_type == "ddpg" else {IMAGE_KEY, STATE_KEY})
    assert "latent_label" not in batch and "task" not in batch and "task_index" not in batch
    assert set(batch) - set(TRANSITION_DEFAULTS) == declared | {ACTION_KEY}, sorted(batch)
    for key, default in TRANSITION_DEFAULTS.items():
        assert batch[key] == default
    texts = set(raw_batch["task"])
    assert not any(
        isinstance(v, (str, list)) and (set(v) & texts if isinstance(v, list) else v in texts) for v in batch.values()
    )
    assert torch.equal(batch[ACTION_KEY], raw_batch[ACTION_KEY])  # actions stay in physical units


@pytest.mark.parametrize("policy_type", TYPES)
def test_gradients_reach_the_actor_and_the_loss_falls(policy_type, dataset, raw_batch):
    policy, preprocessor, _ = build(policy_type, dataset)
    batch = preprocessor(clone(raw_batch))
    batch = {k: v[:8] if isinstance(v, torch.Tensor) else v for k, v in batch.items()}
    policy.train()
    loss, info = policy.forward(batch)
    loss.backward()
    params = list(policy.get_optim_params())
    assert params and all(
        p.grad is not None and torch.isfinite(p.grad).all()
        for p in params
        if p.requires_grad and p is not getattr(policy, "log_std", None)
    )
    optimizer = torch.optim.Adam(params, lr=1e-3)
    first = loss.item()
    for _ in range(40):  # the CPU-sized default networks halve it in about 20 steps
        optimizer.zero_grad()
        loss, _ = policy.forward(batch)
        loss.backward()
        optimizer.step()
    assert loss.item() < 0.5 * first, (first, loss.item())


def comparable_outputs(policy, batch) -> dict[str, torch.Tensor]:
    """Every output of the type's API on `batch` with a fixed code."""
    latent = torch.eye(2)[torch.arange(len(batch[ACTION_KEY])) % 2] if policy.name in LATENT else None
    if policy.name == "ddpg":
        return {
            "actor": policy.actor(batch),
            "q": policy.q_value(batch, batch[ACTION_KEY]),
            "target_q": policy.target_q_value(batch, batch[ACTION_KEY]),
        }
    out = {"action": policy.select_action(batch, latent)}
    if policy.name in ADVERSARIAL:
        out |= {
            "log_prob": policy.log_prob(batch, latent, batch[ACTION_KEY]),
            "value": policy.value(batch, latent),
            "critic": policy.critic_score(batch, batch[ACTION_KEY]),
        }
    if policy.name in LATENT:
        out["posterior"] = policy.posterior_logits(batch, batch[ACTION_KEY], latent)
    return out


@pytest.mark.parametrize("policy_type", TYPES)
def test_save_and_load_round_trip_bit_identically(policy_type, dataset, raw_batch, tmp_path):
    policy, preprocessor, _ = build(policy_type, dataset)
    batch = preprocessor(clone(raw_batch))
    policy.eval()
    policy.save_pretrained(tmp_path / "a")
    loaded = type(policy).from_pretrained(tmp_path / "a")
    assert loaded.config == policy.config
    reference, state = policy.state_dict(), loaded.state_dict()
    assert reference.keys() == state.keys() and all(torch.equal(reference[k], state[k]) for k in reference)
    with torch.no_grad():
        expected, got = comparable_outputs(policy, batch), comparable_outputs(loaded, batch)
    assert all(torch.equal(expected[k], got[k]) for k in expected)
    loaded.save_pretrained(tmp_path / "b")
    for name in ("model.safetensors", "config.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


@pytest.mark.parametrize(
    ("policy_type", "overrides"), [(t, {}) for t in TYPES] + [("gail", {"stochastic_actions": True})]
)
def test_select_action_shapes_and_bounds(policy_type, overrides, dataset, raw_batch):
    policy, preprocessor, postprocessor = build(policy_type, dataset, **overrides)
    batch = preprocessor(clone(raw_batch))
    policy.eval()
    policy.reset()
    action = postprocessor(policy.select_action(batch))
    assert action.shape == (16, 3) and action.dtype == torch.float32
    assert (action[:, 0].abs() <= 1).all() and ((action[:, 1:] >= 0) & (action[:, 1:] <= 1)).all()
    if policy_type in LATENT:
        code = policy.current_latent
        assert code.shape[1] == 2 and torch.equal(code.sum(1), torch.ones(len(code)))


@pytest.mark.parametrize("policy_type", ADVERSARIAL)
def test_adversarial_api(policy_type, dataset, raw_batch):
    policy, preprocessor, _ = build(policy_type, dataset, gradient_penalty=10.0)
    batch = preprocessor(clone(raw_batch))
    n = len(batch[ACTION_KEY])
    latent = policy.sample_latent(n)
    if policy_type == "gail":
        assert latent is None and policy.posterior_parameters() == []
        with pytest.raises(ValueError, match="no latent code"):
            policy.posterior_logits(batch, batch[ACTION_KEY])
    else:
        assert latent.shape == (n, 2) and torch.equal(latent.sum(1), torch.ones(n))
    dist = policy.action_distribution(batch, latent)
    assert dist.sample().shape == (n, 3)
    for value in (
        policy.log_prob(batch, latent, batch[ACTION_KEY]),
        policy.entropy(batch, latent),
        policy.value(batch, latent),
        policy.critic_score(batch, batch[ACTION_KEY]),
    ):
        assert value.shape == (n,) and torch.isfinite(value).all()
    fake = {**batch, ACTION_KEY: dist.sample()}
    loss, info = policy.critic_loss(batch, fake)
    loss.backward()
    assert info["gradient_penalty"] > 0 and all(p.grad is not None for p in policy.critic_parameters())
    groups = [
        policy.actor_parameters(),
        policy.value_parameters(),
        policy.critic_parameters(),
        policy.posterior_parameters(),
    ]
    ids = [{id(p) for p in g} for g in groups]
    assert all(not (a & b) for i, a in enumerate(ids) for b in ids[i + 1 :])  # disjoint groups


def test_brake_log_std_init_sets_the_brake_noise_alone(dataset):
    policy, _, _ = build("gail", dataset, log_std_init=-3.0, brake_log_std_init=-7.0)
    assert policy.log_std.tolist() == pytest.approx([-3.0, -3.0, -7.0])
    assert build("gail", dataset)[0].log_std.tolist() == pytest.approx([-3.0] * 3)


@pytest.mark.parametrize("policy_type", ["gail", "infogail"])
def test_fisher_from_the_mean_jacobians_is_the_kl_hessian(policy_type, dataset, raw_batch):
    """TRPO's cheap Fisher-vector product (two matrix products on the mean's per-step Jacobians)
    equals the double backward of the mean KL, on the real networks, log_std included."""
    from torcs_lerobot.training.fisher import gaussian_fisher_product, mean_jacobians
    from torcs_lerobot.training.trpo import kl_hessian_product

    policy, preprocessor, _ = build(policy_type, dataset)
    batch = preprocessor(clone(raw_batch))
    batch = {k: v[:6] for k, v in batch.items() if isinstance(v, torch.Tensor)}
    latent = policy.sample_latent(6)
    with torch.no_grad():
        policy.log_std.copy_(torch.tensor([-3.0, -2.0, -1.0]))  # a different variance per dimension
        old = policy.action_distribution(batch, latent)
    params = policy.actor_parameters()
    kl = torch.distributions.kl_divergence(old, policy.action_distribution(batch, latent)).mean()
    reference = kl_hessian_product(kl, params)
    product = gaussian_fisher_product(mean_jacobians(policy, batch, latent), policy.log_std)
    torch.manual_seed(1)
    for _ in range(2):
        v = torch.randn(sum(p.numel() for p in params))
        expected, got = reference(v), product(v)
        assert got.shape == expected.shape
        assert torch.allclose(got, expected, rtol=1e-3, atol=1e-6 * float(expected.abs().max()))
        assert float((got - expected).norm() / expected.norm()) < 1e-4


def test_weight_clipping_and_critic_learns_to_separate(dataset, raw_batch):
    policy, preprocessor, _ = build("gail", dataset, critic_clip=0.05)
    batch = preprocessor(clone(raw_batch))
    fake = {**batch, ACTION_KEY: torch.rand_like(batch[ACTION_KEY])}
    optimizer = torch.optim.RMSprop(policy.critic_parameters(), lr=1e-3)
    for _ in range(12):
        optimizer.zero_grad()
        loss, info = policy.critic_loss(batch, fake)
        loss.backward()
        optimizer.step()
        policy.clip_critic_weights()
    assert max(p.abs().max() for p in policy.critic_parameters()) <= 0.05
    assert info["wasserstein"] > 0  # expert pairs score higher than random actions


def test_infogail_posterior_learns_the_codes_and_the_latent_is_fixed_for_eval(dataset, raw_batch):
    policy, preprocessor, _ = build("infogail", dataset, latent_code=1)
    batch = preprocessor(clone(raw_batch))
    codes = torch.eye(2)[raw_batch["latent_label"].flatten()]  # a stand-in code per frame, for the test only
    optimizer = torch.optim.Adam(policy.posterior_parameters(), lr=1e-3)
    first = policy.posterior_loss(batch, batch[ACTION_KEY], codes).item()
    for _ in range(40):
        optimizer.zero_grad()
        loss = policy.posterior_loss(batch, batch[ACTION_KEY], codes)
        loss.backward()
        optimizer.step()
    assert loss.item() < 0.5 * first
    policy.reset(batch_size=3)
    assert torch.equal(policy.current_latent, torch.tensor([[0.0, 1.0]] * 3))


def test_frames_downsampled_once_score_as_the_full_frames(dataset, raw_batch):
    """The loop downsamples each frame once for critic and posterior (buffer.downsampled_for_critic);
    they must read those frames as they read the full ones, up to the uint8 rounding."""
    from torcs_lerobot.training.buffer import downsampled_for_critic
    from torcs_lerobot.training.factory import Batcher

    policy, preprocessor, _ = build("infogail", dataset)
    policy.eval()
    frames = (raw_batch[IMAGE_KEY] * 255).round().to(torch.uint8).numpy()
    observations = {IMAGE_KEY: frames, STATE_KEY: raw_batch[STATE_KEY].numpy()}
    small = downsampled_for_critic(observations, policy.config.critic_image_size)
    assert small[IMAGE_KEY].shape == (16, 3, 24, 24) and small[IMAGE_KEY].dtype == frames.dtype
    assert small[STATE_KEY] is observations[STATE_KEY]  # shared, not copied
    batch_of = Batcher(preprocessor, torch.device("cpu"))
    full, down = batch_of(observations, raw_batch[ACTION_KEY]), batch_of(small, raw_batch[ACTION_KEY])
    latent = torch.eye(2)[torch.arange(16) % 2]
    with torch.no_grad():
        for score in (lambda b: policy.critic_score(b, b[ACTION_KEY]),
                      lambda b: policy.posterior_logits(b, b[ACTION_KEY], latent)):  # fmt: skip
            reference, other = score(full), score(down)
            shuffled = score({**full, IMAGE_KEY: full[IMAGE_KEY].roll(1, dims=0)})  # another frame: the scale
            assert (other - reference).abs().max() < 0.05 * (shuffled - reference).abs().max()


def test_causal_vae_pretraining_falls_and_codes_are_chosen_online(dataset):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    policy, preprocessor, _ = build("causal_infogail", dataset)
    sequences = LeRobotDataset(
        MERGED_REPO,
        root=dataset.root,
        video_backend="pyav",
        delta_timestamps={k: [0.0, 0.1, 0.2] for k in (IMAGE_KEY, STATE_KEY, ACTION_KEY)},
    )
    items = [sequences[i] for i in (5, 130)]  # one window of each side
    raw = {k: torch.stack([item[k] for item in items]) for k in (IMAGE_KEY, STATE_KEY, ACTION_KEY)}
    b, t = raw[ACTION_KEY].shape[:2]
    flat = preprocessor({k: v.flatten(0, 1) for k, v in raw.items()})
    sequence = {k: flat[k].unflatten(0, (b, t)) for k in (IMAGE_KEY, STATE_KEY, ACTION_KEY)}
    assert policy.gumbel_temperature(0) == pytest.approx(5.0) and policy.gumbel_temperature(10**6) == pytest.approx(0.1)
    optimizer = torch.optim.Adam(policy.vae_parameters(), lr=1e-3)
    losses = []
    for step in range(15):
        optimizer.zero_grad()
        loss, info = policy.vae_loss(sequence, policy.gumbel_temperature(step * 100))
        loss.backward()
        optimizer.step()
        losses.append(float(loss))
    assert losses[-1] < losses[0] - 0.5 and set(info) == {"reconstruction", "kl"}
    step = {k: v[:, 0] for k, v in sequence.items()}
    policy.reset()
    assert policy.current_latent is None
    policy.select_action(step)
    first = policy.current_latent
    assert first.shape == (b, 2) and torch.equal(first.sum(1), torch.ones(b))
    assert torch.equal(policy.choose_latent(step, first).sum(1), torch.ones(b))


def test_causal_posterior_training_swaps_previous_codes_only_where_there_is_one(dataset, raw_batch):
    """previous_code_noise replaces some c_{t-1} by random codes while Q is fitted (train mode), never
    an episode start's zeros and never in eval mode."""
    policy, preprocessor, _ = build("causal_infogail", dataset, previous_code_noise=0.9)
    batch = preprocessor(clone(raw_batch))
    latent = one_hot(raw_batch["latent_label"].flatten(), 2)
    previous = one_hot(1 - raw_batch["latent_label"].flatten(), 2)
    starts = torch.zeros_like(previous)
    with torch.no_grad():
        policy.eval()
        exact = policy.posterior_loss(batch, batch[ACTION_KEY], latent, previous)
        at_start = policy.posterior_loss(batch, batch[ACTION_KEY], latent, starts)
        policy.train()
        noisy = [policy.posterior_loss(batch, batch[ACTION_KEY], latent, previous) for _ in range(3)]
        assert torch.equal(policy.posterior_loss(batch, batch[ACTION_KEY], latent, starts), at_start)
    assert all(not torch.equal(loss, exact) for loss in noisy)
    with pytest.raises(ValueError, match="previous_code_noise"):
        build("causal_infogail", dataset, previous_code_noise=1.0)


def test_ddpg_reads_the_29_variables_by_name_and_updates_targets(dataset, raw_batch):
    from torcs_lerobot.sim import SCR_VECTOR_NAMES

    policy, preprocessor, _ = build("ddpg", dataset)
    assert len(policy.config.state_variables) == 29
    sensors = torch.zeros(1, len(SCR_VECTOR_NAMES))
    sensors[0, SCR_VECTOR_NAMES.index("rpm")] = 5000.0
    sensors[0, SCR_VECTOR_NAMES.index("opponents_3")] = 123.0  # not a DDPG variable
    state = policy.state({SENSORS_KEY: sensors})
    assert state.shape == (1, 29) and state[0, -1] == 0.5 and state[0, :-1].abs().sum() == 0
    batch = preprocessor(clone(raw_batch))
    reward, done = torch.ones(16), torch.zeros(16)
    optimizer = torch.optim.Adam(policy.critic_parameters(), lr=1e-3)
    for _ in range(5):
        optimizer.zero_grad()
        policy.td_loss(batch, batch[ACTION_KEY], reward, batch, done).backward()
        optimizer.step()
    before = [p.clone() for p in policy.critic_target.parameters()]
    policy.soft_update_targets(tau=0.5)
    for old, new, net in zip(before, policy.critic_target.parameters(), policy.critic_net.parameters(), strict=True):
        assert torch.allclose(new, 0.5 * old + 0.5 * net)
    policy.actor_loss(batch).backward()
    assert all(p.grad is not None for p in policy.actor_parameters())


def test_resnet50_is_cut_after_res4():
    from lerobot_policy_torcs.common.encoders import ResNet50Res4

    encoder = ResNet50Res4(weights=None)
    features = encoder(torch.zeros(1, 3, 110, 200))
    assert features.shape == (1, 1024, 7, 13)  # Keras activation_40 for a 110x200 frame
    assert not any(p.requires_grad for p in encoder.parameters()) and not encoder.train().training


def test_resnet50_weights_unavailable_uses_the_configured_fallback(dataset, monkeypatch, caplog, tmp_path):
    from torchvision.models import ResNet50_Weights

    def offline(self, *args, **kwargs):
        raise urllib.error.URLError("Name or service not known")

    monkeypatch.setattr(type(ResNet50_Weights.IMAGENET1K_V1), "get_state_dict", offline)
    with caplog.at_level(logging.WARNING):
        policy, _, _ = build("torcs_bc", dataset, encoder="resnet50")
    assert policy.config.encoder == "cnn" and policy.frozen_encoder is None
    lines = [r.getMessage() for r in caplog.records if "ResNet-50" in r.getMessage()]
    assert len(lines) == 1 and "using the cnn fallback" in lines[0]
    # A resnet50 checkpoint holds its frozen weights: loading it fetches nothing.
    resnet, _, _ = build("torcs_bc", dataset, encoder="resnet50", encoder_weights=None)
    resnet.config.encoder_weights = "IMAGENET1K_V1"
    resnet.save_pretrained(tmp_path)
    loaded = type(resnet).from_pretrained(tmp_path)
    assert loaded.config.encoder == "resnet50" and loaded.config.encoder_weights == "IMAGENET1K_V1"
    expected, got = resnet.state_dict(), loaded.state_dict()
    assert expected.keys() == got.keys() and all(torch.equal(expected[k], got[k]) for k in expected)


def test_frozen_features_cache_per_dataset(dataset, raw_batch, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot_policy_torcs.common.feature_cache import FeatureCache, build_feature_cache

    policy, preprocessor, _ = build("infogail", dataset, encoder="resnet50", encoder_weights=None)
    first_episode = LeRobotDataset(MERGED_REPO, root=dataset.root, episodes=[0], video_backend="pyav")
    path = build_feature_cache(policy, preprocessor, first_episode, tmp_path / "features.safetensors", batch_size=30)
    cache = FeatureCache(path)
    assert len(cache) == first_episode.num_frames == 60
    frames = raw_batch["index"].flatten() < 60
    raw = {k: (v[frames] if isinstance(v, torch.Tensor) else v) for k, v in raw_batch.items() if k != "task"}
    batch = preprocessor(raw)
    cached = {**batch, FEATURES_KEY: cache.lookup(raw["index"])}
    latent = policy.sample_latent(int(frames.sum()))
    with torch.no_grad():
        assert torch.allclose(policy.mean_action(cached, latent), policy.mean_action(batch, latent), atol=1e-3)
    with pytest.raises(KeyError, match="not in the feature cache"):
        cache.lookup(torch.tensor([10**6]))


def test_constant_state_columns_stay_bounded_after_normalisation(dataset, raw_batch):
    """speedZ, the previous brakes and damage never vary in the demonstrations (std 0): a policy's
    first brake or scratch must still reach the model as a moderate number, not as 1e7."""
    from lerobot_policy_torcs.common.processor import MIN_STATE_STD

    constant = torch.as_tensor(dataset.meta.stats[STATE_KEY]["std"]) < 1e-6
    assert constant.any()  # the case this guards against is in the recorded data
    _, preprocessor, _ = build("torcs_bc", dataset)
    batch = clone(raw_batch)
    batch[STATE_KEY][:, constant] += 1.0  # one unit away from what the demonstrations always held
    state = preprocessor(batch)[STATE_KEY]
    torch.testing.assert_close(state[:, constant], torch.full_like(state[:, constant], 1.0 / MIN_STATE_STD))


def test_state_sensors_join_the_auxiliary_vector_normalised(dataset, raw_batch, tmp_path):
    """--policy.state_sensors appends named SCR variables, standardised, to observation.state; the
    processor saves and loads with the policy, and an unknown name is one clear error."""
    from lerobot.processor import PolicyProcessorPipeline

    from torcs_lerobot.sim import SCR_VECTOR_NAMES

    names = ("track_9", "trackPos", "angle")
    policy, preprocessor, _ = build("infogail", dataset, latent_dim=2, state_sensors=names)
    assert set(policy.config.input_features) == {IMAGE_KEY, STATE_KEY, SENSORS_KEY}
    assert policy.config.state_dim == raw_batch[STATE_KEY].shape[1] + len(names)
    batch = preprocessor(clone(raw_batch))
    assert SENSORS_KEY not in batch and batch[STATE_KEY].shape == (16, policy.config.state_dim)
    stats = dataset.meta.stats[SENSORS_KEY]
    columns = [SCR_VECTOR_NAMES.index(name) for name in names]
    mean, std = (torch.as_tensor(stats[k], dtype=torch.float32)[columns] for k in ("mean", "std"))
    expected = (raw_batch[SENSORS_KEY][:, columns] - mean) / torch.clamp(std, min=0.1)
    torch.testing.assert_close(batch[STATE_KEY][:, -len(names) :], expected, rtol=1e-4, atol=1e-4)
    with torch.no_grad():
        assert policy.select_action(batch).shape == (16, 3)

    preprocessor.save_pretrained(tmp_path, config_filename="pre.json")
    loaded = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename="pre.json")
    torch.testing.assert_close(loaded(clone(raw_batch))[STATE_KEY], batch[STATE_KEY])
    with pytest.raises(ValueError, match=r"state_sensors: \['track_99'\] are not SCR variables"):
        build("infogail", dataset, state_sensors=("track_99",))


def test_previous_actions_false_holds_the_action_history_at_its_mean(dataset, raw_batch, tmp_path):
    """--policy.previous_actions=false: whatever the t-1 and t-2 actions, the model sees their
    demonstration mean (0 after normalisation), the rest of the state unchanged; saved and loaded with it."""
    from lerobot.processor import PolicyProcessorPipeline

    from torcs_lerobot.envs.torcs_env import AUX_NAMES

    history = [AUX_NAMES.index(f"{a}_t-{t}") for t in (1, 2) for a in ("steer", "accel", "brake")]
    policy, preprocessor, _ = build("torcs_bc", dataset, previous_actions=False, state_sensors=("trackPos",))
    assert policy.config.held_state_columns == history
    _, keeping, _ = build("torcs_bc", dataset, state_sensors=("trackPos",))
    batch = clone(raw_batch)
    batch[STATE_KEY][:, history] = torch.randn(len(batch[STATE_KEY]), len(history))
    held, kept = preprocessor(clone(batch))[STATE_KEY], keeping(clone(batch))[STATE_KEY]
    assert torch.equal(held[:, history], torch.zeros_like(held[:, history]))
    assert not torch.equal(kept[:, history], torch.zeros_like(kept[:, history]))
    others = [i for i in range(held.shape[1]) if i not in history]
    torch.testing.assert_close(held[:, others], kept[:, others])
    preprocessor.save_pretrained(tmp_path, config_filename="pre.json")
    loaded = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename="pre.json")
    torch.testing.assert_close(loaded(clone(batch))[STATE_KEY], held)


def test_fovea_reads_its_band_at_full_resolution_beside_the_downsampled_frame(dataset, raw_batch, tmp_path):
    """--policy.view_size / --policy.fovea: the CNN sees the frame downsampled, the fovea only its band, at
    the recorded resolution; the policy saves and loads with them; a bad band or encoder is one clear error."""
    from lerobot_policy_torcs.common.encoders import fovea_box

    band = (0.25, 0.5, 0.25, 0.75)
    policy, preprocessor, _ = build("infogail", dataset, latent_dim=2, view_size=(16, 24), fovea=band)
    height, width = policy.config.image_shape[1:]
    top, bottom, left, right = fovea_box(height, width, band)
    assert (top, bottom, left, right) == (8, 16, 12, 36)  # the tests' 32x48 frames
    batch = preprocessor(clone(raw_batch))
    fovea = policy.actor.fovea
    inside, outside = ({**batch, IMAGE_KEY: batch[IMAGE_KEY].clone()} for _ in range(2))
    inside[IMAGE_KEY][:, :, top:bottom, left:right] += 1.0
    outside[IMAGE_KEY][:, :, bottom:, :] += 1.0
    latent = one_hot(torch.zeros(16, dtype=torch.long), 2)
    with torch.no_grad():
        reference = fovea(batch[IMAGE_KEY])
        assert not torch.allclose(fovea(inside[IMAGE_KEY]), reference)
        assert torch.equal(fovea(outside[IMAGE_KEY]), reference)
        # ... while the downsampled whole frame still sees the change outside the band
        assert not torch.equal(policy.mean_action(outside, latent), policy.mean_action(batch, latent))
        assert policy.select_action(batch).shape == (16, 3)
    policy.save_pretrained(tmp_path / "fovea")
    loaded = type(policy).from_pretrained(tmp_path / "fovea")
    assert loaded.config.fovea == band and loaded.config.view_size == (16, 24)
    with torch.no_grad():
        torch.testing.assert_close(loaded.mean_action(batch, latent), policy.mean_action(batch, latent))

    with pytest.raises(ValueError, match=r"bad --policy.fovea=\[0.5, 0.25, 0.25, 0.75\]: give \[top,bottom"):
        build("torcs_bc", dataset, fovea=(0.5, 0.25, 0.25, 0.75))
    with pytest.raises(ValueError, match=r"holds no pixel of a 32x48 frame: widen it"):
        build("torcs_bc", dataset, fovea=(0.5, 0.51, 0.25, 0.75))
    with pytest.raises(ValueError, match="--policy.fovea work with --policy.encoder=cnn"):
        build("torcs_bc", dataset, fovea=band, encoder="resnet50")
