"""World seeds: signed 64-bit integers, checked the same way by every layer.

The noise families take any int in [``SEED_MIN``, ``SEED_MAX``]; the terrain, the service and
the HTTP contract use these bounds, so a seed the library accepts is one the API accepts.
"""

from __future__ import annotations

import numpy as np

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue

SEED_MIN = -(2**63)
"""Smallest seed: the reference implementations hash seeds as Java ``long`` (int64)."""
SEED_MAX = 2**63 - 1
"""Largest seed."""


def check_seed(seed: object) -> int:
    """Return ``seed`` as a Python int, or raise if it is not an int in the signed 64-bit range.

    Floats, bools, None and strings raise ``InvalidArgumentType`` (a ``TypeError``); ints outside
    [-2**63, 2**63 - 1] raise ``InvalidArgumentValue`` (a ``ValueError``). Nothing is wrapped or
    truncated.
    """
    if isinstance(seed, bool | np.bool_) or not isinstance(seed, int | np.integer):
        raise InvalidArgumentType(
            f"seed must be an int in [{SEED_MIN}, {SEED_MAX}], got {type(seed).__name__} {seed!r}",
            parameter="seed",
        )
    value = int(seed)
    if not SEED_MIN <= value <= SEED_MAX:
        raise InvalidArgumentValue(
            f"seed must be an int in [{SEED_MIN}, {SEED_MAX}] (signed 64-bit), got {value}",
            parameter="seed",
        )
    return value
