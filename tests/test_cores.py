"""Usable cores: the affinity lowered to a cgroup CPU quota, read from files a test writes.

Each case lays out a cgroup file system in a temporary directory as the kernel shows it
(``cpu.max`` for v2; ``cpu.cfs_quota_us`` and ``cpu.cfs_period_us`` for v1) with the
``/proc/self/cgroup`` lines that point into it.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from app.settings import MAX_WORKERS, Settings
from worldgen.service.cores import cgroup_cpu_quota, usable_cores

AFFINITY = len(os.sched_getaffinity(0))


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


def test_this_process(tmp_path: Path) -> None:
    assert 1 <= usable_cores() <= AFFINITY


def test_a_host_with_more_cores_than_workers_allowed_still_starts(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # No 200-core host here: the count the settings read stands in for one.
    monkeypatch.setattr("app.settings.usable_cores", lambda: 200)
    monkeypatch.delenv("WORLDGEN_WORKERS", raising=False)
    assert Settings().workers == MAX_WORKERS
    monkeypatch.setattr("app.settings.usable_cores", lambda: 3)
    assert Settings().workers == 3
