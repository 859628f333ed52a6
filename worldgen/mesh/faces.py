"""The six faces of a chunk and how a list of them is checked and spelt.

``FACES`` orders every per-face array of a level-of-detail chunk (``Chunk.face_density``, the
transition mesher's parts and shifts, a GLB's morph targets). A client that knows which of a
chunk's neighbours are one level finer may ask for the transition parts of those faces only
(:func:`check_faces`, :func:`parse_faces`).
"""

from __future__ import annotations

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue

FACES = ("-x", "+x", "-y", "+y", "-z", "+z")
"""The six faces of a chunk, in the order of every per-face array."""
NO_FACES = "none"
"""How a URL or command line spells the empty list of faces (a chunk without transitions)."""


def _ordered_lists(first: int) -> str:
    """A regular expression of the non-empty comma-separated lists of ``FACES[first:]``, in
    that order, each face at most once."""
    choices = []
    for index in range(first, len(FACES)):
        name = FACES[index].replace("+", "\\+")  # "-" needs no escape outside a class
        rest = f"(?:,{_ordered_lists(index + 1)})?" if index + 1 < len(FACES) else ""
        choices.append(name + rest)
    return "(?:" + "|".join(choices) + ")"


FACES_PATTERN = f"^(?:{NO_FACES}|{_ordered_lists(0)})$"
"""The spellings :func:`parse_faces` takes, exactly (a URL query's schema pattern)."""


def check_faces(faces: object) -> tuple[str, ...]:
    """``faces`` (names of :data:`FACES`, each once, in that order) as a tuple; raise
    ``InvalidArgumentType`` or ``InvalidArgumentValue`` naming ``faces`` otherwise.

    The faces a LOD chunk is meshed with: the transition parts and morph targets it carries.
    One order only, so one list has one spelling (one URL, one cache entry).
    """
    if isinstance(faces, str) or not isinstance(faces, tuple | list):
        raise InvalidArgumentType(
            f"faces must be a list of face names, got {type(faces).__name__} {faces!r}",
            parameter="faces",
        )
    for face in faces:
        if face not in FACES:
            hint = ""
            if isinstance(face, str) and face.startswith(" ") and "+" + face[1:] in FACES:
                hint = " (a + in a URL query reads as a space: write it %2B)"
            raise InvalidArgumentValue(
                f"unknown face {face!r}{hint}: faces are {', '.join(FACES)}", parameter="faces"
            )
    listed = tuple(faces)
    if listed != tuple(face for face in FACES if face in listed) or len(set(listed)) < len(listed):
        raise InvalidArgumentValue(
            f"faces must be listed once each in the order {','.join(FACES)}, got "
            f"{','.join(listed)}",
            parameter="faces",
        )
    return listed


def parse_faces(text: str) -> tuple[str, ...]:
    """The faces a URL query or command line spells: comma-separated names of :data:`FACES`
    in that order, or ``none``; raises as :func:`check_faces`."""
    if text == NO_FACES:
        return ()
    return check_faces(text.split(","))


def faces_spelling(faces: tuple[str, ...]) -> str:
    """How :func:`parse_faces` spells ``faces``."""
    return ",".join(faces) if faces else NO_FACES
