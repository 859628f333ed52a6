"""The servers under test, run by :mod:`worldgen.tools.servers`: ours (``app.main``) and the
bare Starlette endpoint (:mod:`bench.httpbench.bare`), under one uvicorn command line."""

from __future__ import annotations

import sys
from pathlib import Path

from bench.httpbench.scenarios import HOST
from worldgen.tools.servers import ServerProcess, free_port, http_ready

REPO = Path(__file__).resolve().parents[2]
"""The repository root: the default directory of the ``app`` package served."""


def uvicorn_command(app: str, port: int, workers: int) -> list[str]:
    """The one uvicorn command line both servers run under (loop and http: uvicorn's auto)."""
    return [
        sys.executable,
        "-m",
        "uvicorn",
        app,
        "--factory",
        "--host",
        HOST,
        "--port",
        str(port),
        "--workers",
        str(workers),
        "--log-level",
        "warning",
        "--no-access-log",
    ]


def uvicorn_server(
    app: str, workers: int, env: dict[str, str], log: Path, cwd: Path = REPO
) -> ServerProcess:
    """``app`` (a factory) under uvicorn in ``cwd`` on a free port, ready when ``/readyz`` says
    200, its output in ``log``; a context manager that starts and stops it.

    ``python -m`` puts ``cwd`` first on the server's ``sys.path``, so ``cwd`` decides which
    ``app`` package is served.
    """
    port = free_port()
    command = uvicorn_command(app, port, workers)
    return ServerProcess(app, command, port, http_ready(port), env=env, cwd=cwd, log=log)
