"""`causal_infogail`: sub-task codes chosen online by an encoder Q(c_t | s_t, a_t, c_{t-1}).

Directed-InfoGAIL (Sharma et al. 2019): the codes form a chain c_{t-1} -> c_t. The encoder is the
posterior network with the previous code as an extra input; the decoder is the policy itself,
pi(a_t | s_t, c_t). `vae_loss` pre-trains both on demonstration sequences: the encoder's code,
drawn with the Gumbel-softmax trick, must let the decoder reconstruct the action, and a KL term keeps
the code's distribution near the sticky prior p(c_t | c_{t-1}). Online, `choose_latent` picks c_t.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor

from lerobot_policy_torcs.causal_infogail.configuration_causal_infogail import CausalInfoGAILConfig
from lerobot_policy_torcs.common.actor import one_hot
from lerobot_policy_torcs.common.config import ACTION_KEY, IMAGE_KEY, STATE_KEY
from lerobot_policy_torcs.infogail.modeling_infogail import InfoGAILPolicy


class CausalInfoGAILPolicy(InfoGAILPolicy):
    config_class = CausalInfoGAILConfig
    name = "causal_infogail"

    def _posterior_extra_dim(self) -> int:
        return self.config.latent_dim

    def posterior_logits(self, batch: dict[str, Tensor], action: Tensor, prev_latent: Tensor | None = None) -> Tensor:
        """(B,K) logits of Q(c_t | image, aux, a_t, c_{t-1}); prev_latent None = the episode's start (zeros)."""
        if prev_latent is None:
            prev_latent = action.new_zeros(len(action), self.config.latent_dim)
        return self.posterior(batch[IMAGE_KEY], batch[STATE_KEY], action, prev_latent)

    def posterior_loss(self, batch: dict[str, Tensor], action: Tensor, latent: Tensor, prev_latent=None) -> Tensor:
        """Q's cross-entropy; in training, `previous_code_noise` of the rows that have a c_{t-1} get a
        random code instead, so that Q reads the switch from s_t and a_t rather than copying c_{t-1}."""
        noise = self.config.previous_code_noise
        if self.training and noise > 0 and prev_latent is not None:
            k = self.config.latent_dim
            swap = (torch.rand(len(prev_latent), device=prev_latent.device) < noise) & (prev_latent.sum(dim=1) > 0)
            random_codes = one_hot(torch.randint(0, k, (len(prev_latent),), device=prev_latent.device), k)
            prev_latent = torch.where(swap[:, None], random_codes, prev_latent)
        return super().posterior_loss(batch, action, latent, prev_latent)

    # -- online code choice ---------------------------------------------------------------------
    @torch.no_grad()
    def choose_latent(self, batch: dict[str, Tensor], prev_latent: Tensor | None) -> Tensor:
        """(B,K) one-hot c_t: propose a_t with the uniform code, then c_t = argmax Q(c | s_t, a_t, c_{t-1})."""
        k = self.config.latent_dim
        n = len(batch[STATE_KEY])
        proposal = self.mean_action(batch, batch[STATE_KEY].new_full((n, k), 1.0 / k))
        return one_hot(self.posterior_logits(batch, proposal, prev_latent).argmax(dim=1), k)

    def reset(self, batch_size: int = 1) -> None:
        """Codes are chosen step by step; a fixed `latent_code` still pins them for evaluation."""
        if self.config.latent_code is not None:
            super().reset(batch_size)
        else:
            self.current_latent = None

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], latent: Tensor | None = None, **kwargs) -> Tensor:
        """With no fixed code, c_t comes from the encoder and is kept in `current_latent`."""
        if latent is None and self.config.latent_code is None:
            n = len(batch[STATE_KEY])
            prev = self.current_latent if self.current_latent is not None and len(self.current_latent) == n else None
            self.current_latent = latent = self.choose_latent(batch, prev)
        return super().select_action(batch, latent)

    # -- VAE pre-training -----------------------------------------------------------------------
    def gumbel_temperature(self, step: int) -> float:
        """Exponential annealing from gumbel_temperature_start to _end over gumbel_anneal_steps."""
        c = self.config
        fraction = min(max(step, 0) / max(c.gumbel_anneal_steps, 1), 1.0)
        return math.exp(
            math.log(c.gumbel_temperature_start) * (1 - fraction) + math.log(c.gumbel_temperature_end) * fraction
        )

    def prior(self, prev_latent: Tensor | None, batch_size: int) -> Tensor:
        """(B,K) p(c_t | c_{t-1}): uniform at the start, else keep the previous code with prior_stay."""
        k, stay = self.config.latent_dim, self.config.prior_stay
        if prev_latent is None:
            return torch.full((batch_size, k), 1.0 / k, device=self._device())
        return stay * prev_latent + (1 - stay) / (k - 1) * (1 - prev_latent)

    def vae_loss(self, sequence: dict[str, Tensor], temperature: float) -> tuple[Tensor, dict]:
        """Negative ELBO per step on (B,T,...) demonstration sequences of image, state and action:
        -log pi(a_t | s_t, c_t) + kl_weight * KL(q(c_t | s_t, a_t, c_{t-1}) || p(c_t | c_{t-1})),
        c_t ~ Gumbel-softmax(q, temperature)."""
        steps = sequence[ACTION_KEY].shape[1]
        prev = None
        reconstruction = kl = 0.0
        for t in range(steps):
            step = {key: sequence[key][:, t] for key in (IMAGE_KEY, STATE_KEY, ACTION_KEY)}
            logits = self.posterior_logits(step, step[ACTION_KEY], prev)
            q = logits.softmax(dim=1)
            kl = kl + (q * (logits.log_softmax(dim=1) - self.prior(prev, len(q)).clamp_min(1e-8).log())).sum(1).mean()
            code = F.gumbel_softmax(logits, tau=temperature, hard=False)
            reconstruction = reconstruction - self.log_prob(step, code, step[ACTION_KEY]).mean()
            prev = code
        loss = (reconstruction + self.config.kl_weight * kl) / steps
        return loss, {"reconstruction": float(reconstruction) / steps, "kl": float(kl) / steps}

    def vae_parameters(self) -> list:
        """What the VAE pre-training updates: the encoder (posterior) and the decoder (the actor)."""
        return [*self.posterior_parameters(), *self.actor_parameters()]
