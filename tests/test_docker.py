"""The container files: hadolint on the Dockerfile, pinned images in compose, the nginx config."""

from __future__ import annotations

import ipaddress
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

DOCKER = Path(__file__).parent.parent / "docker"
PINNED_TAG = re.compile(r"^[\w./-]+:\d+\.\d+\.\d+[\w.-]*$")
"""An image reference with a full major.minor.patch version tag."""
PINNED_POSTGRES = re.compile(r"^postgres:\d+\.\d+-[\w.-]+$")
"""PostgreSQL's full versions have two parts since 10 (major.minor), e.g. postgres:16.6-alpine."""


def hadolint() -> str:
    candidate = Path(sys.executable).parent / "hadolint"
    found = str(candidate) if candidate.exists() else shutil.which("hadolint")
    if found is None:
        if os.environ.get("CI") == "true":
            pytest.fail("hadolint is not installed (CI=true: the Dockerfile must be linted)")
        pytest.skip("hadolint is not installed")
    return found


def test_dockerfile_passes_hadolint() -> None:
    result = subprocess.run(
        [hadolint(), "--failure-threshold", "info", str(DOCKER / "Dockerfile")],
        capture_output=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 0, result.stdout.decode() + result.stderr.decode()


def test_dockerfile_pins_its_base_and_runs_warm_as_non_root() -> None:
    text = (DOCKER / "Dockerfile").read_text()
    (default_base,) = re.findall(r"^ARG BASE_IMAGE=(\S+)", text, flags=re.MULTILINE)
    assert PINNED_TAG.match(default_base)
    bases = re.findall(r"^FROM (\S+)", text, flags=re.MULTILINE)
    assert bases
    assert all(base == "${BASE_IMAGE}" or PINNED_TAG.match(base) for base in bases)
    user = text.index("\nUSER ")
    assert "root" not in text[user : text.index("\n", user + 1)]
    assert text.index("RUN worldgen warmup") > user  # the cache belongs to the runtime user
    healthcheck = text[text.index("\nHEALTHCHECK") : text.index("\nCMD")]
    assert "/healthz" in healthcheck
    assert "WORLDGEN_PORT" in healthcheck  # the probe follows the configured port
    assert ":8000/" not in healthcheck


def test_lock_file_pins_every_runtime_dependency() -> None:
    lines = [
        line
        for line in (DOCKER / "requirements.lock").read_text().splitlines()
        if line and not line.startswith("#")
    ]
    # a pin, optionally for some Pythons only (an environment marker)
    assert all(
        re.match(r'^[\w.-]+==[\w.]+(; python_full_version < "[\d.]+")?$', line) for line in lines
    )
    names = {line.split("==")[0].lower().replace("_", "-") for line in lines}
    # Everything the library and the `server` extra require (the image lacked two of the
    # library's once, and every container died importing them).
    project = tomllib.loads((DOCKER.parent / "pyproject.toml").read_text())["project"]
    required = {
        re.match(r"[A-Za-z0-9_.-]+", spec)[0].lower().replace("_", "-")  # type: ignore[index]
        for spec in project["dependencies"] + project["optional-dependencies"]["server"]
    }
    assert required <= names, f"not in the lock: {sorted(required - names)}"


def test_compose_pins_images_and_shares_redis() -> None:
    yaml = pytest.importorskip("yaml")
    compose = yaml.safe_load((DOCKER / "compose.yaml").read_text())
    services = compose["services"]
    images = [s["image"] for s in services.values() if "build" not in s]
    assert images
    assert all(PINNED_TAG.match(image) or PINNED_POSTGRES.match(image) for image in images)
    replicas = [s for s in services.values() if "build" in s]
    assert len(replicas) == 3
    assert {r["environment"]["WORLDGEN_REDIS_URL"] for r in replicas} == {"redis://redis:6379/0"}
    redis_command = " ".join(services["redis"]["command"])
    assert "--maxmemory-policy allkeys-lru" in redis_command
    assert "--maxmemory " in redis_command


def test_nginx_balances_every_replica() -> None:
    config = (DOCKER / "nginx.conf").read_text()
    yaml = pytest.importorskip("yaml")
    compose = yaml.safe_load((DOCKER / "compose.yaml").read_text())
    replicas = [name for name, s in compose["services"].items() if "build" in s]
    for name in replicas:
        assert f"server {name}:8000" in config
    for directive in ("proxy_next_upstream error timeout", "keepalive ", "gzip off;"):
        assert directive in config
    assert config.count("{") == config.count("}")


FORWARDED_FOR = "proxy_set_header X-Forwarded-For $proxy_add_x_forwarded_for;"


def test_replicas_trust_nginx_alone_and_nginx_forwards_the_client() -> None:
    yaml = pytest.importorskip("yaml")
    compose = yaml.safe_load((DOCKER / "compose.yaml").read_text())
    nginx = compose["services"]["nginx"]["networks"]["default"]["ipv4_address"]
    (subnet,) = compose["networks"]["default"]["ipam"]["config"]
    assert ipaddress.ip_address(nginx) in ipaddress.ip_network(subnet["subnet"])
    assert ipaddress.ip_address(nginx) not in ipaddress.ip_network(subnet["ip_range"])
    replicas = [s for s in compose["services"].values() if "build" in s]
    assert {r["environment"]["WORLDGEN_TRUSTED_PROXIES"] for r in replicas} == {nginx}
    # nginx appends the client's address; a location with proxy_set_header lines of its own
    # inherits none of the server's, so each such location must set it again.
    config = (DOCKER / "nginx.conf").read_text()
    locations = re.findall(r"\blocation [^{]*\{([^{}]*)\}", config)
    assert locations
    server_level = re.sub(r"\blocation [^{]*\{[^{}]*\}", "", config)
    for block in [server_level, *locations]:
        if "proxy_set_header" in block:
            assert FORWARDED_FOR in block, block


SHUTDOWN_FLUSH_SECONDS = 10
"""After the graceful timeout, what a replica may still need: its background writes (each
bounded by its tier's deadline, about 1.5 s, written concurrently) and closing the stores."""
DURATION_UNITS = {"h": 3600.0, "m": 60.0, "s": 1.0, "ms": 1e-3, "us": 1e-6}


def _seconds(duration: str) -> float:
    """A compose duration such as ``1m30s`` in seconds."""
    parts = re.findall(r"(\d+(?:\.\d+)?)(h|ms|us|m|s)", duration)
    assert "".join(number + unit for number, unit in parts) == duration, duration
    return sum(float(number) * DURATION_UNITS[unit] for number, unit in parts)


def test_replicas_get_time_to_finish_and_flush_before_sigkill() -> None:
    from app.serve import GRACEFUL_SHUTDOWN_SECONDS

    yaml = pytest.importorskip("yaml")
    compose = yaml.safe_load((DOCKER / "compose.yaml").read_text())
    replicas = [s for s in compose["services"].values() if "build" in s]
    assert replicas
    for replica in replicas:
        grace = _seconds(str(replica["stop_grace_period"]))
        assert grace >= GRACEFUL_SHUTDOWN_SECONDS + SHUTDOWN_FLUSH_SECONDS
