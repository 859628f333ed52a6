"""Noise functions, value for value identical to their reference implementations.

- :mod:`worldgen.noise.opensimplex`: the 2014 OpenSimplex (Kurt Spencer, v1.1), float64.
- :mod:`worldgen.noise.opensimplex2f`: OpenSimplex2 "fast" (KdotJPG, 2022 design), float32.
- :mod:`worldgen.noise.opensimplex2s`: OpenSimplex2S "smooth" (SuperSimplex), float32.
- :mod:`worldgen.noise.perlin`: improved Perlin noise (Ken Perlin's 2002 reference), float32.
- :mod:`worldgen.noise.value`: value noise on the same lattice, float32.
- :mod:`worldgen.noise.tileable`: OpenSimplex2 2D noise that tiles (4D noise on a torus).
- :mod:`worldgen.noise.fractal`: fBm, ridged, billow and domain warp over those evaluators.
- :mod:`worldgen.noise.texture`: fBm textures as PNG, tileable or as looping animations.

Every evaluator takes ``(seed, x, y[, z[, w]])``: the seed a signed 64-bit int, the coordinates
Python numbers or numpy arrays that broadcast against each other. The square-lattice families
(Perlin, value) also take ``period=`` (integer lattice periods, one per axis).
"""

from worldgen.noise.seeds import SEED_MAX, SEED_MIN, check_seed

__all__ = ["SEED_MAX", "SEED_MIN", "check_seed"]
