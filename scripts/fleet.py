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
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

READY_TIMEOUT_SECONDS = 180.0  # a first warm-up compiles every kernel
POLL_SECONDS = 0.2
REDIS_OPTIONS = (
    *("--bind", "127.0.0.1", "--save", "", "--appendonly", "no"),
    *("--maxmemory", "256mb", "--maxmemory-policy", "allkeys-lru"),  # a cache: bounded, LRU
)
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


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def wait_ready(url: str, process: subprocess.Popen[bytes]) -> None:
    deadline = time.monotonic() + READY_TIMEOUT_SECONDS
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"{url}: the process exited with {process.returncode}")
        try:
            with urllib.request.urlopen(f"{url}/readyz", timeout=1) as response:
                if response.status == 200:
                    return
        except OSError:
            pass
        time.sleep(POLL_SECONDS)
    raise RuntimeError(f"{url} did not get ready in {READY_TIMEOUT_SECONDS:.0f} s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replicas", type=int, default=2)
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="worldgen-fleet-"))
    processes: list[subprocess.Popen[bytes]] = []
    try:
        redis_port = free_port()
        processes.append(
            subprocess.Popen(
                ["redis-server", "--port", str(redis_port), "--dir", str(root), *REDIS_OPTIONS],
                stdout=subprocess.DEVNULL,
            )
        )
        redis_url = f"redis://127.0.0.1:{redis_port}/0"
        replicas = []
        for index in range(args.replicas):
            port = free_port()
            env = {
                **os.environ,
                "WORLDGEN_REDIS_URL": redis_url,
                "WORLDGEN_CACHE_DIR": str(root / f"cache-{index}"),
            }
            command = [sys.executable, "-m", "worldgen.tools.cli", "serve", "--port", str(port)]
            process = subprocess.Popen([*command, "--workers", "1"], env=env)
            processes.append(process)
            replicas.append((f"http://127.0.0.1:{port}", process))
        for url, process in replicas:
            wait_ready(url, process)
        print(f"redis:    {redis_url}")
        for url, _ in replicas:
            print(f"replica:  {url}")
        nginx = shutil.which("nginx")
        if nginx is None:
            print("nginx:    not installed, no load balancer (apt-get install nginx)")
        else:
            port = free_port()
            servers = "\n".join(f"        server {url[len('http://') :]};" for url, _ in replicas)
            config = root / "nginx.conf"
            config.write_text(NGINX_CONFIG.format(root=root, servers=servers, port=port))
            processes.append(subprocess.Popen([nginx, "-c", str(config), "-p", str(root)]))
            print(f"balancer: http://127.0.0.1:{port}")
        print("Ctrl-C stops the fleet.")
        signal.signal(signal.SIGTERM, signal.default_int_handler)
        while True:
            signal.pause()
    except KeyboardInterrupt:
        pass
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
