"""Noise functions, value for value identical to their reference implementations.

- :mod:`worldgen.noise.opensimplex`: the 2014 OpenSimplex (Kurt Spencer, v1.1), float64.
- :mod:`worldgen.noise.opensimplex2f`: OpenSimplex2 "fast" (KdotJPG, 2022 design), float32.
- :mod:`worldgen.noise.opensimplex2s`: OpenSimplex2S "smooth" (SuperSimplex), float32.
- :mod:`worldgen.noise.fractal`: fBm, ridged, billow and domain warp over those evaluators.

Every evaluator takes ``(seed, x, y[, z[, w]])``: the seed a signed 64-bit int, the coordinates
Python numbers or numpy arrays that broadcast against each other.
"""

from worldgen.noise.seeds import SEED_MAX, SEED_MIN, check_seed

__all__ = ["SEED_MAX", "SEED_MIN", "check_seed"]
