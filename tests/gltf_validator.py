"""Run the Khronos glTF-Validator (npm package ``gltf-validator``, in ``tests/node_modules``).

``validate(files)`` returns one report per file (errors, warnings, infos and messages). Without
Node or ``tests/node_modules`` (run ``cd tests && npm ci``) the calling test is skipped
locally and fails under ``CI=true``, so CI can never pass without validating.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

TESTS = Path(__file__).parent
SCRIPT = TESTS / "validate_gltf.mjs"
PACKAGE = TESTS / "node_modules" / "gltf-validator"
TIMEOUT_SECONDS = 60  # generous for Node's start plus a few small files


def require_validator() -> str:
    """Path of ``node``; skips the test (fails it under ``CI=true``) when it cannot run."""
    node = shutil.which("node")
    problem = None
    if node is None:
        problem = "node is not installed"
    elif not PACKAGE.is_dir():
        problem = "tests/node_modules/gltf-validator is missing; run `cd tests && npm ci`"
    if problem is not None:
        if os.environ.get("CI") == "true":
            pytest.fail(f"glTF-Validator unavailable under CI: {problem}")
        pytest.skip(f"glTF-Validator unavailable: {problem}")
    assert node is not None
    return node


def validate(files: list[Path]) -> list[dict[str, Any]]:
    """Validate each GLB file; return the reports in the same order."""
    node = require_validator()
    result = subprocess.run(
        [node, str(SCRIPT), *map(str, files)],
        capture_output=True,
        text=True,
        check=True,
        timeout=TIMEOUT_SECONDS,
        cwd=TESTS,
    )
    reports: list[dict[str, Any]] = json.loads(result.stdout)
    return reports
