"""worldgen: voxel world generation with reference-exact OpenSimplex noise.

The library never imports FastAPI or pydantic; the HTTP service in ``app`` is built on it.
Nothing is compiled at import: call :func:`warmup` to compile every kernel up front.
"""

from worldgen._warmup import warmup
from worldgen.version import GENERATOR_VERSION, __version__

__all__ = ["GENERATOR_VERSION", "__version__", "warmup"]
