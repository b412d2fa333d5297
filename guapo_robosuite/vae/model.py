"""The β-VAE of π_RL's state (paper §IV-C, Fig. 2b; Higgins et al., 2017) and its loss, the negative β-ELBO.

Model (shapes for the default 64×64 input; C = ``channels``)::

    image x ∈ [0, 1]^{3×64×64}, joint velocities v ∈ R^7 (z-scored: ṽ = (v − m) / s)
    encoder:  x → 4 × [Conv 4×4 stride 2 + ReLU]: (C0,32,32) → (C1,16,16) → (C2,8,8) → (C3,4,4)
              → flatten (16·C3) ⊕ ṽ (7) → Linear + ReLU (hidden) → μ ∈ R^64, log σ² ∈ R^64
    decoder:  z → Linear + ReLU (hidden) → Linear (16·C3) → 4 × [ConvTranspose 4×4 stride 2]
              → x̂ = sigmoid(·) ∈ [0, 1]^{3×64×64};   hidden → Linear → v̂ ∈ R^7

Objective: the negative β-ELBO, per frame, with Gaussian likelihoods of fixed standard deviation
σ_x (pixels) and σ_v (normalised joint velocities), constants dropped::

    L = L_rec + β · KL
    L_rec = ‖x − x̂‖² / (2 σ_x²) + ‖ṽ − v̂‖² / (2 σ_v²)                       (nats)
    KL    = KL(q(z|x,v) ‖ N(0, I)) = ½ Σ_i (μ_i² + σ_i² − 1 − log σ_i²)     (nats)
    z     = μ + σ ⊙ ε,  ε ~ N(0, I)        (reparameterisation)

Only the ratio β · 2σ_x² matters against the image error; the paper gives no β, so β = 1 with
σ_x = 0.1 is the default. The RL state is the posterior mean μ (:class:`FrozenEncoder`).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from guapo_robosuite.keys import JOINT_VEL_DIM
from guapo_robosuite.vae.config import VAETrainingConfig

IMAGE_SIZE = 64
IMAGE_CHANNELS = 3


class Encoder(nn.Module):
    """q(z | x, v): images (B, 3, 64, 64) float in [0, 1] and ṽ (B, 7) → μ, log σ² (B, latent)."""

    def __init__(self, latent_dim: int, channels: Sequence[int], hidden_dim: int) -> None:
        super().__init__()
        c = list(channels)
        self.conv = nn.Sequential(
            nn.Conv2d(IMAGE_CHANNELS, c[0], 4, 2, 1), nn.ReLU(),  # (c0, 32, 32)
            nn.Conv2d(c[0], c[1], 4, 2, 1), nn.ReLU(),  # (c1, 16, 16)
            nn.Conv2d(c[1], c[2], 4, 2, 1), nn.ReLU(),  # (c2, 8, 8)
            nn.Conv2d(c[2], c[3], 4, 2, 1), nn.ReLU(),  # (c3, 4, 4)
        )  # fmt: skip
        self.flat_dim = c[3] * 4 * 4
        self.fc = nn.Linear(self.flat_dim + JOINT_VEL_DIM, hidden_dim)
        self.mu = nn.Linear(hidden_dim, latent_dim)
        self.logvar = nn.Linear(hidden_dim, latent_dim)

    def forward(self, image: Tensor, jv: Tensor) -> tuple[Tensor, Tensor]:
        h = self.conv(image).flatten(1)  # (B, 16·c3)
        h = F.relu(self.fc(torch.cat([h, jv], dim=1)))  # (B, hidden)
        return self.mu(h), self.logvar(h)  # (B, latent) each


class Decoder(nn.Module):
    """p(x, v | z): z (B, latent) → image logits (B, 3, 64, 64), v̂ (B, 7)."""

    def __init__(self, latent_dim: int, channels: Sequence[int], hidden_dim: int) -> None:
        super().__init__()
        c = list(channels)
        self.c_top = c[3]
        self.fc = nn.Linear(latent_dim, hidden_dim)
        self.fc_img = nn.Linear(hidden_dim, c[3] * 4 * 4)
        self.jv = nn.Linear(hidden_dim, JOINT_VEL_DIM)
        self.deconv = nn.Sequential(
            nn.ConvTranspose2d(c[3], c[2], 4, 2, 1), nn.ReLU(),  # (c2, 8, 8)
            nn.ConvTranspose2d(c[2], c[1], 4, 2, 1), nn.ReLU(),  # (c1, 16, 16)
            nn.ConvTranspose2d(c[1], c[0], 4, 2, 1), nn.ReLU(),  # (c0, 32, 32)
            nn.ConvTranspose2d(c[0], IMAGE_CHANNELS, 4, 2, 1),  # (3, 64, 64) logits
        )  # fmt: skip

    def forward(self, z: Tensor) -> tuple[Tensor, Tensor]:
        h = F.relu(self.fc(z))  # (B, hidden)
        img = self.deconv(F.relu(self.fc_img(h)).view(-1, self.c_top, 4, 4))  # (B, 3, 64, 64)
        return img, self.jv(h)  # logits, v̂ (B, 7)


class BetaVAE(nn.Module):
    """Encoder + decoder + the joint-velocity normalisation (buffers ``jv_mean``, ``jv_std``, rad/s)."""

    jv_mean: Tensor  # (7,) buffer
    jv_std: Tensor  # (7,) buffer

    def __init__(self, latent_dim: int = 64, channels: Sequence[int] = (16, 32, 64, 128), hidden_dim: int = 256) -> None:
        super().__init__()
        self.latent_dim = latent_dim
        self.encoder = Encoder(latent_dim, channels, hidden_dim)
        self.decoder = Decoder(latent_dim, channels, hidden_dim)
        self.register_buffer("jv_mean", torch.zeros(JOINT_VEL_DIM))
        self.register_buffer("jv_std", torch.ones(JOINT_VEL_DIM))

    @classmethod
    def from_config(cls, config: VAETrainingConfig) -> BetaVAE:
        return cls(config.latent_dim, config.channels, config.hidden_dim)

    def normalise_jv(self, jv: Tensor) -> Tensor:
        """ṽ = (v − m) / s, (B, 7)."""
        return (jv - self.jv_mean) / self.jv_std

    def forward(self, image: Tensor, jv_norm: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """(image (B,3,64,64) in [0,1], ṽ (B,7)) → (image logits, v̂, μ, log σ²); z is sampled."""
        mu, logvar = self.encoder(image, jv_norm)
        z = mu + torch.exp(0.5 * logvar) * torch.randn_like(mu)  # reparameterisation
        logits, jv_hat = self.decoder(z)
        return logits, jv_hat, mu, logvar


def beta_vae_terms(
    image: Tensor,
    jv_norm: Tensor,
    logits: Tensor,
    jv_hat: Tensor,
    mu: Tensor,
    logvar: Tensor,
    pixel_noise_std: float,
    joint_vel_noise_std: float,
) -> tuple[Tensor, Tensor, Tensor]:
    """Per-frame (B,) terms: L_rec (nats), KL (nats), image MSE per pixel value — see the module docstring."""
    x_hat = torch.sigmoid(logits)
    sq_img = (x_hat - image).pow(2).flatten(1).sum(1)  # (B,)
    sq_jv = (jv_hat - jv_norm).pow(2).sum(1)  # (B,)
    recon = sq_img / (2 * pixel_noise_std**2) + sq_jv / (2 * joint_vel_noise_std**2)
    kl = 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar).sum(1)  # (B,)
    return recon, kl, sq_img / image[0].numel()
