"""Samples per second of our noise evaluators on dense grids, side by side with peer libraries.

Run ``python bench/noise.py``. The script sets ``NUMBA_NUM_THREADS=1`` before numba is imported,
so every library runs on one thread. Each evaluator is called once first (compilation and
table set-up excluded), then timed ``REPEATS`` times; the table shows the median.

Peers, each on the same coordinates:

- ``opensimplex`` (the 2014 algorithm): ``noise2array`` / ``noise3array`` / ``noise4array`` take
  1-D axis arrays and return the grid indexed [w][z][y][x].
- pyfastnoiselite's OpenSimplex2 and OpenSimplex2S (FastNoiseLite, C): ``gen_from_coords`` on a
  float32 (dimensions, n) array built before the clock starts, frequency 1.0 so coordinates are
  used as given, 3D rotation ``ImproveXZPlanes`` for our ``noise3_improve_xz`` and ``None`` for
  ``noise3_fallback``. FastNoiseLite has no 4D noise.

- The PyPI ``noise`` package (C, float32): ``pnoise2`` / ``pnoise3``, improved Perlin noise, the
  peer of our ``perlin.noise2`` / ``perlin.noise3`` with pyfastnoiselite's ``Perlin``. It has
  only a scalar API, so its row is one Python call per sample over a list of coordinate tuples
  built before the clock starts: that is what using it costs.

Ours sample the grids through broadcasting, e.g. ``noise3_improve_xz(seed, xs[None, None, :],
ys[:, None, None], zs[None, :, None])`` (the [y, z, x] layout of the terrain).

Targets (from the noise issue), single thread, 3D grids 33^3 and 64^3 with spacing 0.05:
OpenSimplex2F and OpenSimplex2S at least 3x pyfastnoiselite's samples/s for the same variant;
the 2014 noise at least 3x ``opensimplex.noise3array``; improved Perlin noise 2D and 3D at least
as fast as the faster of pyfastnoiselite's Perlin and ``noise`` (the Perlin issue). The machine
may be shared: run the script a few times and quote the quietest run (``python bench/noise.py
perlin`` times the Perlin rows alone).
"""

from __future__ import annotations

import os

# Before numba is imported anywhere (ours and opensimplex's kernels): one thread only.
os.environ["NUMBA_NUM_THREADS"] = "1"

import dataclasses
import functools
import importlib
import platform
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import opensimplex
from numpy.typing import NDArray
from pyfastnoiselite.pyfastnoiselite import (
    FastNoiseLite,
    NoiseType,
    RotationType3D,
)

from worldgen.noise import opensimplex as os2014
from worldgen.noise import opensimplex2f as os2f
from worldgen.noise import opensimplex2s as os2s
from worldgen.noise import perlin

# This file is bench/noise.py: with its folder first on the path (as when run as a script),
# `import noise` would import itself instead of the PyPI package (and mypy, which sees this file
# as module `noise`, types the package by name only through import_module).
sys.path.remove(os.path.dirname(os.path.abspath(__file__)))
pypi_noise: Any = importlib.import_module("noise")

# Timed calls per evaluator (the issue asks for the median of at least 7).
REPEATS = 9
# Grid spacing of the targets: about 20 samples per noise feature.
SPACING = 0.05
# Grid origin: away from 0, where lattice symmetries could make the work atypical.
ORIGIN = 12.34
SEED = 1234
# Shortest timed run, in seconds (see median_seconds).
MIN_RUN_SECONDS = 0.02
# Required speed-up over the named peer (OpenSimplex families; Perlin must reach 1x).
TARGET_RATIO = 3.0
PERLIN_TARGET_RATIO = 1.0
# Grid sizes: the terrain's chunk (33^3) and a larger block for 3D; 2D and 4D sized alike.
SIZES_3D = (33, 64)
SIZE_2D = 256
SIZE_4D = 16


def axis(n: int, shift: float = 0.0) -> NDArray[np.float64]:
    """``n`` grid coordinates, ``SPACING`` apart, from ``ORIGIN + shift``."""
    return ORIGIN + shift + SPACING * np.arange(n, dtype=np.float64)


def median_seconds(run: Callable[[], Any]) -> float:
    """Median wall time of one ``run()``, over ``REPEATS`` timed runs after an untimed call.

    A timed run repeats the call enough times to last about ``MIN_RUN_SECONDS`` (a 33^3 grid
    takes about a millisecond, too short to time alone on a busy machine) and counts as one.
    """
    start = time.perf_counter()
    run()
    calls = max(1, int(MIN_RUN_SECONDS / max(time.perf_counter() - start, 1e-9)))
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(calls):
            run()
        times.append((time.perf_counter() - start) / calls)
    return statistics.median(times)


def fastnoise(noise_type: Any, rotation: Any = None) -> FastNoiseLite:
    """A FastNoiseLite generator with frequency 1.0 (coordinates used as given)."""
    generator = FastNoiseLite(SEED)
    generator.noise_type = noise_type
    generator.frequency = 1.0
    if rotation is not None:
        generator.rotation_type_3d = rotation
    return generator


def flat_coordinates(*axes: NDArray[np.float64]) -> NDArray[np.float32]:
    """The (len(axes), n) float32 coordinates of the grid spanned by ``axes``, first fastest."""
    grids = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel(order="F") for g in grids]).astype(np.float32)


@dataclasses.dataclass(frozen=True)
class Case:
    """One timed evaluator on one grid, and the peer its speed is compared with."""

    name: str
    grid: str
    samples: int
    run: Callable[[], Any]
    peer: str | None = None
    other_peer: str | None = None  # a second peer to compare with (the target: the faster)


def cases_3d(n: int) -> list[Case]:
    xs, ys, zs = axis(n), axis(n, 0.7), axis(n, 1.9)
    grid = f"{n}^3"
    samples = n**3
    coords = flat_coordinates(xs, ys, zs)
    fnl2 = fastnoise(
        NoiseType.NoiseType_OpenSimplex2, RotationType3D.RotationType3D_ImproveXZPlanes
    )
    fnl2s = fastnoise(
        NoiseType.NoiseType_OpenSimplex2S, RotationType3D.RotationType3D_ImproveXZPlanes
    )
    fnl2s_none = fastnoise(NoiseType.NoiseType_OpenSimplex2S, RotationType3D.RotationType3D_None)
    opensimplex.seed(SEED)
    x3, y3, z3 = xs[None, None, :], ys[:, None, None], zs[None, :, None]
    fnl2_name = "FNL OpenSimplex2 3D ImproveXZ"
    fnl2s_name = "FNL OpenSimplex2S 3D ImproveXZ"
    fnl2s_none_name = "FNL OpenSimplex2S 3D None"
    peer_2014 = "opensimplex.noise3array"
    return [
        Case(fnl2_name, grid, samples, lambda: fnl2.gen_from_coords(coords)),
        Case(fnl2s_name, grid, samples, lambda: fnl2s.gen_from_coords(coords)),
        Case(fnl2s_none_name, grid, samples, lambda: fnl2s_none.gen_from_coords(coords)),
        Case(peer_2014, grid, samples, lambda: opensimplex.noise3array(xs, ys, zs)),
        Case(
            "2F noise3_improve_xz",
            grid,
            samples,
            lambda: os2f.noise3_improve_xz(SEED, x3, y3, z3),
            fnl2_name,
        ),
        Case(
            "2S noise3_improve_xz",
            grid,
            samples,
            lambda: os2s.noise3_improve_xz(SEED, x3, y3, z3),
            fnl2s_name,
        ),
        Case(
            "2S noise3_fallback",
            grid,
            samples,
            lambda: os2s.noise3_fallback(SEED, x3, y3, z3),
            fnl2s_none_name,
        ),
        Case("2014 noise3", grid, samples, lambda: os2014.noise3(SEED, x3, y3, z3), peer_2014),
    ]


def cases_perlin(n: int, dimensions: int) -> list[Case]:
    """Improved Perlin noise on an n^dimensions grid: ours, pyfastnoiselite's and ``noise``'s."""
    axes = [axis(n, shift) for shift in (0.0, 0.7, 1.9)[:dimensions]]
    grid = f"{n}^{dimensions}"
    coords = flat_coordinates(*axes)
    fnl = fastnoise(NoiseType.NoiseType_Perlin, RotationType3D.RotationType3D_None)
    points = [tuple(p) for p in coords.T.tolist()]  # float32 values, as pnoise takes them
    fnl_name = f"FNL Perlin {dimensions}D"
    pnoise_name = f"noise.pnoise{dimensions}"
    if dimensions == 2:
        xs, ys = axes
        pnoise2 = pypi_noise.pnoise2
        ours = Case(
            "perlin noise2",
            grid,
            n**2,
            lambda: perlin.noise2(SEED, xs[None, :], ys[:, None]),
            fnl_name,
        )
        theirs = Case(pnoise_name, grid, n**2, lambda: [pnoise2(x, y) for x, y in points])
    else:
        xs, ys, zs = axes
        pnoise3 = pypi_noise.pnoise3
        ours = Case(
            "perlin noise3",
            grid,
            n**3,
            lambda: perlin.noise3(SEED, xs[None, None, :], ys[:, None, None], zs[None, :, None]),
            fnl_name,
        )
        theirs = Case(pnoise_name, grid, n**3, lambda: [pnoise3(x, y, z) for x, y, z in points])
    return [
        Case(fnl_name, grid, n**dimensions, lambda: fnl.gen_from_coords(coords)),
        theirs,
        dataclasses.replace(ours, other_peer=pnoise_name),
    ]


def cases_2d(n: int) -> list[Case]:
    xs, ys = axis(n), axis(n, 0.7)
    grid = f"{n}^2"
    samples = n**2
    coords = flat_coordinates(xs, ys)
    fnl2 = fastnoise(NoiseType.NoiseType_OpenSimplex2)
    fnl2s = fastnoise(NoiseType.NoiseType_OpenSimplex2S)
    opensimplex.seed(SEED)
    x2, y2 = xs[None, :], ys[:, None]
    fnl2_name = "FNL OpenSimplex2 2D"
    fnl2s_name = "FNL OpenSimplex2S 2D"
    peer_2014 = "opensimplex.noise2array"
    return [
        Case(fnl2_name, grid, samples, lambda: fnl2.gen_from_coords(coords)),
        Case(fnl2s_name, grid, samples, lambda: fnl2s.gen_from_coords(coords)),
        Case(peer_2014, grid, samples, lambda: opensimplex.noise2array(xs, ys)),
        Case("2F noise2", grid, samples, lambda: os2f.noise2(SEED, x2, y2), fnl2_name),
        Case("2S noise2", grid, samples, lambda: os2s.noise2(SEED, x2, y2), fnl2s_name),
        Case("2014 noise2", grid, samples, lambda: os2014.noise2(SEED, x2, y2), peer_2014),
    ]


def cases_4d(n: int) -> list[Case]:
    xs, ys, zs, ws = axis(n), axis(n, 0.7), axis(n, 1.9), axis(n, 3.1)
    grid = f"{n}^4"
    samples = n**4
    opensimplex.seed(SEED)
    x4, y4, z4, w4 = (
        xs[None, None, None, :],
        ys[None, None, :, None],
        zs[None, :, None, None],
        ws[:, None, None, None],
    )
    peer_2014 = "opensimplex.noise4array"
    ours: list[tuple[str, Callable[..., Any]]] = [
        ("2F noise4_improve_xyz_improve_xz", os2f.noise4_improve_xyz_improve_xz),
        ("2F noise4_fallback", os2f.noise4_fallback),
        ("2S noise4_improve_xyz_improve_xz", os2s.noise4_improve_xyz_improve_xz),
        ("2S noise4_fallback", os2s.noise4_fallback),
        ("2014 noise4", os2014.noise4),
    ]
    cases = [Case(peer_2014, grid, samples, lambda: opensimplex.noise4array(xs, ys, zs, ws))]
    for name, evaluate in ours:
        cases.append(
            Case(
                name,
                grid,
                samples,
                functools.partial(evaluate, SEED, x4, y4, z4, w4),
                peer_2014,
            )
        )
    return cases


def cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo (or the platform's processor string)."""
    try:
        with open("/proc/cpuinfo") as file:
            for line in file:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main() -> None:
    print(
        f"CPU: {cpu_model()}; numba {numba.__version__}, numpy {np.__version__}, "
        f"Python {platform.python_version()}; numba threads {numba.get_num_threads()}"
    )
    print(f"median of {REPEATS} runs after one untimed call; grid spacing {SPACING}\n")
    perlin_cases = [c for n in SIZES_3D for c in cases_perlin(n, 3)] + cases_perlin(SIZE_2D, 2)
    cases = [c for n in SIZES_3D for c in cases_3d(n)] + cases_2d(SIZE_2D) + cases_4d(SIZE_4D)
    # `python bench/noise.py perlin` times only the Perlin rows.
    cases = perlin_cases if sys.argv[1:] == ["perlin"] else cases + perlin_cases
    rates: dict[str, float] = {}
    print("| name | grid | M samples/s | ratio vs peer |")
    print("|---|---|---:|---|")
    for case in cases:
        key = f"{case.name} {case.grid}"
        rates[key] = case.samples / median_seconds(case.run) / 1e6
        ratio = ""
        for peer in (case.peer, case.other_peer):
            if peer is not None:
                ratio += f"{rates[key] / rates[f'{peer} {case.grid}']:.2f}x {peer}; "
        print(f"| {case.name} | {case.grid} | {rates[key]:.1f} | {ratio.strip('; ')} |", flush=True)
    print()
    for case in cases:
        perlin_case = case.name.startswith("perlin")
        if case.peer is None or not (case.grid.endswith("^3") or perlin_case):
            continue
        target = PERLIN_TARGET_RATIO if perlin_case else TARGET_RATIO
        peers = [p for p in (case.peer, case.other_peer) if p is not None]
        fastest = max(peers, key=lambda p: rates[f"{p} {case.grid}"])
        speed_up = rates[f"{case.name} {case.grid}"] / rates[f"{fastest} {case.grid}"]
        verdict = "met" if speed_up >= target else "missed"
        print(
            f"target {case.name} {case.grid} >= {target:.0f}x {fastest}: {speed_up:.2f}x {verdict}"
        )


if __name__ == "__main__":
    main()
