"""``worldgen serve``: the HTTP service under uvicorn, a command the ``app`` package adds to the
``worldgen`` CLI through the ``worldgen.commands`` entry point group.

Importing this module imports neither FastAPI nor uvicorn: the command does, when it runs, so
``worldgen --help`` works on a library-only install and ``worldgen serve`` there says which
extra to install.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import importlib.util
import os
import sys
import tempfile
from typing import Any

GRACEFUL_SHUTDOWN_SECONDS = 30
"""On SIGTERM, in-flight requests get this long to finish (a batch of 256 cold chunks takes a
few seconds) before connections are closed."""
EXIT_MISSING_EXTRA = 1
"""``serve`` without the server's dependencies installed."""
EXIT_STARTUP_FAILED = 3
"""The server did not start (the port is taken, the application failed to load): uvicorn's
own status for it."""


def add_command(commands: Any) -> None:
    """Add ``serve`` to the ``worldgen`` CLI's sub-command parsers (argparse's special action
    object, which has no public type)."""
    serve: argparse.ArgumentParser = commands.add_parser(
        "serve",
        help="run the HTTP service",
        description="Run the HTTP service under uvicorn. Defaults come from WORLDGEN_* "
        "environment variables (127.0.0.1:8000, one worker process per core, the embedded "
        "disk cache); flags override them.",
    )
    serve.add_argument("--host", help="address to listen on (WORLDGEN_HOST)")
    serve.add_argument("--port", type=int, help="TCP port (WORLDGEN_PORT)")
    serve.add_argument("--workers", type=int, help="worker processes (WORLDGEN_WORKERS)")
    serve.set_defaults(handler=serve_command)


def logging_config(uvicorn_config: dict[str, Any]) -> dict[str, Any]:
    """uvicorn's logging configuration with the service's own loggers (``app``, ``worldgen``)
    on its handler: the warm-up, the kernel cache, the breakers and the supervisor report
    there (their levels come from ``WORLDGEN_LOG_LEVEL``, set by the application)."""
    config = copy.deepcopy(uvicorn_config)
    for name in ("app", "worldgen"):
        config["loggers"][name] = {"handlers": ["default"], "propagate": False}
    return config


def http_options() -> dict[str, Any]:
    """uvicorn's HTTP protocol, with the request head bounded (``app.limits.MAX_HEAD_BYTES``):
    httptools (llhttp) bounds nothing itself, so its protocol is
    :class:`app.http_head.BoundedHttpToolsProtocol`; h11, used where httptools is missing,
    has its own bound on an incomplete head."""
    from app.limits import MAX_HEAD_BYTES

    options: dict[str, Any] = {"h11_max_incomplete_event_size": MAX_HEAD_BYTES}
    if importlib.util.find_spec("httptools") is None:
        return {**options, "http": "h11"}
    from app.http_head import BoundedHttpToolsProtocol

    return {**options, "http": BoundedHttpToolsProtocol}


def proxy_options(trusted_proxies: list[str]) -> dict[str, Any]:
    """uvicorn's handling of X-Forwarded-For and -Proto: only from ``trusted_proxies``
    (uvicorn's own default trusts loopback, where any local client can spell the header)."""
    return {"proxy_headers": bool(trusted_proxies), "forwarded_allow_ips": list(trusted_proxies)}


def serve_command(args: argparse.Namespace) -> int:
    """Run the server until SIGINT or SIGTERM; returns the exit status."""
    try:
        import uvicorn

        from app.settings import Settings
    except ImportError as error:
        sys.stderr.write(
            f"worldgen serve: error: the HTTP service needs its extra ({error.name} is missing): "
            "pip install 'worldgen[server]'\n"
        )
        return EXIT_MISSING_EXTRA

    # Flags override WORLDGEN_* variables; uvicorn's worker processes re-read the environment
    # when they call the factory, so the overrides go there.
    for name in ("host", "port", "workers"):
        value = getattr(args, name)
        if value is not None:
            os.environ[f"WORLDGEN_{name.upper()}"] = str(value)
    settings = Settings()
    with contextlib.ExitStack() as cleanup:
        if settings.workers > 1 and "PROMETHEUS_MULTIPROC_DIR" not in os.environ:
            # Each worker process writes its metrics here and /metrics adds them all up,
            # whichever worker answers the scrape; removed when the server stops.
            metrics_dir = cleanup.enter_context(
                tempfile.TemporaryDirectory(prefix="worldgen-metrics-")
            )
            os.environ["PROMETHEUS_MULTIPROC_DIR"] = metrics_dir
        # A crash in native code (a kernel) prints the Python stack of every thread.
        os.environ.setdefault("PYTHONFAULTHANDLER", "1")
        config = uvicorn.Config(
            "app.main:create_app",
            factory=True,
            host=settings.host,
            port=settings.port,
            workers=settings.workers,
            log_level=settings.log_level,
            log_config=logging_config(uvicorn.config.LOGGING_CONFIG),
            timeout_graceful_shutdown=GRACEFUL_SHUTDOWN_SECONDS,
            **proxy_options(settings.trusted_proxies),
            **http_options(),
        )
        server = uvicorn.Server(config)
        if config.workers > 1:
            from app.supervisor import WorkerSupervisor

            WorkerSupervisor(config, sockets=[config.bind_socket()]).run()
        else:
            server.run()
            if not server.started:
                return EXIT_STARTUP_FAILED
    return 0
