# syntax=docker/dockerfile:1
# worldgen: the HTTP service in a slim image. Build from the repository root:
#   docker build -f docker/Dockerfile -t worldgen .
# Configure with WORLDGEN_* variables (see app/settings.py), e.g. WORLDGEN_REDIS_URL.

# --- build: wheels of the project and its pinned runtime dependencies ---------------------
FROM python:3.11.11-slim-bookworm AS build
WORKDIR /src
COPY docker/requirements.lock /src/docker/requirements.lock
RUN pip install --no-cache-dir --prefix=/install -r docker/requirements.lock
COPY pyproject.toml README.md /src/
COPY worldgen /src/worldgen
COPY app /src/app
RUN pip install --no-cache-dir --no-deps --prefix=/install /src

# --- runtime ---------------------------------------------------------------------------------
FROM python:3.11.11-slim-bookworm
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    NUMBA_CACHE_DIR=/home/worldgen/numba-cache \
    WORLDGEN_CACHE_DIR=/home/worldgen/chunks \
    WORLDGEN_HOST=0.0.0.0 \
    WORLDGEN_PORT=8000
RUN groupadd --system --gid 10001 worldgen \
    && useradd --system --uid 10001 --gid worldgen --create-home --home-dir /home/worldgen worldgen
COPY --from=build /install /usr/local
USER 10001:10001
WORKDIR /home/worldgen
# Compile every numba kernel into NUMBA_CACHE_DIR now, so a container starts warm.
RUN worldgen warmup
EXPOSE 8000
HEALTHCHECK --interval=10s --timeout=3s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=2)"]
CMD ["worldgen", "serve", "--host", "0.0.0.0"]
