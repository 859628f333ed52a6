"""Make the pictures and numbers of docs/noise.md: slices, power spectra, histograms, isotropy.

Run ``python scripts/noise_figures.py`` from the repository root (it needs the ``dev`` extra's
matplotlib). It writes PNGs into ``docs/noise/`` and prints the Markdown table of numbers that
docs/noise.md quotes. Everything is seeded: the same run gives the same figures.

Method. Each field is sampled on ``TILES`` images of ``SIZE`` x ``SIZE`` pixels (one seed and
one far-apart origin per image, ``SIZE**2 * TILES`` > 10^7 samples), ``PIXELS_PER_UNIT`` pixels
per world unit. The power spectrum is the mean over the images of ``|FFT(window * (v - mean))|^2``
with a 2D Hann window (without it the images' non-periodic edges would add a cross along the
axes: the very artefact measured). The dominant radius r* is the peak of the radially averaged
spectrum; the **isotropy score** is the coefficient of variation (std / mean) of the spectrum's
power in ``ANGLE_BINS`` bins of direction over [0, 180) degrees, within the annulus
``r* (1 +- ANNULUS)``. 0 would be perfectly isotropic; a finite sample never gets 0, so the
script measures the same estimator on a Gaussian random field with an isotropic spectrum (the
floor any isotropic noise would show with this many samples).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from worldgen.noise import opensimplex, opensimplex2f, opensimplex2s, perlin, tileable, value

OUT = Path(__file__).resolve().parent.parent / "docs" / "noise"
SIZE = 1024
TILES = 10  # 10 * 1024^2 = 1.05e7 samples per field
PIXELS_PER_UNIT = 1.0 + math.pi  # puts r* near 100 frequency bins, thousands of spectrum cells
# per angle bin (more pixels per unit would leave the score to sampling noise); irrational, so
# pixels fall at ever new offsets in the lattice cells (at 4 px/unit Perlin noise would take
# only 16 positions per cell and its histogram would be a comb)
ORIGIN_STEP = 1000.3  # world units between the images' origins (unrelated lattice phases)
PLANE_OFFSET = 0.37  # the 3D fields' slice plane, off the lattice planes
ANNULUS = 0.15  # half-width of the annulus around r*, relative
ANGLE_BINS = 36  # 5 degrees each
HISTOGRAM_BINS = 200
SLICE_PIXELS = 256  # the slices shown: finer sampling than the measurement, to see the shapes
SLICE_PIXELS_PER_UNIT = 16.0
SPECTRUM_BLOCK = 8  # spectra are shown as means of 8 x 8 cells (128 x 128), less speckled

Sampler = Callable[[int, NDArray[np.float64], NDArray[np.float64]], Any]


@dataclass(frozen=True)
class Field:
    """One noise field sampled on an image plane: ``sample(seed, xs[None, :], ys[:, None])``."""

    name: str
    sample: Sampler


FIELDS = [
    Field("OpenSimplex (2014) noise2", lambda s, x, y: opensimplex.noise2(s, x, y)),
    Field("OpenSimplex2F noise2", lambda s, x, y: opensimplex2f.noise2(s, x, y)),
    Field("OpenSimplex2S noise2", lambda s, x, y: opensimplex2s.noise2(s, x, y)),
    Field("improved Perlin noise2", lambda s, x, y: perlin.noise2(s, x, y)),
    Field("value noise2", lambda s, x, y: value.noise2(s, x, y)),
    # 3D fields on a horizontal plane: the terrain's view (Y up, so the XZ plane for OpenSimplex).
    Field(
        "OpenSimplex2S noise3_improve_xz, XZ plane",
        lambda s, x, y: opensimplex2s.noise3_improve_xz(s, x, PLANE_OFFSET, y),
    ),
    Field(
        "improved Perlin noise3, XY plane",
        lambda s, x, y: perlin.noise3(s, x, y, PLANE_OFFSET),
    ),
]


def images(field: Field) -> list[NDArray[np.float64]]:
    """The field's ``TILES`` images, [y, x] float64."""
    pixels = np.arange(SIZE) / PIXELS_PER_UNIT
    result = []
    for tile in range(TILES):
        origin = ORIGIN_STEP * tile
        xs = origin + pixels
        ys = origin + 0.5 * ORIGIN_STEP + pixels
        result.append(np.asarray(field.sample(tile, xs[None, :], ys[:, None]), dtype=np.float64))
    return result


def power_spectrum(tiles: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    """Mean Hann-windowed power spectrum, zero frequency at the centre, [ky, kx]."""
    window = np.outer(np.hanning(SIZE), np.hanning(SIZE))
    total = np.zeros((SIZE, SIZE))
    for tile in tiles:
        total += np.abs(np.fft.fft2(window * (tile - tile.mean()))) ** 2
    return np.fft.fftshift(total / len(tiles))


def polar(spectrum: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Radius (in frequency bins) and direction in [0, 180) degrees of every spectrum cell."""
    k = np.arange(SIZE) - SIZE // 2
    ky, kx = np.meshgrid(k, k, indexing="ij")
    return np.hypot(kx, ky), np.degrees(np.arctan2(ky, kx)) % 180.0


def isotropy(spectrum: NDArray[np.float64]) -> tuple[float, int, NDArray[np.float64]]:
    """(score, dominant radius in frequency bins, power per direction bin / its mean)."""
    radius, angle = polar(spectrum)
    rings = np.rint(radius).astype(np.int64)
    ring_power = np.bincount(rings.ravel(), spectrum.ravel())  # sum over each ring: r * P(r)
    ring_power[:2] = 0.0  # the window's own leakage around zero frequency
    peak = int(np.argmax(ring_power[: SIZE // 2]))
    ring = np.abs(radius - peak) <= ANNULUS * peak
    bins = np.minimum((angle[ring] / (180.0 / ANGLE_BINS)).astype(np.int64), ANGLE_BINS - 1)
    profile = np.bincount(bins, spectrum[ring], ANGLE_BINS) / np.bincount(bins, None, ANGLE_BINS)
    profile /= profile.mean()
    return float(profile.std()), peak, profile


def isotropic_reference(peak: float) -> list[NDArray[np.float64]]:
    """Gaussian random fields whose spectrum is a ring at ``peak`` bins: isotropic by design."""
    rng = np.random.default_rng(0)
    radius, _ = polar(np.zeros((SIZE, SIZE)))
    ring = np.fft.ifftshift(np.exp(-0.5 * ((radius - peak) / (0.3 * peak)) ** 2))
    return [
        np.real(np.fft.ifft2(np.fft.fft2(rng.standard_normal((SIZE, SIZE))) * ring))
        for _ in range(TILES)
    ]


def tiling_figure() -> None:
    """2 x 2 tilings of one period of tileable Perlin and OpenSimplex2S noise."""
    n = 256
    grid = np.arange(n, dtype=np.float64) * (8.0 / n)
    tiles = {
        "improved Perlin noise2, period=(8, 8)": perlin.noise2(
            3, grid[None, :], grid[:, None], period=(8, 8)
        ),
        "OpenSimplex2S on a torus, period=(8, 8)": tileable.opensimplex2s_noise2(
            3, grid[None, :], grid[:, None], period=(8.0, 8.0)
        ),
    }
    figure, axes = plt.subplots(1, 2, figsize=(10, 5.3))
    for ax, (name, tile) in zip(axes, tiles.items(), strict=True):
        ax.imshow(np.tile(tile, (2, 2)), cmap="gray", vmin=-1, vmax=1)
        ax.axhline(n - 0.5, color="red", linewidth=0.6)
        ax.axvline(n - 0.5, color="red", linewidth=0.6)
        ax.set_title(name, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    figure.suptitle("2 x 2 tilings (red: the seams)")
    figure.tight_layout()
    figure.savefig(OUT / "tiling.png", dpi=90)
    plt.close(figure)


def slice_image(field: Field) -> NDArray[np.float64]:
    """A ``SLICE_PIXELS`` square of the field at ``SLICE_PIXELS_PER_UNIT``, [y, x]."""
    pixels = np.arange(SLICE_PIXELS) / SLICE_PIXELS_PER_UNIT
    return np.asarray(field.sample(0, pixels[None, :], pixels[:, None]), dtype=np.float64)


def shown_spectrum(spectrum: NDArray[np.float64]) -> NDArray[np.float64]:
    """log10 of the spectrum's ``SPECTRUM_BLOCK``-square block means (what the figure shows)."""
    blocks = SIZE // SPECTRUM_BLOCK
    means = spectrum.reshape(blocks, SPECTRUM_BLOCK, blocks, SPECTRUM_BLOCK).mean(axis=(1, 3))
    shown: NDArray[np.float64] = np.log10(means + means.max() * 1e-6)
    return shown


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    rows = []
    profiles: dict[str, NDArray[np.float64]] = {}
    histograms: dict[str, NDArray[np.float64]] = {}
    edges = np.linspace(-1.0, 1.0, HISTOGRAM_BINS + 1)
    figure, axes = plt.subplots(2, len(FIELDS), figsize=(2.6 * len(FIELDS), 6.4))
    for column, field in enumerate(FIELDS):
        tiles = images(field)
        values = np.concatenate([t.ravel() for t in tiles])
        spectrum = power_spectrum(tiles)
        score, peak, profile = isotropy(spectrum)
        floor, _, _ = isotropy(power_spectrum(isotropic_reference(peak)))
        profiles[field.name] = profile
        histograms[field.name] = np.histogram(values, edges, density=True)[0]
        rows.append(
            f"| {field.name} | {values.min():+.4f} | {values.max():+.4f} | {values.std():.4f} "
            f"| {peak * PIXELS_PER_UNIT / SIZE:.3f} | **{score:.3f}** | {floor:.3f} |"
        )
        axes[0, column].imshow(slice_image(field), cmap="gray", vmin=-1, vmax=1)
        axes[0, column].set_title(field.name.replace(", ", "\n"), fontsize=8)
        axes[1, column].imshow(shown_spectrum(spectrum), cmap="magma")
        axes[1, column].set_title(f"power spectrum\nisotropy score {score:.3f}", fontsize=8)
        for ax in axes[:, column]:
            ax.set_xticks([])
            ax.set_yticks([])
        print(f"{field.name}: done", flush=True)
    figure.tight_layout()
    figure.savefig(OUT / "slices.png", dpi=80)
    plt.close(figure)

    figure, ax = plt.subplots(figsize=(8, 4.5))
    centres = (np.arange(ANGLE_BINS) + 0.5) * (180.0 / ANGLE_BINS)
    for name, profile in profiles.items():
        ax.plot(centres, profile, label=name, linewidth=1.2)
    ax.set_xlabel("direction of the wave vector (degrees; 0 and 90 are the lattice axes)")
    ax.set_ylabel("power at r* / mean")
    ax.set_xticks(range(0, 181, 45))
    ax.legend(fontsize=7)
    ax.set_title("Power by direction at the dominant frequency")
    figure.tight_layout()
    figure.savefig(OUT / "angular.png", dpi=90)
    plt.close(figure)

    figure, ax = plt.subplots(figsize=(8, 4.5))
    mids = (edges[:-1] + edges[1:]) / 2
    for name, density in histograms.items():
        ax.plot(mids, density, label=name, linewidth=1.2)
    ax.set_xlabel("value")
    ax.set_ylabel("density")
    ax.legend(fontsize=7)
    ax.set_title(f"Histograms over {SIZE * SIZE * TILES:.2e} samples per field")
    figure.tight_layout()
    figure.savefig(OUT / "histograms.png", dpi=90)
    plt.close(figure)

    tiling_figure()

    print()
    print("| field | min | max | std | r* (cycles/unit) | isotropy score | isotropic floor |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for row in rows:
        print(row)


if __name__ == "__main__":
    main()
