"""Where numba keeps the compiled kernels: one directory per version of the package's source.

numba's on-disk cache (``cache=True``) is keyed by the source file that defines a kernel, so a
kernel whose callee in *another* module changed loads stale machine code: wrong values or a
segmentation fault (seen here between branches, and the same happens after an upgrade that
leaves old ``__pycache__/*.nbi`` files behind). Unless ``NUMBA_CACHE_DIR`` is set (the Docker
image sets it and fills it at build time), the cache lives in
``$XDG_CACHE_HOME/worldgen/numba/<digest of every source file of the package>``, so any change
to any module starts from an empty cache. Old directories are left for the user to delete.
"""

from __future__ import annotations

import hashlib
import os
import pathlib

import numba

PACKAGE_ROOT = pathlib.Path(__file__).resolve().parent
DIGEST_CHARS = 16
"""Hex digits of the source digest in the directory name (64 bits: collisions are not a
concern between versions of one package)."""


def source_digest(root: pathlib.Path = PACKAGE_ROOT) -> str:
    """SHA-256 (first ``DIGEST_CHARS`` hex digits) of every ``*.py`` under ``root``: their
    paths relative to ``root`` and their bytes, in sorted order."""
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()[:DIGEST_CHARS]


def cache_dir(environ: os._Environ[str] | dict[str, str] = os.environ) -> pathlib.Path:
    """The directory for this source: under ``XDG_CACHE_HOME`` (default ``~/.cache``)."""
    base = environ.get("XDG_CACHE_HOME") or str(pathlib.Path.home() / ".cache")
    return pathlib.Path(base) / "worldgen" / "numba" / source_digest()


def select() -> None:
    """Point numba's cache at :func:`cache_dir` unless ``NUMBA_CACHE_DIR`` names one already.

    Runs when this module is imported, which the package's ``__init__`` does before any kernel
    is defined (numba picks a kernel's cache location when it is decorated). The variable is
    exported too, so worker processes and numba's own config reloads see the same directory.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    directory = str(cache_dir())
    os.environ["NUMBA_CACHE_DIR"] = directory
    numba.config.CACHE_DIR = directory  # type: ignore[attr-defined]  # read at decoration


select()
