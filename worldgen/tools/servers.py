"""Server processes on loopback, for the tests, the benchmarks and ``make fleet``.

One way to run a child server (``worldgen serve``, ``redis-server``, a uvicorn app, nginx):

- a free port on 127.0.0.1 (:func:`free_port`);
- the child in its own session, so a signal reaches its whole process tree (uvicorn's worker
  processes included) and a Ctrl-C in the terminal reaches only the parent, which stops it;
- readiness by polling a probe (``GET /readyz`` answering 200, Redis answering ``PING``) until
  a deadline, failing early when the child exits;
- shutdown by SIGTERM (graceful: in-flight requests finish), then SIGKILL after a deadline;
- stdout and stderr in a log file, whose end every failure message quotes.

Example::

    server = worldgen_process(free_port(), clean_environment({"WORLDGEN_WARMUP": "false"}))
    with server:  # started and ready; stopped at the end
        httpx.get(server.url + "/v1/info")
"""

from __future__ import annotations

import contextlib
import dataclasses
import http.client
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import uvicorn

LOOPBACK = "127.0.0.1"
"""Every server here listens on loopback only."""
READY_TIMEOUT_SECONDS = 180.0
"""Start-up plus warm-up: with a cold numba cache the warm-up compiles every kernel (~60 s on
the development machine, far longer on a loaded CI box)."""
STOP_TIMEOUT_SECONDS = 40.0
"""SIGTERM to SIGKILL: longer than ``worldgen serve``'s graceful shutdown (30 s for in-flight
requests), so a server that drains in time is never killed."""
POLL_SECONDS = 0.1
"""Between readiness probes: a start takes seconds, so finer polling only burns CPU."""
PROBE_TIMEOUT_SECONDS = 1.0
"""One readiness probe: a server that is up answers in milliseconds."""
LOG_TAIL_CHARACTERS = 4000
"""How much of the end of a server's log a failure message quotes."""

Probe = Callable[[], bool]
"""True when the server is ready; never raises."""


def free_port() -> int:
    """A TCP port free on loopback right now (the kernel's pick; another process may take it
    before the server binds it, which start-up then reports)."""
    with socket.socket() as probe:
        probe.bind((LOOPBACK, 0))
        port: int = probe.getsockname()[1]
        return port


def http_ready(port: int, path: str = "/readyz") -> Probe:
    """A probe: ``GET path`` on ``port`` answers 200 (a plain connection: no proxy applies)."""

    def probe() -> bool:
        connection = http.client.HTTPConnection(LOOPBACK, port, timeout=PROBE_TIMEOUT_SECONDS)
        try:
            connection.request("GET", path)
            return connection.getresponse().status == 200
        except (OSError, http.client.HTTPException):
            return False
        finally:
            connection.close()

    return probe


def redis_ready(port: int) -> Probe:
    """A probe: the Redis server on ``port`` answers ``PING`` with ``+PONG``."""

    def probe() -> bool:
        try:
            with socket.create_connection((LOOPBACK, port), PROBE_TIMEOUT_SECONDS) as connection:
                connection.sendall(b"PING\r\n")
                return connection.recv(7) == b"+PONG\r\n"
        except OSError:
            return False

    return probe


def clean_environment(settings: Mapping[str, str] | None = None) -> dict[str, str]:
    """This process's environment without any inherited ``WORLDGEN_*`` variable, plus
    ``settings``: what a developer's shell exports cannot change what a test or benchmark runs."""
    inherited = {k: v for k, v in os.environ.items() if not k.startswith("WORLDGEN_")}
    return {**inherited, **(settings or {})}


@dataclasses.dataclass
class ServerProcess:
    """A server child process listening on ``port`` of loopback.

    ``command`` runs with ``env`` (default: this process's) in ``cwd``; ``ready`` says when it
    serves. Output goes to ``log`` (default: inherited from this process, as ``make fleet``
    wants). Use as a context manager, or call :meth:`start` and :meth:`stop`; it may be
    started again on the same port after a stop or a kill.
    """

    name: str
    command: Sequence[str]
    port: int
    ready: Probe
    env: Mapping[str, str] | None = None
    cwd: Path | None = None
    log: Path | None = None
    scheme: str = "http"
    process: subprocess.Popen[bytes] | None = dataclasses.field(default=None, init=False)

    @property
    def url(self) -> str:
        """``scheme://127.0.0.1:port``, no trailing slash."""
        return f"{self.scheme}://{LOOPBACK}:{self.port}"

    @property
    def pid(self) -> int:
        """The process id of the running server (also its process group's id)."""
        if self.process is None:
            raise RuntimeError(f"{self.name} is not running")
        return self.process.pid

    def start(self, timeout: float = READY_TIMEOUT_SECONDS) -> None:
        """Start the server and wait until it is ready; on failure kill it and raise a
        ``RuntimeError`` that quotes the end of its log."""
        self.launch()
        self.wait_ready(timeout)

    def launch(self) -> None:
        """Start the server without waiting (start several, then :meth:`wait_ready` each)."""
        if self.process is not None:
            raise RuntimeError(f"{self.name} is already running")
        output: int | None = None
        with contextlib.ExitStack() as files:
            if self.log is not None:
                output = files.enter_context(self.log.open("ab")).fileno()
            self.process = subprocess.Popen(
                self.command,
                env=None if self.env is None else dict(self.env),
                cwd=self.cwd,
                stdout=output,
                stderr=None if output is None else subprocess.STDOUT,
                start_new_session=True,
            )

    def wait_ready(self, timeout: float = READY_TIMEOUT_SECONDS) -> None:
        """Poll ``ready`` until it holds; kill the server and raise if it exits or the
        deadline passes first."""
        process = self.process
        if process is None:
            raise RuntimeError(f"{self.name} is not running")
        deadline = time.monotonic() + timeout
        while not self.ready():
            if process.poll() is not None:
                self._fail(f"exited with status {process.returncode} before it was ready")
            if time.monotonic() > deadline:
                self._fail(f"was not ready on port {self.port} within {timeout:g} s")
            time.sleep(POLL_SECONDS)

    def stop(self, timeout: float = STOP_TIMEOUT_SECONDS) -> int | None:
        """SIGTERM the server's process group, SIGKILL it if it has not exited after
        ``timeout`` seconds; its exit status (None if it was not running)."""
        process = self.process
        if process is None:
            return None
        self.signal(signal.SIGTERM)
        try:
            process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.signal(signal.SIGKILL)
            process.wait()
        self._reap_group()
        self.process = None
        return process.returncode

    def kill(self) -> None:
        """SIGKILL the server's process group at once (this works on a stopped process too)."""
        process = self.process
        if process is None:
            return
        self.signal(signal.SIGKILL)
        process.wait()
        self.process = None

    def signal(self, number: int) -> None:
        """Send signal ``number`` to the server's process group (e.g. SIGSTOP, SIGCONT)."""
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.pid, number)

    def log_text(self) -> str:
        """The whole log (empty when there is no log file)."""
        if self.log is None or not self.log.exists():
            return ""
        return self.log.read_text(errors="replace")

    def log_tail(self) -> str:
        """The end of the log (empty when there is no log file)."""
        if self.log is None or not self.log.exists():
            return ""
        return self.log.read_text(errors="replace")[-LOG_TAIL_CHARACTERS:]

    def _reap_group(self) -> None:
        """SIGKILL whatever the group still holds once its leader is gone (a worker process
        orphaned by a crashed supervisor must not outlive the server)."""
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.pid, signal.SIGKILL)

    def _fail(self, what: str) -> None:
        self.kill()
        tail = self.log_tail()
        raise RuntimeError(f"{self.name} {what}" + (f"; its log ends:\n{tail}" if tail else ""))

    def __enter__(self) -> ServerProcess:
        self.start()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.stop()


def worldgen_process(
    port: int, env: Mapping[str, str], *, workers: int = 1, log: Path | None = None
) -> ServerProcess:
    """``worldgen serve`` on 127.0.0.1 ``port`` with ``workers`` processes, configured by the
    ``WORLDGEN_*`` variables of ``env`` (see :func:`clean_environment`); ready when ``/readyz``
    says 200, i.e. after the warm-up and the store probe."""
    command = [sys.executable, "-m", "worldgen.tools.cli", "serve", "--host", LOOPBACK]
    return ServerProcess(
        name=f"worldgen serve on port {port}",
        command=[*command, "--port", str(port), "--workers", str(workers)],
        port=port,
        ready=http_ready(port),
        env=env,
        log=log,
    )


def redis_process(
    binary: str, port: int, directory: Path, *options: str, log: Path | None = None
) -> ServerProcess:
    """A private ``redis-server`` (``binary``) on 127.0.0.1 ``port``, without persistence,
    with its working files in ``directory`` and extra command-line ``options``."""
    return ServerProcess(
        name=f"redis-server on port {port}",
        command=[
            binary,
            *("--port", str(port), "--bind", LOOPBACK),
            *("--save", "", "--appendonly", "no", "--dir", str(directory)),
            *options,
        ],
        port=port,
        ready=redis_ready(port),
        log=log,
        scheme="redis",
    )


class AppThread:
    """An ASGI application under uvicorn in a background thread of this process, on a loopback
    port of its own (for tests and scripts that drive the app in-process, e.g. with a browser).

    The listening socket is bound before uvicorn starts (port 0: the kernel picks a free one),
    so no other process can take the port in between. ``make_app(port)`` builds the app for
    that port. uvicorn is imported when the thread starts (it is the server extra's).
    """

    def __init__(
        self, make_app: Callable[[int], Callable[..., Any]], *, graceful_seconds: int = 30
    ) -> None:
        self.socket = socket.socket()
        self.socket.bind((LOOPBACK, 0))
        self.port: int = self.socket.getsockname()[1]
        self._make_app = make_app
        self._graceful_seconds = graceful_seconds
        self._server: uvicorn.Server | None = None
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """``http://127.0.0.1:PORT``."""
        return f"http://{LOOPBACK}:{self.port}"

    @property
    def running(self) -> bool:
        """Whether the server's thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def start(self, timeout: float = READY_TIMEOUT_SECONDS) -> None:
        """Start serving; return once uvicorn listens, or raise ``RuntimeError``."""
        import uvicorn

        config = uvicorn.Config(
            self._make_app(self.port),
            log_level="warning",
            timeout_graceful_shutdown=self._graceful_seconds,
            proxy_headers=False,  # as `worldgen serve` by default: no X-Forwarded-For believed
        )
        server = uvicorn.Server(config)
        self._server = server
        self._thread = threading.Thread(
            target=server.run, kwargs={"sockets": [self.socket]}, daemon=True
        )
        self._thread.start()
        deadline = time.monotonic() + timeout
        while not server.started:
            if not self._thread.is_alive():
                raise RuntimeError(f"uvicorn on port {self.port} exited while starting")
            if time.monotonic() > deadline:
                raise RuntimeError(f"uvicorn on port {self.port} did not start in {timeout} s")
            time.sleep(POLL_SECONDS / 5)

    def stop(self, timeout: float = STOP_TIMEOUT_SECONDS) -> None:
        """Ask uvicorn to finish (graceful shutdown), wait for the thread, close the socket."""
        if self._server is not None and self._thread is not None:
            self._server.should_exit = True
            self._thread.join(timeout=timeout)
        self.socket.close()

    def __enter__(self) -> AppThread:
        self.start()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.stop()
