"""The library stands alone: no ``worldgen`` module imports the web stack, and nothing compiles
at import."""

from __future__ import annotations

import subprocess
import sys

_CHECK = r"""
import importlib, pkgutil, sys

FORBIDDEN = (
    "fastapi", "pydantic", "pydantic_settings", "starlette", "uvicorn", "prometheus_client"
)


class Refuse:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in FORBIDDEN:
            raise ImportError(f"the worldgen library imported {name}")
        return None


sys.meta_path.insert(0, Refuse())
import worldgen

for module in pkgutil.walk_packages(worldgen.__path__, "worldgen."):
    importlib.import_module(module.name)

from numba.core.dispatcher import Dispatcher

compiled = [
    f"{module_name}.{name}"
    for module_name, module in list(sys.modules.items())
    if module_name.startswith("worldgen")
    for name, value in vars(module).items()
    if isinstance(value, Dispatcher) and value.signatures
]
kernels = sum(
    isinstance(value, Dispatcher)
    for module_name, module in list(sys.modules.items())
    if module_name.startswith("worldgen")
    for value in vars(module).values()
)
assert kernels > 50, kernels
assert not compiled, f"compiled at import: {compiled}"
print("ok")
"""


def test_library_imports_without_the_web_stack_and_compiles_nothing() -> None:
    result = subprocess.run(
        [sys.executable, "-c", _CHECK], capture_output=True, text=True, timeout=300, check=False
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ok"
