"""Usable cores: the affinity lowered to a cgroup CPU quota, read from files a test writes.

Each case lays out a cgroup file system in a temporary directory as the kernel shows it
(``cpu.max`` for v2; ``cpu.cfs_quota_us`` and ``cpu.cfs_period_us`` for v1) with the
``/proc/self/cgroup`` lines that point into it.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from app.settings import MAX_WORKERS, Settings
from worldgen.service.cores import cgroup_cpu_quota, usable_cores

AFFINITY = len(os.sched_getaffinity(0))
ROOT = Path(__file__).resolve().parents[1]


def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text + "\n")


@pytest.mark.parametrize(
    ("membership", "files", "quota"),
    [
        # cgroup v2, as under docker --cpus 1.5 with a cgroup namespace: the group is "/"
        ("0::/", {"cpu.max": "150000 100000"}, 1.5),
        ("0::/", {"cpu.max": "max 100000"}, None),
        # Kubernetes: a container's group under its pod's; the pod's limit is lower
        (
            "0::/kubepods/pod1/ctr",
            {
                "kubepods/pod1/cpu.max": "50000 100000",
                "kubepods/pod1/ctr/cpu.max": "max 100000",
            },
            0.5,
        ),
        ("0::/a/b", {"a/cpu.max": "400000 100000", "a/b/cpu.max": "200000 100000"}, 2.0),
        # cgroup v1: the cpu controller's own hierarchy (here mounted as "cpu,cpuacct")
        (
            "5:memory:/docker/abc\n4:cpu,cpuacct:/docker/abc",
            {
                "cpu,cpuacct/docker/abc/cpu.cfs_quota_us": "200000",
                "cpu,cpuacct/docker/abc/cpu.cfs_period_us": "100000",
            },
            2.0,
        ),
        (
            "4:cpu,cpuacct:/docker/abc",
            {
                "cpu,cpuacct/docker/abc/cpu.cfs_quota_us": "-1",
                "cpu,cpuacct/docker/abc/cpu.cfs_period_us": "100000",
            },
            None,
        ),
        # v1 in a container: /proc names the host's path, the mount shows the container's group
        (
            "3:cpu:/docker/0123abcd",
            {"cpu/cpu.cfs_quota_us": "25000", "cpu/cpu.cfs_period_us": "100000"},
            0.25,
        ),
        # hybrid: v2 without the cpu controller beside a v1 cpu hierarchy
        (
            "0::/\n1:cpu:/",
            {"cpu/cpu.cfs_quota_us": "300000", "cpu/cpu.cfs_period_us": "100000"},
            3.0,
        ),
        # unreadable or malformed files: no limit, never a failure
        ("0::/", {"cpu.max": "garbage"}, None),
        ("0::/", {"cpu.max": "0 100000"}, None),
        ("0::/", {}, None),
        ("not a cgroup line", {"cpu.max": "100000 100000"}, None),
    ],
)
def test_quota(tmp_path: Path, membership: str, files: dict[str, str], quota: float | None) -> None:
    root = tmp_path / "cgroup"
    root.mkdir()
    _write(root, files)
    proc = tmp_path / "proc-self-cgroup"
    proc.write_text(membership + "\n")
    assert cgroup_cpu_quota(root, proc) == quota
    expected = AFFINITY if quota is None else min(AFFINITY, max(1, int(quota)))
    assert usable_cores(root, proc) == expected


def test_no_membership_file_means_no_quota(tmp_path: Path) -> None:
    assert cgroup_cpu_quota(tmp_path, tmp_path / "missing") is None
    assert usable_cores(tmp_path, tmp_path / "missing") == AFFINITY


def test_a_small_quota_on_a_big_host_gets_few_cores(tmp_path: Path) -> None:
    _write(tmp_path, {"cpu.max": "100000 100000"})
    proc = tmp_path / "proc"
    proc.write_text("0::/\n")
    assert usable_cores(tmp_path, proc) == 1


_AFFINITY_SCRIPT = """
import json, os, sys
from worldgen.service.cores import usable_cores
os.sched_setaffinity(0, json.loads(sys.argv[1]))
print(json.dumps([sorted(os.sched_getaffinity(0)), usable_cores()]))
"""


def _quota_of_this_process() -> float | None:
    """The CPU quota of this process's groups and their ancestors, read here from the kernel's
    files (the mount of each hierarchy is that of ``/proc/self/mountinfo``), smallest first."""
    mounts = {}
    for line in Path("/proc/self/mountinfo").read_text().splitlines():
        fields = line.split()
        fstype = fields[fields.index("-") + 1]
        options = set(fields[-1].split(","))
        if fstype == "cgroup2":
            mounts[""] = Path(fields[4])
        elif fstype == "cgroup" and "cpu" in options:
            mounts["cpu"] = Path(fields[4])
    quotas = []
    for line in Path("/proc/self/cgroup").read_text().splitlines():
        _, controllers, group = line.split(":", 2)
        key = "" if controllers == "" else "cpu" if "cpu" in controllers.split(",") else None
        if key is None or key not in mounts:
            continue
        level = mounts[key] / group.lstrip("/")
        while True:
            if key == "" and (level / "cpu.max").exists():
                quota, period = (level / "cpu.max").read_text().split()
                if quota != "max":
                    quotas.append(int(quota) / int(period))
            elif key == "cpu" and (level / "cpu.cfs_quota_us").exists():
                quota = (level / "cpu.cfs_quota_us").read_text().strip()
                period = (level / "cpu.cfs_period_us").read_text().strip()
                if int(quota) > 0:
                    quotas.append(int(quota) / int(period))
            if level == mounts[key]:
                break
            level = level.parent
    return min(quotas) if quotas else None


def test_this_process_counts_its_real_affinity_and_quota() -> None:
    # Processes whose affinity the kernel really restricted (os.sched_setaffinity): one core,
    # two, every core of this one; the cgroup quota, if any, lowers each.
    cpus = sorted(os.sched_getaffinity(0))
    quota = _quota_of_this_process()
    for chosen in sorted({1, min(2, len(cpus)), len(cpus)}):
        allowed = cpus[:chosen]
        result = subprocess.run(
            [sys.executable, "-c", _AFFINITY_SCRIPT, json.dumps(allowed)],
            capture_output=True,
            text=True,
            check=True,
            timeout=60,
            cwd=ROOT,
        )
        seen, cores = json.loads(result.stdout)
        assert seen == allowed
        expected = chosen if quota is None else min(chosen, max(1, math.floor(quota)))
        assert cores == expected, (allowed, quota)


def test_a_host_with_more_cores_than_workers_allowed_still_starts(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # No 200-core host here: the count the settings read stands in for one.
    monkeypatch.setattr("app.settings.usable_cores", lambda: 200)
    monkeypatch.delenv("WORLDGEN_WORKERS", raising=False)
    assert Settings().workers == MAX_WORKERS
    monkeypatch.setattr("app.settings.usable_cores", lambda: 3)
    assert Settings().workers == 3
