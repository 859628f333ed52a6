"""How many cores this process may use: its CPU affinity, and its cgroup's CPU quota.

A container's CPU limit (``docker --cpus 2``, a Kubernetes ``limits.cpu``) is usually a CFS
quota, not an affinity mask: the process sees every core of the host but may use only
``quota / period`` of them per period. Counting the host's cores would start dozens of
worker processes, each with its own memory tier, that the quota then throttles. The quota is
read from the cgroup file system:

- cgroup v2: ``<root>/<group>/cpu.max`` holds ``"<quota> <period>"`` (microseconds) or
  ``"max <period>"`` (no limit), the group named by the ``0::<group>`` line of
  ``/proc/self/cgroup``;
- cgroup v1: ``<root>/<controllers>/<group>/cpu.cfs_quota_us`` (``-1``: no limit) and
  ``cpu.cfs_period_us``, for the line whose controllers include ``cpu``
  (``4:cpu,cpuacct:<group>``).

A group's ancestors limit it too, so every level from the group up to the mount point counts
and the smallest quota wins. Inside a container the group named in ``/proc/self/cgroup`` may
be the host's path while the mount shows the container's own group at its top: levels that do
not exist are skipped. Files that are missing, unreadable or malformed mean no limit: the
count is a default, and a wrong guess must not keep the service from starting.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

CGROUP_ROOT = Path("/sys/fs/cgroup")
"""Where Linux mounts the cgroup file system (v2, or one directory per v1 controller)."""
PROC_SELF_CGROUP = Path("/proc/self/cgroup")
"""The calling process's groups, one ``<id>:<controllers>:<path>`` line per hierarchy."""
UNLIMITED_V2 = "max"
UNLIMITED_V1 = -1


def usable_cores(root: Path = CGROUP_ROOT, membership: Path = PROC_SELF_CGROUP) -> int:
    """Cores this process may run on: its affinity, lowered to a CPU quota rounded down.

    Rounding down (at least 1) keeps the processes and threads sized from this count inside
    the quota, where the scheduler would otherwise throttle all of them for part of each period.
    """
    try:
        cores = len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1
    quota = cgroup_cpu_quota(root, membership)
    if quota is not None:
        cores = min(cores, max(1, math.floor(quota)))
    return cores


def cgroup_cpu_quota(root: Path = CGROUP_ROOT, membership: Path = PROC_SELF_CGROUP) -> float | None:
    """CPUs the process's cgroup quota allows (``quota / period``, e.g. 1.5), the smallest over
    its groups and their ancestors; None when no quota is set or none can be read."""
    try:
        lines = membership.read_text().splitlines()
    except OSError:
        return None
    quotas = []
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) != 3:
            continue
        _, controllers, group = parts
        if controllers == "":  # cgroup v2's single hierarchy
            quotas += [_v2_quota(level) for level in _levels(root, group)]
        elif "cpu" in controllers.split(","):
            mount = root / controllers
            if not mount.is_dir():
                mount = root / "cpu"  # the usual symlink to "cpu,cpuacct"
            quotas += [_v1_quota(level) for level in _levels(mount, group)]
    found = [quota for quota in quotas if quota is not None]
    return min(found) if found else None


def _levels(mount: Path, group: str) -> list[Path]:
    """The group's directory and each ancestor up to the mount point, those that exist."""
    parts = [part for part in group.split("/") if part]
    candidates = [mount.joinpath(*parts[:depth]) for depth in range(len(parts), -1, -1)]
    return [candidate for candidate in candidates if candidate.is_dir()]


def _v2_quota(group: Path) -> float | None:
    try:
        quota, period = (group / "cpu.max").read_text().split()
        if quota == UNLIMITED_V2:
            return None
        return _ratio(int(quota), int(period))
    except (OSError, ValueError):
        return None


def _v1_quota(group: Path) -> float | None:
    try:
        quota = int((group / "cpu.cfs_quota_us").read_text())
        period = int((group / "cpu.cfs_period_us").read_text())
    except (OSError, ValueError):
        return None
    if quota == UNLIMITED_V1:
        return None
    return _ratio(quota, period)


def _ratio(quota: int, period: int) -> float | None:
    return quota / period if quota > 0 and period > 0 else None
