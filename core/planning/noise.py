"""The two noise baselines of the paper's Table 2 (§4, Fig. 5): feasibility maps of the Neural
Mapper's type, (K, R, C, 8) float32 in [0, 1], that A* follows through the same edge cost
step + w (1 - m), but drawn without looking at the scene.

* Random Noise: m ~ U(0, 1) independently for every cell and move direction of every map.
* Shared Noise: one U(0, 1) vector over the 8 move directions per map, shared by all cells (the
  path prefers some headings everywhere).

Both draw from an explicit `numpy.random.Generator`: same generator state, same maps.
"""

from __future__ import annotations

import numpy as np

DIRECTIONS = 8


def random_noise(shape: tuple[int, int], k: int, rng: np.random.Generator) -> np.ndarray:
    """(k, R, C, 8) independent U(0, 1) feasibility per cell and direction."""
    return rng.random((k, *shape, DIRECTIONS), dtype=np.float32)


def shared_noise(shape: tuple[int, int], k: int, rng: np.random.Generator) -> np.ndarray:
    """(k, R, C, 8): one U(0, 1) value per direction per map, the same in every cell."""
    per_map = rng.random((k, 1, 1, DIRECTIONS), dtype=np.float32)
    return np.ascontiguousarray(np.broadcast_to(per_map, (k, *shape, DIRECTIONS)))


BASELINES = {"random_noise": random_noise, "shared_noise": shared_noise}
