"""The one exception tree of the library.

Every error the library raises on purpose is a ``WorldgenError``; the HTTP service maps each
class to a status in one table (``app/errors.py``), so no input becomes a 500::

    WorldgenError
    ├── InvalidRequest                 bad input; the message says what and what is allowed
    │   ├── InvalidArgumentType        (also a TypeError) a float seed, a bool coordinate, ...
    │   ├── InvalidArgumentValue       (also a ValueError) out of range, NaN or infinite
    │   │   ├── ChunkOutOfBounds       a chunk outside the world's bounds, naming the bound
    │   │   ├── LevelOutOfRange        a level of detail outside [0, MAX_LOD], naming the bound
    │   │   └── InvalidConfig          a WorldConfig field outside its allowed range
    │   │       └── ConfigTooCostly    a config whose generation would cost more than allowed
    │   ├── UnknownPreset              (also a LookupError) no preset of that name
    │   ├── UnknownWorld               (also a LookupError) no stored world of that id
    │   ├── UnknownFormat              (also a LookupError) no output format of that name
    │   ├── UnknownGenerator           (also a LookupError) a generator version not served here
    │   ├── UnknownNoiseFamily         (also a LookupError) no noise texture family of that name
    │   └── UnknownTexture             (also a LookupError) no block texture of that name
    ├── Overloaded                     the generation queue is full; retry later
    └── StoreError                     a cache tier failed (the service degrades past it)
        ├── CorruptEntry               a stored value failed its checksum
        └── StoreBusy                  a tier's write queue is full: busy, not broken

Library errors that are also built-in types (``TypeError``, ``ValueError``, ``LookupError``) let
callers that know nothing of this tree catch them the usual way.
"""

from __future__ import annotations


class WorldgenError(Exception):
    """Base of every error the library raises on purpose."""


class InvalidRequest(WorldgenError):
    """The caller asked for something that cannot be served as asked.

    ``parameter`` names the offending argument or field when there is one.
    """

    def __init__(self, message: str, *, parameter: str | None = None) -> None:
        super().__init__(message)
        self.parameter = parameter


class InvalidArgumentType(InvalidRequest, TypeError):
    """An argument of the wrong type (a float or bool where an int is required, ...)."""


class InvalidArgumentValue(InvalidRequest, ValueError):
    """An argument of the right type but outside its allowed range, or not finite."""


class ChunkOutOfBounds(InvalidArgumentValue):
    """A chunk lies (partly) outside the world's bounds; the message names the bound."""


class LevelOutOfRange(InvalidArgumentValue):
    """A level of detail outside [0, MAX_LOD]; the message names the bound."""


class InvalidConfig(InvalidArgumentValue):
    """A world configuration field outside its allowed range; ``parameter`` is its path."""


class UnknownPreset(InvalidRequest, LookupError):
    """No preset of that name exists."""


class ConfigTooCostly(InvalidConfig):
    """A valid config whose generation would cost more than the service allows (too many
    noise layers or octaves); ``parameter`` names the field to change."""


class UnknownWorld(InvalidRequest, LookupError):
    """No stored world (custom config) has that id: never created, or evicted."""


class UnknownFormat(InvalidRequest, LookupError):
    """No output format of that name exists."""


class UnknownGenerator(InvalidRequest, LookupError):
    """A URL names a generator version this code does not produce (an older or newer one)."""


class UnknownNoiseFamily(InvalidRequest, LookupError):
    """No noise texture family of that name exists."""


class UnknownTexture(InvalidRequest, LookupError):
    """No texture of the block meshes' default set has that name."""


class Overloaded(WorldgenError):
    """The generation queue is full. ``retry_after`` is a suggested wait in seconds."""

    def __init__(self, message: str, *, retry_after: float = 1.0) -> None:
        super().__init__(message)
        self.retry_after = retry_after


class StoreError(WorldgenError):
    """A cache tier failed; the tiered store and the service degrade past it."""


class CorruptEntry(StoreError):
    """A stored value failed its integrity check; it is deleted and regenerated."""


class StoreBusy(StoreError):
    """A tier refused a write because its queue is full: it is busy, not broken, so the
    tiered store skips the write without counting a failure against the tier."""
