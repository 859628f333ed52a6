"""Rewrite tests/data/goldens.json: digests of a fixed set of chunks for every preset.

Run it only after a deliberate change of the generator's output, together with a bump of
``worldgen.GENERATOR_VERSION``::

    .venv/bin/python scripts/update_goldens.py
"""

from __future__ import annotations

import json
import pathlib

from worldgen import GENERATOR_VERSION, World, presets

GOLDEN_SEEDS = (42, -7)
GOLDEN_CHUNKS = (
    (0, 0, 0),
    (3, 0, -2),
    (-5, -1, 7),
    (1, 1, 1),
    (0, -3, 0),
    (12, 2, -9),
    (-(2**19), 0, 2**18),
)
PATH = pathlib.Path(__file__).resolve().parents[1] / "tests" / "data" / "goldens.json"


def golden_key(preset: str, seed: int, coords: tuple[int, int, int]) -> str:
    """The goldens file's key of one chunk: ``preset/seed/cx,cy,cz``."""
    return f"{preset}/{seed}/{','.join(map(str, coords))}"


def compute() -> dict[str, object]:
    """The goldens document for this checkout."""
    chunks = {}
    for preset in presets.names():
        for seed in GOLDEN_SEEDS:
            world = World(seed, preset)
            for coords in GOLDEN_CHUNKS:
                if world.config.min_y <= coords[1] * world.chunk_size < world.config.max_y:
                    chunks[golden_key(preset, seed, coords)] = world.chunk(*coords).digest()
    return {
        "generator_version": GENERATOR_VERSION,
        "config_digests": {name: presets.get(name).digest() for name in presets.names()},
        "chunks": chunks,
    }


if __name__ == "__main__":
    PATH.write_text(json.dumps(compute(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {PATH}")
