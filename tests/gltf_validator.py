"""Run the Khronos glTF-Validator and three.js's GLTFLoader (npm packages of ``tests/``).

``validate(files)`` returns one report per file (errors, warnings, infos and messages);
``decode_with_three(files)`` what three.js's GLTFLoader with MeshoptDecoder decodes from each
file (``decode_gltf.mjs`` documents the shape).

The packages are found as the scripts' own ``import`` finds them: Node resolves each from
``tests/`` (``tests/node_modules``, where ``make test`` runs ``npm ci``, or a ``node_modules``
of any directory above). A test that needs Node or a package that cannot be found fails,
naming the command that installs it: it is never skipped, so no run passes without validating.
"""

from __future__ import annotations

import functools
import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

TESTS = Path(__file__).parent
SCRIPT = TESTS / "validate_gltf.mjs"
PACKAGE = TESTS / "node_modules" / "gltf-validator"
THREE_SCRIPT = TESTS / "decode_gltf.mjs"
THREE_PACKAGE = TESTS / "node_modules" / "three"
TIMEOUT_SECONDS = 60  # generous for Node's start plus a few small files
INSTALL = "run `make test` (it installs the npm packages with `cd tests && npm ci`)"

_RESOLVE = "process.stdout.write(import.meta.resolve(process.argv[1]))"
"""Node's ESM resolution of a package name from the current directory, as ``import`` does."""


def require_node(package: Path = PACKAGE, what: str = "glTF-Validator") -> str:
    """Path of ``node``, once the npm package named ``package.name`` resolves from ``tests/``;
    fails the calling test, naming the install command, when ``what`` cannot run."""
    problem = _missing(package.name)
    if problem is not None:
        pytest.fail(f"{what} cannot run: {problem}")
    node = shutil.which("node")
    assert node is not None
    return node


@functools.cache
def _missing(name: str) -> str | None:
    """Why the npm package ``name`` cannot be used from ``tests/``, or None."""
    node = shutil.which("node")
    if node is None:
        return "node is not installed (apt-get install nodejs npm), then " + INSTALL
    found = subprocess.run(
        [node, "--input-type=module", "--eval", _RESOLVE, name],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_SECONDS,
        cwd=TESTS,
        check=False,
    )
    if found.returncode != 0 or not found.stdout.startswith("file:"):
        return f"the npm package {name} is not found from tests/: {INSTALL}"
    return None


def validate(files: list[Path], external: bool = False) -> list[dict[str, Any]]:
    """Validate each GLB file; return the reports in the same order. ``external``: read the
    resources a file references by URI from disk, relative to the file (else each is an
    error)."""
    return _run(SCRIPT, PACKAGE, files, ["--external"] if external else [])


def decode_with_three(files: list[Path]) -> list[dict[str, Any]]:
    """Load each GLB file with three.js; return what it decoded, in the same order."""
    return _run(THREE_SCRIPT, THREE_PACKAGE, files)


def _run(
    script: Path, package: Path, files: list[Path], flags: list[str] | None = None
) -> list[dict[str, Any]]:
    node = require_node(package)
    result = subprocess.run(
        [node, str(script), *(flags or []), *map(str, files)],
        capture_output=True,
        text=True,
        check=True,
        timeout=TIMEOUT_SECONDS,
        cwd=TESTS,
    )
    reports: list[dict[str, Any]] = json.loads(result.stdout)
    return reports
