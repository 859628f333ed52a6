"""Start the compose topology on this machine, without Docker: ``make fleet``.

A private redis-server on a free port, two ``worldgen serve`` replicas sharing it (each with
its own disk cache under a temporary directory) and, when the ``nginx`` binary exists, nginx
in front of them. Prints the URLs; Ctrl-C stops everything it started.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import sys
import tempfile
from pathlib import Path

from worldgen.tools.servers import (
    LOOPBACK,
    ServerProcess,
    free_port,
    http_ready,
    redis_process,
    worldgen_process,
)

REDIS_OPTIONS = (
    *("--maxmemory", "256mb", "--maxmemory-policy", "allkeys-lru"),  # a cache: bounded, LRU
)
NGINX_READY_TIMEOUT_SECONDS = 10.0
"""nginx starts in milliseconds; the replicas behind it are ready already."""
NGINX_CONFIG = """
worker_processes 1;
daemon off;
pid {root}/nginx.pid;
error_log {root}/nginx-error.log;
events {{ worker_connections 1024; }}
http {{
    access_log off;
    gzip off;
    client_body_temp_path {root}/body;
    proxy_temp_path {root}/proxy;
    upstream worldgen {{
{servers}
        keepalive 32;
    }}
    server {{
        listen 127.0.0.1:{port};
        location / {{
            proxy_pass http://worldgen;
            proxy_http_version 1.1;
            proxy_set_header Connection "";
            proxy_next_upstream error timeout http_502 http_503 http_504;
        }}
    }}
}}
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replicas", type=int, default=2)
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="worldgen-fleet-"))
    started: list[ServerProcess] = []
    try:
        redis = redis_process(
            "redis-server", free_port(), root, *REDIS_OPTIONS, log=root / "redis.log"
        )
        started.append(redis)
        redis.start()
        redis_url = f"{redis.url}/0"
        replicas = []
        for index in range(args.replicas):
            env = {
                **os.environ,
                "WORLDGEN_REDIS_URL": redis_url,
                "WORLDGEN_CACHE_DIR": str(root / f"cache-{index}"),
            }
            replica = worldgen_process(free_port(), env)
            started.append(replica)
            replicas.append(replica)
            replica.launch()  # all warm up at once
        for replica in replicas:
            replica.wait_ready()
        print(f"redis:    {redis_url}")
        for replica in replicas:
            print(f"replica:  {replica.url}")
        nginx = shutil.which("nginx")
        if nginx is None:
            print("nginx:    not installed, no load balancer (apt-get install nginx)")
        else:
            port = free_port()
            servers = "\n".join(f"        server {LOOPBACK}:{r.port};" for r in replicas)
            config = root / "nginx.conf"
            config.write_text(NGINX_CONFIG.format(root=root, servers=servers, port=port))
            balancer = ServerProcess(
                "nginx",
                [nginx, "-c", str(config), "-p", str(root)],
                port,
                http_ready(port, "/healthz"),
            )
            started.append(balancer)
            balancer.start(timeout=NGINX_READY_TIMEOUT_SECONDS)
            print(f"balancer: {balancer.url}")
        print("Ctrl-C stops the fleet.")
        signal.signal(signal.SIGTERM, signal.default_int_handler)
        while True:
            signal.pause()
    except KeyboardInterrupt:
        pass
    finally:
        for server in reversed(started):
            server.stop()
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
