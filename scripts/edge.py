"""The edge cache of docker/nginx.conf, run by a local nginx in front of local replicas.

``render_config`` turns the deployment's configuration into one for this machine: the same
cache, keys and rules, with the compose service names replaced by loopback ports and every
path under one directory; ``edge_process`` runs nginx on it as a
:class:`worldgen.tools.servers.ServerProcess` (tests/test_edge_cache.py and bench/edge.py use
both)::

    python scripts/edge.py --replica 127.0.0.1:8001 --replica 127.0.0.1:8002
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from worldgen.tools.servers import ServerProcess, free_port, http_ready

CONFIG = Path(__file__).resolve().parents[1] / "docker" / "nginx.conf"
DEPLOYED_CACHE_PATH = "/var/cache/nginx/worldgen"
_REPLICA_LINE = re.compile(r"^(\s*)server worldgen-\d+:8000( [^;]*);\n", re.MULTILINE)


def render_config(replicas: Sequence[str], listen_port: int, root: Path) -> str:
    """docker/nginx.conf for ``replicas`` (``host:port``) on 127.0.0.1:``listen_port``.

    The cache, pid file, logs and temporary files go under ``root``. Raises ``ValueError`` if
    the deployment's configuration no longer has the lines this replaces.
    """
    text = CONFIG.read_text()
    servers = _REPLICA_LINE.findall(text)
    if not servers or "listen 80;" not in text or DEPLOYED_CACHE_PATH not in text:
        raise ValueError(f"{CONFIG} no longer has the upstream, listen or cache lines")
    indent, options = servers[0]
    upstream = "".join(f"{indent}server {replica}{options};\n" for replica in replicas)
    text = _REPLICA_LINE.sub("", text, count=len(servers) - 1)
    text = _REPLICA_LINE.sub(lambda _: upstream, text, count=1)
    text = text.replace("listen 80;", f"listen 127.0.0.1:{listen_port};")
    text = text.replace(DEPLOYED_CACHE_PATH, str(root / "cache"))
    temp_paths = "".join(
        f"    {kind}_temp_path {root / 'temp' / kind};\n"
        for kind in ("client_body", "proxy", "fastcgi", "uwsgi", "scgi")
    )
    text = text.replace("http {\n", "http {\n" + temp_paths, 1)
    user = "user root;\n" if os.geteuid() == 0 else ""  # workers need the private directory
    return f"{user}pid {root / 'nginx.pid'};\nerror_log {root / 'error.log'} warn;\n{text}"


def edge_process(replicas: Sequence[str], root: Path, *, nginx: str | None = None) -> ServerProcess:
    """nginx with the rendered configuration under ``root``, in the foreground, on a free
    port; ready when ``/healthz`` answers through it (so the replicas must be up); not
    started. ``nginx`` is the binary (default: found on the PATH or in /usr/sbin)."""
    binary = nginx or shutil.which("nginx") or shutil.which("nginx", path="/usr/sbin")
    if binary is None:
        raise FileNotFoundError("nginx is not installed (apt-get install nginx)")
    port = free_port()
    (root / "temp").mkdir(parents=True, exist_ok=True)
    config = root / "nginx.conf"
    config.write_text(render_config(replicas, port, root))
    return ServerProcess(
        name=f"nginx on port {port}",
        command=[binary, "-c", str(config), "-p", str(root), "-g", "daemon off;"],
        port=port,
        ready=http_ready(port, "/healthz"),
        log=root / "nginx.log",
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the edge in front of the given replicas until Ctrl-C."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replica", action="append", required=True, help="host:port")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="worldgen-edge-") as directory:
        edge = edge_process(args.replica, Path(directory))
        with edge:
            print(f"edge:     {edge.url} -> {', '.join(args.replica)}")
            assert edge.process is not None
            with contextlib.suppress(KeyboardInterrupt):
                edge.process.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
