"""The report: the machine and its load, versions, the run's settings, and the table."""

from __future__ import annotations

import contextlib
import os
import platform
import subprocess
from importlib import metadata, util
from pathlib import Path

import worldgen
from bench.httpbench.measurements import Load
from bench.httpbench.runs import Bench
from bench.httpbench.wrk import WRK_THREADS

TARGETS = {"hits": 0.70, "304": 0.80, "cold": 0.85}
"""Issue 6: the least fraction of its reference row each of our rows must reach."""


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), or the platform's guess."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def version(package: str) -> str:
    """The installed version of ``package``, or "not installed"."""
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


def describe_machine(workers: int, threads: int, wrk: str | None, bench: Bench) -> None:
    """Print the machine, its load, versions and the run's settings."""
    loop = "uvloop" if util.find_spec("uvloop") else "asyncio"
    http = "httptools" if util.find_spec("httptools") else "h11"
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    print(f"load average (1, 5, 15 min): {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    packages = ("uvicorn", "starlette", "fastapi", "uvloop", "httptools", "numba", "numpy")
    print("versions: " + ", ".join(f"{p} {version(p)}" for p in packages))
    print(f"worldgen {worldgen.__version__}; uvicorn loop={loop}, http={http} (auto)")
    generator = "asyncio client (wrk not found)"
    if wrk is not None:
        banner = subprocess.run([wrk, "-v"], capture_output=True, text=True).stdout.split()
        generator = " ".join(banner[:2]) + f", {WRK_THREADS} thread"
    print(
        f"load generator: {generator}; {bench.connections} keep-alive connections, "
        f"{bench.warmup:g} s warm-up + {bench.duration:g} s, median of {bench.repeats}"
    )
    print(f"server: {workers} uvicorn worker(s), {threads} generation thread(s) each")


def print_table(ours: dict[str, Load], bare: dict[str, Load], facade: dict[str, Load]) -> None:
    """The markdown table: every row, with its reference and target where it has one."""
    print()
    print(
        "| scenario | req/s | p50 ms | p99 ms | server CPU us/req | load-gen CPU | bad "
        "| ratio | target | met |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")

    def row(name: str, load: Load, reference: Load | None = None, target: float = 0) -> None:
        ratio = verdict = goal = ""
        if reference is not None:
            value = load.requests_per_s / reference.requests_per_s
            ratio = f"{value:.2f}"
            goal = f">= {target:.2f}"
            verdict = "met" if value >= target else "MISSED"
        print(
            f"| {name} | {load.requests_per_s:,.0f} | {load.p50_ms:.2f} | {load.p99_ms:.2f} "
            f"| {load.server_cpu_us:,.0f} | {load.client_cpu:.2f} | {load.bad} "
            f"| {ratio} | {goal} | {verdict} |"
        )

    row("bare Starlette, 200 from a dict", bare["hits"])
    row("worldgen, cache hit (memory)", ours["hits"], bare["hits"], TARGETS["hits"])
    row("bare Starlette, 304", bare["304"])
    row("worldgen, 304 revalidation", ours["304"], bare["304"], TARGETS["304"])
    row("in-process facade, memory", facade["memory"])
    row("in-process facade, memory + disk", facade["disk"])
    row("worldgen, cold generation", ours["cold"], facade["memory"], TARGETS["cold"])
    cold_vs_same_tiers = ours["cold"].requests_per_s / facade["disk"].requests_per_s
    print()
    print(
        "ratio: requests/s over the bare row above it; cold: over the memory-only facade (the "
        f"target's reference). Cold over the facade with the server's tiers (memory + disk): "
        f"{cold_vs_same_tiers:.2f}."
    )
