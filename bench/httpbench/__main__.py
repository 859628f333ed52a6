"""``python -m bench.httpbench``: run every scenario and print the table."""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import sys
import tempfile
from pathlib import Path

from bench import httpbench
from bench.httpbench.facade import facade_row
from bench.httpbench.report import describe_machine, print_table
from bench.httpbench.runs import Bench, bare_rows, server_rows
from bench.httpbench.servers import REPO

CONNECTIONS = 32
"""Keep-alive connections of the load generator: enough to keep two cores busy."""
DURATION_S = 5
"""Seconds of each measured run."""
WARMUP_S = 1
"""Seconds of the warm-up run before each measured run (connections, caches, the JIT'd paths)."""
REPEATS = 3
"""Measured runs per figure; the table shows their median."""


def main() -> None:
    parser = argparse.ArgumentParser(
        prog="python -m bench.httpbench", description=(httpbench.__doc__ or "").split("\n", 1)[0]
    )
    parser.add_argument("--workers", type=int, default=1, help="uvicorn worker processes")
    parser.add_argument(
        "--threads", type=int, default=os.cpu_count() or 1, help="generation threads per worker"
    )
    parser.add_argument("--connections", type=int, default=CONNECTIONS)
    parser.add_argument("--duration", type=int, default=DURATION_S, help="seconds per run")
    parser.add_argument("--repeats", type=int, default=REPEATS)
    parser.add_argument("--load-generator", choices=("auto", "wrk", "python"), default="auto")
    parser.add_argument(
        "--app-dir",
        type=Path,
        default=REPO,
        help="directory holding the app package to serve (A/B a change; default: this repo)",
    )
    args = parser.parse_args()
    wrk = shutil.which("wrk") if args.load_generator != "python" else None
    if args.load_generator == "wrk" and wrk is None:
        parser.error("wrk is not on PATH")
    bench = Bench(wrk, args.connections, args.duration, WARMUP_S, args.repeats)
    # A SIGTERM unwinds like Ctrl-C, so every ``finally`` stops its server.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))
    describe_machine(args.workers, args.threads, wrk, bench)
    with tempfile.TemporaryDirectory(prefix="worldgen-httpbench-") as scratch:
        workdir = Path(scratch)
        ours, bodies = server_rows(bench, args.workers, args.threads, workdir, args.app_dir)
        bare = bare_rows(bench, args.workers, bodies, workdir)
        facade = {
            "memory": facade_row(bench, args.workers, args.threads, None),
            "disk": facade_row(bench, args.workers, args.threads, workdir / "facade-disk"),
        }
    print(f"load average after: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print_table(ours, bare, facade)


if __name__ == "__main__":
    main()
