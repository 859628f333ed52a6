"""Write openapi/openapi.json, the committed HTTP contract, from the app itself.

    .venv/bin/python scripts/write_openapi.py

tests/test_openapi.py fails when the app and the file differ: change the app, run this, and
commit both.
"""

from __future__ import annotations

import json
import pathlib
import tempfile
from typing import Any

from app.main import create_app
from app.settings import Settings

PATH = pathlib.Path(__file__).resolve().parents[1] / "openapi" / "openapi.json"


def contract() -> dict[str, Any]:
    """The app's OpenAPI document (independent of settings and machine)."""
    with tempfile.TemporaryDirectory() as directory:
        app = create_app(Settings(cache_dir=pathlib.Path(directory), warmup=False))
        return app.openapi()


def render(document: dict[str, Any]) -> str:
    """The document as committed: sorted keys, two-space indents, a final newline."""
    return json.dumps(document, indent=2, sort_keys=True) + "\n"


if __name__ == "__main__":
    PATH.write_text(render(contract()))
    print(f"wrote {PATH}")
