"""The warm-up compiles every kernel a server runs: after ``worldgen.warmup()``, a fresh
process that computes everything a request can ask for (``tests/warm_workload.py``) compiles
nothing more.

A kernel it missed is compiled in every worker where a request first needs it: the tree
stamping kernel (the warm-up's chunk grows no tree) took 0.3 to 1.5 s of CPU in the first
chunk with trees of each worker, which the cost model then took for a chunk's cost, and the
chunk lane refused players' chunks as too costly.
"""

from __future__ import annotations

import json

from fresh_process import in_fresh_process

WORKLOAD = "import sys; sys.path.insert(0, 'tests'); import warm_workload; warm_workload.main()"


def test_nothing_is_compiled_after_the_warm_up() -> None:
    report = json.loads(in_fresh_process(WORKLOAD).splitlines()[-1])
    assert report["trees"] > 0  # the workload reaches the tree kernels
    assert report["compiled"] == {}
