"""Versions of the package and of the generator.

``GENERATOR_VERSION`` names the output of every generator in this library: noise, terrain,
meshes and encodings. It changes whenever any output byte for any input changes, so cached
chunks and ETags made by another version are never mistaken for this one's. The golden digests
in ``tests/data`` record the version they were made with; a change that alters output without
bumping it fails the tests.
"""

__version__ = "0.1.0"

GENERATOR_VERSION = "6"
