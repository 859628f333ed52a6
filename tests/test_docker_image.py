"""The Docker image, built and run: hermetic build, readiness, user, health, bytes, shutdown.

The image is built from docker/Dockerfile with ``--network none`` on a stand-in base (a Debian
bookworm root file system made with ``debootstrap`` and loaded with ``docker import``, since no
image registry need be reachable) and a wheelhouse of docker/requirements.lock downloaded
beforehand. Both are cached between runs under ``WORLDGEN_CI_CACHE`` (default
/var/cache/worldgen-ci), keyed by what they are made from. The tests use the Docker daemon that
answers already, or start one of their own (``dockerd`` with the vfs storage driver and no
bridge, so containers use the host network) and stop it at the end.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tarfile
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import brotli
import httpx
import pytest
import zstandard
from conftest import unavailable
from urls import world_url

from worldgen import World
from worldgen.formats.chunk import FORMATS, encode_chunk

BUILD_TIMEOUT_SECONDS = 1200  # a cold build installs ~40 wheels and compiles every kernel
pytestmark = [pytest.mark.slow, pytest.mark.timeout(2 * BUILD_TIMEOUT_SECONDS)]

ROOT = Path(__file__).resolve().parents[1]
CACHE = Path(os.environ.get("WORLDGEN_CI_CACHE", "/var/cache/worldgen-ci"))
BASE_RECIPE = {
    "suite": "bookworm",
    "variant": "minbase",
    "include": "python3,python3-venv",
    "mirror": "http://deb.debian.org/debian",
    "trimmed": "usr/share/doc usr/share/man usr/share/locale var/cache/apt var/lib/apt/lists",
}
"""What the stand-in base image is made of; its hash names the cached image."""
BUILD_REQUIREMENTS = ("setuptools==80.9.0", "wheel==0.45.1")
"""What pip's isolated build of the project needs (pyproject's build-system), pinned."""
CONTEXT_PATHS = ("pyproject.toml", "README.md", "worldgen", "app", "docker")
"""What the Dockerfile copies (as .dockerignore says)."""
SKIPPED_SUFFIXES = (".pyc", ".nbi", ".nbc")
IMAGE = "worldgen-ci:latest"
"""The tag of the image the tests build; kept so the next build reuses its dependency layer."""
UID = 10001
STORAGE_DRIVERS = ("overlay2", "vfs")
"""Tried in order when the tests start dockerd: overlay2 shares layers; vfs copies the whole file
system for every layer (minutes per build) but runs where overlay mounts are refused."""
EXEC_ROOT = "/run/worldgen-ci-docker"
DAEMON_START_SECONDS = 60.0  # dockerd starts in ~2 s; a loaded machine takes longer
READY_SECONDS = 60.0  # the image starts warm (~2 s idle); a loaded 2-core box takes ~15-40 s
HEALTHY_SECONDS = 30.0
STOP_SECONDS = 15.0  # SIGTERM to exit: uvicorn's graceful shutdown with nothing in flight
POLL_SECONDS = 0.2
HEALTH_INTERVAL = "1s"
"""Overrides the image's 10 s probe interval so the tests need not wait for it; the probe's
command is the image's own."""
CHUNK = (7, 2, 0, -3)


@dataclass(frozen=True)
class Docker:
    """A reachable Docker daemon: ``run`` calls its CLI."""

    env: dict[str, str]
    owned: bool

    def run(self, *args: str, timeout: float = 120, check: bool = True) -> str:
        result = subprocess.run(
            ["docker", *args],
            env=self.env,
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )
        if check and result.returncode != 0:
            raise RuntimeError(f"docker {' '.join(args)}: {result.stderr.strip()}")
        return result.stdout.strip()

    def answers(self) -> bool:
        try:
            self.run("version", "--format", "{{.Server.Version}}", timeout=10)
        except (RuntimeError, subprocess.TimeoutExpired):
            return False
        return True


def _start_daemon() -> tuple[Docker, subprocess.Popen[bytes] | None]:
    if shutil.which("docker") is None:
        unavailable("no docker client (make test installs docker.io)")
    existing = Docker(dict(os.environ), owned=False)
    if existing.answers():
        return existing, None
    socket_path = CACHE / "docker.sock"
    own = Docker({**os.environ, "DOCKER_HOST": f"unix://{socket_path}"}, owned=True)
    if own.answers():  # left running by an interrupted run
        return own, None
    dockerd = shutil.which("dockerd") or ""
    if not dockerd or os.geteuid() != 0:
        unavailable("no Docker daemon answers and dockerd cannot be started here")
    CACHE.mkdir(parents=True, exist_ok=True)
    for driver in STORAGE_DRIVERS:
        with (CACHE / "dockerd.log").open("wb") as log:
            process = subprocess.Popen(
                [
                    dockerd,
                    *("--storage-driver", driver, "--bridge=none", "--iptables=false"),
                    *("--data-root", str(CACHE / "docker"), "--exec-root", EXEC_ROOT),
                    *("--pidfile", str(CACHE / "docker.pid"), "--host", f"unix://{socket_path}"),
                ],
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        deadline = time.monotonic() + DAEMON_START_SECONDS
        while process.poll() is None and time.monotonic() < deadline:
            if own.answers():
                return own, process
            time.sleep(POLL_SECONDS)
        process.kill()
        process.wait()
    raise RuntimeError(f"dockerd did not start: see {CACHE / 'dockerd.log'}")


def _recipe_key(*parts: bytes) -> str:
    digest = hashlib.sha256()
    for part in parts:
        digest.update(hashlib.sha256(part).digest())
    return digest.hexdigest()[:16]


def base_image(docker: Docker) -> str:
    """The tag of the debootstrapped base, made (and its tarball cached) when missing."""
    key = _recipe_key(json.dumps(BASE_RECIPE, sort_keys=True).encode())
    tag = f"worldgen-ci-base:{key}"
    if docker.run("image", "ls", "--quiet", tag):
        return tag
    tarball = CACHE / f"base-{key}.tar"
    if not tarball.exists():
        if shutil.which("debootstrap") is None:
            unavailable("debootstrap is not installed (make test installs it)")
        rootfs = CACHE / f"rootfs-{key}.partial"
        shutil.rmtree(rootfs, ignore_errors=True)
        subprocess.run(
            [
                "debootstrap",
                f"--variant={BASE_RECIPE['variant']}",
                f"--include={BASE_RECIPE['include']}",
                BASE_RECIPE["suite"],
                str(rootfs),
                BASE_RECIPE["mirror"],
            ],
            check=True,
            capture_output=True,
            timeout=BUILD_TIMEOUT_SECONDS,
        )
        for trimmed in BASE_RECIPE["trimmed"].split():
            shutil.rmtree(rootfs / trimmed, ignore_errors=True)
        partial = tarball.with_suffix(".partial")
        subprocess.run(
            ["tar", "--numeric-owner", "-C", str(rootfs), "-cf", str(partial), "."], check=True
        )
        partial.rename(tarball)
        shutil.rmtree(rootfs)
    docker.run("import", str(tarball), tag, timeout=BUILD_TIMEOUT_SECONDS)
    return tag


def wheelhouse() -> Path:
    """Wheels of the lock file and the build requirements, downloaded once per lock file."""
    lock = (ROOT / "docker" / "requirements.lock").read_bytes()
    key = _recipe_key(lock, "\n".join(BUILD_REQUIREMENTS).encode())
    directory = CACHE / f"wheelhouse-{key}"
    if directory.exists():
        return directory
    partial = CACHE / f"wheelhouse-{key}.partial"
    shutil.rmtree(partial, ignore_errors=True)
    # Markers are dropped: they would be evaluated for this Python, not the image's.
    pins = [line.split(";")[0].strip() for line in lock.decode().splitlines()]
    subprocess.run(
        [
            *(sys.executable, "-m", "pip", "download", "--quiet", "--only-binary=:all:"),
            *("--no-deps", "--dest", str(partial)),
            *(pin for pin in pins if pin and not pin.startswith("#")),
            *BUILD_REQUIREMENTS,
        ],
        check=True,
        timeout=BUILD_TIMEOUT_SECONDS,
    )
    partial.rename(directory)
    return directory


def build_context(wheels: Path) -> bytes:
    """The build context as a tar: what the Dockerfile copies, plus docker/wheelhouse/.

    GNU format, not Python's default PAX: docker recognises a context on stdin as a tar by its
    first header, and PAX puts an extended header (the float mtime) first."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w", format=tarfile.GNU_FORMAT) as tar:
        for name in CONTEXT_PATHS:
            tar.add(ROOT / name, arcname=name, filter=_source_only)
        for wheel in sorted(wheels.iterdir()):
            tar.add(wheel, arcname=f"docker/wheelhouse/{wheel.name}")
    return buffer.getvalue()


def _source_only(member: tarfile.TarInfo) -> tarfile.TarInfo | None:
    name = Path(member.name)
    if "__pycache__" in name.parts or name.suffix in SKIPPED_SUFFIXES:
        return None
    if name.parts[:2] == ("docker", "wheelhouse"):
        return None  # a wheelhouse left in the checkout is not this build's
    return member


@dataclass(frozen=True)
class Built:
    docker: Docker
    image: str
    seconds: float
    size_bytes: int


@pytest.fixture(scope="module")
def built() -> Iterator[Built]:
    """The image, built hermetically; the daemon, if the fixture started it, stops after."""
    docker, daemon = _start_daemon()
    try:
        base = base_image(docker)
        context = build_context(wheelhouse())
        previous = docker.run("image", "ls", "--quiet", IMAGE)
        started = time.monotonic()
        result = subprocess.run(
            [
                *("docker", "build", "--network", "none", "--quiet", "-t", IMAGE),
                *("--build-arg", f"BASE_IMAGE={base}", "--build-arg", "PIP_NO_INDEX=1"),
                *("-f", "docker/Dockerfile", "-"),
            ],
            input=context,
            env=docker.env,
            capture_output=True,
            timeout=BUILD_TIMEOUT_SECONDS,
            check=False,
        )
        seconds = time.monotonic() - started
        assert result.returncode == 0, result.stderr.decode()
        if previous and previous != docker.run("image", "ls", "--quiet", IMAGE):
            # the previous image, now untagged; the build stages stay as the layer cache
            docker.run("image", "rm", previous, check=False)
        size = int(docker.run("image", "inspect", "--format", "{{.Size}}", IMAGE))
        sys.stderr.write(f"\nimage {IMAGE}: built in {seconds:.1f} s, {size / 1e6:.0f} MB\n")
        yield Built(docker, IMAGE, seconds, size)
    finally:
        if daemon is not None:
            daemon.send_signal(signal.SIGTERM)
            try:
                daemon.wait(timeout=DAEMON_START_SECONDS)
            except subprocess.TimeoutExpired:
                daemon.kill()
                daemon.wait()


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
    return port


class Container:
    """A container of the image on the host network, on a free port; removed at the end."""

    def __init__(self, built: Built, *extra: str, port: int | None = None) -> None:
        self.docker = built.docker
        self.port = port if port is not None else free_port()
        self.name = f"worldgen-test-{uuid.uuid4().hex[:12]}"
        self.docker.run(
            *("run", "--detach", "--name", self.name, "--network", "host"),
            *("--health-interval", HEALTH_INTERVAL, "--health-start-period", "0s"),
            *("--env", f"WORLDGEN_PORT={self.port}", "--env", "WORLDGEN_WORKERS=1"),
            *extra,
            built.image,
        )

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def wait_ready(self) -> float:
        """Seconds until /readyz answers 200; fails after READY_SECONDS."""
        started = time.monotonic()
        while time.monotonic() - started < READY_SECONDS:
            try:
                if httpx.get(self.url + "/readyz", timeout=1.0).status_code == 200:
                    return time.monotonic() - started
            except httpx.HTTPError:
                pass
            time.sleep(POLL_SECONDS)
        pytest.fail(f"not ready within {READY_SECONDS} s:\n{self.logs()}")

    def health(self) -> str:
        return self.docker.run("inspect", "--format", "{{.State.Health.Status}}", self.name)

    def wait_healthy(self) -> None:
        deadline = time.monotonic() + HEALTHY_SECONDS
        while (status := self.health()) != "healthy":
            if time.monotonic() > deadline:
                pytest.fail(f"health is {status!r} after {HEALTHY_SECONDS} s:\n{self.logs()}")
            time.sleep(POLL_SECONDS)

    def logs(self) -> str:
        """What the container wrote to stdout and stderr (uvicorn logs to stderr)."""
        return subprocess.run(
            ["docker", "logs", self.name],
            env=self.docker.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            timeout=60,
            check=False,
        ).stdout

    def remove(self) -> None:
        self.docker.run("rm", "--force", "--volumes", self.name, check=False)


@pytest.fixture
def container(built: Built) -> Iterator[Container]:
    running = Container(built)
    yield running
    running.remove()


def test_the_image_is_small_and_holds_no_build_tools_or_tests(built: Built) -> None:
    assert built.size_bytes < 700e6  # base ~120 MB, numba + llvmlite + numpy ~350 MB
    listing = built.docker.run(
        "run", "--rm", "--entrypoint", "sh", built.image, "-c",
        "ls /opt/worldgen/bin; ls /home/worldgen; command -v gcc cc pip || true",
    )  # fmt: skip
    names = listing.split()
    assert "worldgen" in names
    assert "pip" not in names
    assert not any(name.endswith(("gcc", "/cc")) for name in names)
    assert "tests" not in names


def test_it_starts_ready_as_non_root_and_serves_the_library_bytes(container: Container) -> None:
    seconds = container.wait_ready()
    sys.stderr.write(f"\ncontainer ready {seconds:.1f} s after docker run returned\n")
    top = container.docker.run("top", container.name, "-eo", "pid,uid,args")
    server_lines = [line for line in top.splitlines()[1:] if "worldgen" in line]
    assert server_lines
    assert all(line.split()[1] == str(UID) for line in server_lines), top
    seed, cx, cy, cz = CHUNK
    world = World(seed, "default")
    chunk = world.chunk(cx, cy, cz)
    for name in ("voxels", "glb"):
        response = httpx.get(
            f"{container.url}{world_url(seed)}/chunks/{cx}/{cy}/{cz}.{name}",
            headers={"Accept-Encoding": "identity"},
            timeout=60.0,
        )
        assert response.status_code == 200
        assert response.content == encode_chunk(world, chunk, FORMATS[name]).data


def test_it_compresses_with_every_coding_the_api_page_names(container: Container) -> None:
    container.wait_ready()
    info = httpx.get(f"{container.url}/v1/info", timeout=60.0).json()
    assert {"gzip", "br", "zstd"} <= set(info["encodings"]), info["encodings"]
    seed, cx, cy, cz = CHUNK
    url = f"{container.url}{world_url(seed)}/chunks/{cx}/{cy}/{cz}.voxels"
    expected = World(seed, "default").chunk(cx, cy, cz).materials.tobytes()
    decoders = {"br": brotli.decompress, "zstd": zstandard.ZstdDecompressor().decompress}
    for coding, decode in decoders.items():
        with httpx.stream("GET", url, headers={"Accept-Encoding": coding}, timeout=60.0) as sent:
            assert sent.headers["Content-Encoding"] == coding
            assert decode(b"".join(sent.iter_raw())) == expected  # the body as sent


def test_two_workers_load_the_baked_kernels_and_none_dies(built: Built) -> None:
    running = Container(built, "--env", "WORLDGEN_WORKERS=2", "--env", "WORLDGEN_LOG_LEVEL=info")
    try:
        seconds = running.wait_ready()
        deadline = time.monotonic() + READY_SECONDS
        while (logs := running.logs()).count("warm-up done") < 2:
            assert time.monotonic() < deadline, logs
            time.sleep(POLL_SECONDS)
        sys.stderr.write(f"\ntwo workers ready {seconds:.1f} s after docker run returned\n")
        # Both workers load what the build compiled; neither compiles, neither dies.
        assert logs.count("warm-up done: kernels loaded from") == 2, logs
        assert "died" not in logs
        assert "replaces it" not in logs
    finally:
        running.remove()


def test_its_healthcheck_turns_healthy(container: Container) -> None:
    container.wait_ready()
    container.wait_healthy()


def test_it_turns_healthy_on_a_non_default_port(built: Built) -> None:
    port = free_port()
    assert port != 8000
    running = Container(built, port=port)
    try:
        running.wait_ready()
        running.wait_healthy()
    finally:
        running.remove()


def test_sigterm_stops_it_gracefully_within_the_bound(container: Container) -> None:
    container.wait_ready()
    started = time.monotonic()
    container.docker.run("kill", "--signal", "TERM", container.name)
    container.docker.run("wait", container.name, timeout=STOP_SECONDS * 2)
    elapsed = time.monotonic() - started
    assert elapsed < STOP_SECONDS
    exit_code = container.docker.run("inspect", "--format", "{{.State.ExitCode}}", container.name)
    assert exit_code == "0", container.logs()
    assert "Finished server process" in container.logs()


def test_it_runs_read_only_with_a_writable_cache_volume(built: Built) -> None:
    volume = f"worldgen-test-{uuid.uuid4().hex[:12]}"
    running = Container(
        built,
        *("--read-only", "--volume", f"{volume}:/home/worldgen/cache"),
        *("--env", "WORLDGEN_WORKERS=2"),  # worker processes keep their metrics in TMPDIR
        port=free_port(),
    )
    try:
        running.wait_ready()
        path = f"{world_url(11)}/chunks/0/0/0.voxels"
        first = httpx.get(running.url + path, timeout=60.0)
        assert first.status_code == 200
        listing = built.docker.run(
            "exec", running.name, "sh", "-c", "ls -A /home/worldgen/cache/chunks | wc -l"
        )
        assert int(listing) > 0  # the disk cache wrote into the volume
        denied = built.docker.run(
            "exec", running.name, "sh", "-c", "touch /home/worldgen/x 2>&1 || true"
        )
        assert "Read-only file system" in denied
        running.wait_healthy()
    finally:
        running.remove()
        built.docker.run("volume", "rm", "--force", volume, check=False)
