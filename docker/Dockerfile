# syntax=docker/dockerfile:1
# worldgen: the HTTP service in a slim image. Build from the repository root:
#   docker build -f docker/Dockerfile -t worldgen .
# Configure with WORLDGEN_* variables (see app/settings.py), e.g. WORLDGEN_REDIS_URL.
#
# A hermetic build (no network): a base with python3 and python3-venv, and a wheelhouse in the
# build context (docker/wheelhouse/: `pip download` of docker/requirements.lock, setuptools and
# wheel) as the only package source:
#   docker build -f docker/Dockerfile --network none \
#     --build-arg BASE_IMAGE=debian-with-python:tag --build-arg PIP_NO_INDEX=1 .
ARG BASE_IMAGE=python:3.11.11-slim-bookworm

# Few instructions after the large layers: on a copy-on-write-less storage driver (vfs) each
# one copies the whole file system.

# --- build: a virtual environment with the pinned dependencies and the project ---------------
FROM ${BASE_IMAGE} AS build
# 0: pip may use the index (PyPI); 1: only the wheelhouse (pip reads PIP_NO_INDEX itself).
ARG PIP_NO_INDEX=0
# The wildcard makes the wheelhouse optional: without it only the lock file is copied.
COPY docker/requirements.lock docker/wheelhouse* /wheelhouse/
# The dependencies first, in a layer of their own that a change to the code leaves cached.
RUN python3 -m venv /opt/worldgen \
    && /opt/worldgen/bin/pip install --no-cache-dir --find-links /wheelhouse \
        -r /wheelhouse/requirements.lock
# The context is what .dockerignore lets through: pyproject.toml, README.md, worldgen/, app/.
COPY . /src
# pip and setuptools leave the environment afterwards: the runtime image installs nothing.
RUN /opt/worldgen/bin/pip install --no-cache-dir --find-links /wheelhouse --no-deps /src \
    && /opt/worldgen/bin/pip uninstall --yes --quiet pip setuptools

# --- runtime ---------------------------------------------------------------------------------
FROM ${BASE_IMAGE}
ENV PATH=/opt/worldgen/bin:$PATH \
    PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    NUMBA_CACHE_DIR=/home/worldgen/cache/numba \
    WORLDGEN_CACHE_DIR=/home/worldgen/cache/chunks \
    TMPDIR=/home/worldgen/cache/tmp \
    WORLDGEN_HOST=0.0.0.0 \
    WORLDGEN_PORT=8000
EXPOSE 8000
# The probe asks the port the service listens on (WORLDGEN_PORT), not a fixed 8000.
HEALTHCHECK --interval=10s --timeout=3s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ.get('WORLDGEN_PORT', '8000') + '/healthz', timeout=2)"]
CMD ["worldgen", "serve"]
RUN groupadd --system --gid 10001 worldgen \
    && useradd --system --uid 10001 --gid worldgen --create-home --home-dir /home/worldgen worldgen
USER 10001:10001
WORKDIR /home/worldgen
COPY --from=build /opt/worldgen /opt/worldgen
# Compile every numba kernel into NUMBA_CACHE_DIR now, so a container starts warm. Everything
# the service writes is under /home/worldgen/cache: the numba cache (numba refuses a cache
# directory it cannot write), the chunk cache and temporary files (the metrics of worker
# processes). With --read-only, mount a volume there: a new named volume starts as a copy of
# this directory, compiled kernels included.
RUN worldgen warmup && mkdir -p "$WORLDGEN_CACHE_DIR" "$TMPDIR"
