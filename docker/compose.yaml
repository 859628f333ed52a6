# A fleet: three stateless worldgen replicas sharing one Redis, behind nginx (an edge cache).
#   docker compose -f docker/compose.yaml up --build
# then http://localhost:8080/v1/worlds/42/chunks/0/0/0.glb
name: worldgen

x-replica: &replica
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: worldgen:local
  environment:
    WORLDGEN_REDIS_URL: redis://redis:6379/0
    # the durable tier: what Redis evicts (pre-generated regions, custom configs) stays here
    WORLDGEN_POSTGRES_URL: postgresql://worldgen:${WORLDGEN_POSTGRES_PASSWORD:-worldgen}@postgres:5432/worldgen
    WORLDGEN_WORKERS: "2"
    WORLDGEN_LOG_LEVEL: info
    # Only nginx's X-Forwarded-For is believed: the rate limit of POST /v1/worlds counts the
    # client nginx saw, not nginx (which every client would share) nor what a client spells.
    WORLDGEN_TRUSTED_PROXIES: 172.30.0.10
  depends_on:
    redis:
      condition: service_healthy
    postgres:
      condition: service_healthy
  restart: unless-stopped
  # On `docker compose stop` a replica gets SIGTERM, finishes its in-flight requests (up to
  # app/serve.py's GRACEFUL_SHUTDOWN_SECONDS, 30 s), then writes its pending background
  # writes to Redis and disk; Docker's default of 10 s before SIGKILL would cut both short.
  stop_grace_period: 45s

services:
  redis:
    image: redis:7.4.2-alpine
    # A cache, not a database: bounded memory, least recently used keys evicted, no disk.
    command: ["redis-server", "--maxmemory", "1gb", "--maxmemory-policy", "allkeys-lru",
              "--save", "", "--appendonly", "no"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 2s
      retries: 10
    restart: unless-stopped

  postgres:
    image: postgres:16.6-alpine
    environment:
      POSTGRES_USER: worldgen
      POSTGRES_PASSWORD: ${WORLDGEN_POSTGRES_PASSWORD:-worldgen}
      POSTGRES_DB: worldgen
    volumes:
      - chunks:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "worldgen", "-d", "worldgen"]
      interval: 5s
      timeout: 2s
      retries: 10
    restart: unless-stopped

  worldgen-1: *replica
  worldgen-2: *replica
  worldgen-3: *replica

  nginx:
    image: nginx:1.27.3-alpine
    ports:
      - "8080:80"
    networks:
      default:
        ipv4_address: 172.30.0.10  # the replicas' WORLDGEN_TRUSTED_PROXIES
    volumes:
      - ./nginx.conf:/etc/nginx/nginx.conf:ro
      - edge-cache:/var/cache/nginx  # the edge cache (proxy_cache_path) survives restarts
    depends_on:
      - worldgen-1
      - worldgen-2
      - worldgen-3
    restart: unless-stopped

networks:
  default:
    ipam:
      config:
        - subnet: 172.30.0.0/24  # fixed, so nginx has the address the replicas trust
          ip_range: 172.30.0.128/25  # the other containers' addresses: never nginx's

volumes:
  edge-cache:
  chunks:
