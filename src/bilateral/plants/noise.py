"""Seeded white measurement noise whose generator state can be saved and restored."""

from __future__ import annotations

import numpy as np


class GaussianNoise:
    """Zero-mean white Gaussian noise of standard deviation ``std``.

    ``std == 0`` returns exact zeros and draws nothing, so a noise-free run is
    bit-for-bit independent of the seed.  PCG64 from numpy; the state is a
    JSON-able dict.
    """

    def __init__(self, std: float = 0.0, seed: int = 0):
        std = float(std)
        if not np.isfinite(std) or std < 0.0:
            raise ValueError(f"noise std must be finite and >= 0, got {std}")
        self.std = std
        self.seed = int(seed)
        self._rng = np.random.Generator(np.random.PCG64(self.seed))

    def sample(self) -> float:
        if self.std == 0.0:
            return 0.0
        return self.std * float(self._rng.standard_normal())

    def get_state(self) -> dict:
        return self._rng.bit_generator.state

    def set_state(self, state: dict) -> None:
        self._rng.bit_generator.state = state
