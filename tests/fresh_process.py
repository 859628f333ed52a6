"""Compute something in a new Python process: determinism is checked across processes.

A repeated call in one process shares everything a nondeterministic result could come from
(the hash seed, addresses, caches, the threads numba started); a fresh interpreter with another
``PYTHONHASHSEED`` and one numba thread shares none of it. The child imports the package of
this checkout (it runs in the repository's root) and reads the same kernel cache.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_SECONDS = 600  # a kernel the cache does not hold compiles in the child


def sha256(data: bytes) -> str:
    """The hex SHA-256 of ``data``, as the children print it."""
    return hashlib.sha256(data).hexdigest()


def in_fresh_process(code: str, *args: str) -> str:
    """What ``python -c code args`` prints (stripped), in a new interpreter whose hash seed
    differs from any a test process draws (``PYTHONHASHSEED=4242``) and with one numba thread.
    ``sha256`` is defined for ``code``."""
    environment = {**os.environ, "PYTHONHASHSEED": "4242", "NUMBA_NUM_THREADS": "1"}
    prelude = "import hashlib\ndef sha256(data):\n    return hashlib.sha256(data).hexdigest()\n"
    result = subprocess.run(
        [sys.executable, "-c", prelude + code, *args],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_SECONDS,
        cwd=ROOT,
        env=environment,
        check=False,
    )
    assert result.returncode == 0, f"the fresh process failed:\n{result.stderr}"
    return result.stdout.strip()
