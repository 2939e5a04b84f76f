"""A simple depth-sensor noise model, off by default.

Applied to a metric depth image ``z`` (H, W) float32 (m; 0 = no return) in this order:

1. **Gaussian noise growing with distance**: ``z += N(0, σ(z))`` with
   ``σ(z) = sigma_base + sigma_quadratic · z²`` (m); structured-light and stereo sensors
   have errors growing roughly with z² (Kinect-like values: 0.0012 + 0.0019 z²).
2. **Edge dropout**: a pixel whose depth differs from a 4-neighbour by more than
   ``edge_threshold`` (m), or whose neighbour has no return, is dropped (set to 0) with
   probability ``edge_dropout`` — real sensors lose pixels at depth discontinuities.
3. **Random dropout**: any pixel is dropped with probability ``random_dropout``.
4. **Quantisation**: depths are rounded to multiples of ``quantisation`` (m; 0 = off).

Pixels with no return stay 0.  With ``enabled=False`` (the default)
:func:`apply_depth_noise` returns an unchanged copy; with the same generator state it is
reproducible.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gpnet.config import StageConfig, require, require_non_negative
from gpnet.errors import InputError


@dataclasses.dataclass(frozen=True)
class DepthNoise(StageConfig):
    """Parameters of the depth noise model (metres, probabilities)."""

    enabled: bool = False
    sigma_base: float = 0.0012
    sigma_quadratic: float = 0.0019
    edge_threshold: float = 0.01
    edge_dropout: float = 0.5
    random_dropout: float = 0.0
    quantisation: float = 0.0005

    def validate(self) -> None:
        owner = "DepthNoise"
        require(isinstance(self.enabled, bool), owner, f"enabled must be true or false, got {self.enabled!r}")
        require_non_negative(owner, sigma_base=self.sigma_base, sigma_quadratic=self.sigma_quadratic,
                             edge_threshold=self.edge_threshold, quantisation=self.quantisation)
        for name in ("edge_dropout", "random_dropout"):
            value = getattr(self, name)
            require_non_negative(owner, **{name: value})
            require(value <= 1, owner, f"{name} must be a probability in [0, 1], got {value!r}")


def depth_edges(depth: np.ndarray, threshold: float) -> np.ndarray:
    """``(H, W)`` bool: valid pixels next to a jump > ``threshold`` or to a pixel with no
    return (4-neighbourhood)."""
    valid = depth > 0
    # Pairs of vertical (rows r, r+1) and horizontal (columns c, c+1) neighbours.
    jump_v = (np.abs(depth[1:] - depth[:-1]) > threshold) | ~(valid[1:] & valid[:-1])
    jump_h = (np.abs(depth[:, 1:] - depth[:, :-1]) > threshold) | ~(valid[:, 1:] & valid[:, :-1])
    edge = np.zeros(depth.shape, dtype=bool)
    edge[1:] |= jump_v
    edge[:-1] |= jump_v
    edge[:, 1:] |= jump_h
    edge[:, :-1] |= jump_h
    return edge & valid


def apply_depth_noise(depth, noise: DepthNoise, rng: np.random.Generator) -> np.ndarray:
    """Return a noisy copy of ``depth`` ``(H, W)`` (m, 0 = no return) as float32.

    The draws depend only on ``rng`` and the image shape, so a seed reproduces the noise.
    """
    z = np.asarray(depth)
    if z.ndim != 2:
        raise InputError(f"apply_depth_noise: expected a (H, W) depth image, got shape {z.shape}")
    z = z.astype(np.float32, copy=True)
    if not noise.enabled:
        return z
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"apply_depth_noise: rng must be a numpy Generator, got {type(rng).__name__}")
    valid = z > 0
    zf = z.astype(np.float64)
    sigma = noise.sigma_base + noise.sigma_quadratic * zf**2
    noisy = zf + rng.standard_normal(z.shape) * sigma
    drop = depth_edges(z, noise.edge_threshold) & (rng.random(z.shape) < noise.edge_dropout)
    drop |= rng.random(z.shape) < noise.random_dropout
    if noise.quantisation > 0:
        noisy = np.round(noisy / noise.quantisation) * noise.quantisation
    keep = valid & ~drop & (noisy > 0)
    return np.where(keep, noisy, 0.0).astype(np.float32)
