"""Behaviour every noise evaluator shares: seeds, coordinates, broadcasting, dtypes, bounds."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from fresh_process import in_fresh_process, sha256

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.noise import fractal, opensimplex, opensimplex2f, opensimplex2s, perlin, value

OS2_NAMES = [
    "noise2",
    "noise2_improve_x",
    "noise3_improve_xy",
    "noise3_improve_xz",
    "noise3_fallback",
    "noise4_improve_xyz_improve_xy",
    "noise4_improve_xyz_improve_xz",
    "noise4_improve_xyz",
    "noise4_improve_xy_improve_zw",
    "noise4_fallback",
]
EVALUATORS: list[tuple[str, Callable[..., Any], int, type]] = [
    (f"{module.__name__.rsplit('.', 1)[1]}.{name}", getattr(module, name), int(name[5]), np.float32)
    for module in (opensimplex2f, opensimplex2s)
    for name in OS2_NAMES
] + [(f"opensimplex.noise{d}", getattr(opensimplex, f"noise{d}"), d, np.float64) for d in (2, 3, 4)]
# The square-lattice families, which also take a keyword-only period.
EVALUATORS += [(f"perlin.noise{d}", getattr(perlin, f"noise{d}"), d, np.float32) for d in (2, 3, 4)]
EVALUATORS += [(f"value.noise{d}", getattr(value, f"noise{d}"), d, np.float32) for d in (2, 3)]
IDS = [e[0] for e in EVALUATORS]


@pytest.mark.parametrize(("name", "noise", "dims", "dtype"), EVALUATORS, ids=IDS)
def test_signature_names_seed_and_coordinates(
    name: str, noise: Callable[..., Any], dims: int, dtype: type
) -> None:
    parameters = inspect.signature(noise).parameters
    positional = [p.name for p in parameters.values() if p.kind is not p.KEYWORD_ONLY]
    assert positional == ["seed", *"xyzw"[:dims]]
    assert [p.name for p in parameters.values() if p.kind is p.KEYWORD_ONLY] in ([], ["period"])


@pytest.mark.parametrize(("name", "noise", "dims", "dtype"), EVALUATORS, ids=IDS)
def test_scalars_give_a_python_float(
    name: str, noise: Callable[..., Any], dims: int, dtype: type
) -> None:
    value = noise(7, *([0.3] * dims))
    assert type(value) is float
    assert noise(7, *([np.float64(0.3)] * dims)) == value
    assert noise(np.int64(7), *([0.3] * dims)) == value


@pytest.mark.parametrize(("name", "noise", "dims", "dtype"), EVALUATORS, ids=IDS)
def test_arrays_broadcast_to_a_grid(
    name: str, noise: Callable[..., Any], dims: int, dtype: type
) -> None:
    axes = [np.linspace(-3.0, 5.0, n) for n in (5, 4, 3, 2)[:dims]]
    shaped = [a.reshape([-1 if i == k else 1 for i in range(dims)]) for k, a in enumerate(axes)]
    grid = noise(3, *shaped)
    assert grid.shape == tuple(len(a) for a in axes)
    assert grid.dtype == dtype
    # Every element equals the scalar evaluation at that point, bit for bit.
    for index in np.ndindex(grid.shape):
        point = [axes[k][index[k]] for k in range(dims)]
        assert dtype(noise(3, *point)) == grid[index]


@pytest.mark.parametrize(("name", "noise", "dims", "dtype"), EVALUATORS, ids=IDS)
def test_mixed_scalar_and_array_and_integer_input(
    name: str, noise: Callable[..., Any], dims: int, dtype: type
) -> None:
    xs = np.arange(-4, 4)  # int64 coordinates are accepted
    values = noise(11, xs, *([0.5] * (dims - 1)))
    assert values.shape == (8,)
    assert values.dtype == dtype
    assert values[2] == dtype(noise(11, -2.0, *([0.5] * (dims - 1))))
    assert noise(11, [0.25, 1.5], *([0.5] * (dims - 1))).shape == (2,)


@pytest.mark.parametrize(("name", "noise", "dims", "dtype"), EVALUATORS, ids=IDS)
@pytest.mark.parametrize("seed", [1.0, True, None, "1", 2**63, -(2**63) - 1, np.float64(3.0)])
def test_bad_seeds_are_rejected_naming_the_range(
    name: str, noise: Callable[..., Any], dims: int, dtype: type, seed: object
) -> None:
    error = (
        InvalidArgumentValue
        if isinstance(seed, int) and not isinstance(seed, bool)
        else InvalidArgumentType
    )
    with pytest.raises(
        error, match=r"seed must be an int in \[-9223372036854775808, 9223372036854775807\]"
    ):
        noise(seed, *([0.5] * dims))


@pytest.mark.parametrize(("name", "noise", "dims", "dtype"), EVALUATORS, ids=IDS)
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -np.inf, np.array([0.0, np.nan])])
def test_non_finite_coordinates_are_rejected(
    name: str, noise: Callable[..., Any], dims: int, dtype: type, bad: object
) -> None:
    with pytest.raises(InvalidArgumentValue, match="finite"):
        noise(1, *([0.5] * (dims - 1)), bad)


@pytest.mark.parametrize(("name", "noise", "dims", "dtype"), EVALUATORS, ids=IDS)
@pytest.mark.parametrize("bad", ["1.0", True, None, 1 + 2j, np.array([True])])
def test_non_numeric_coordinates_are_rejected(
    name: str, noise: Callable[..., Any], dims: int, dtype: type, bad: object
) -> None:
    with pytest.raises(InvalidArgumentType, match="coordinate x"):
        noise(1, bad, *([0.5] * (dims - 1)))


@pytest.mark.parametrize(("name", "noise", "dims", "dtype"), EVALUATORS, ids=IDS)
def test_shapes_that_do_not_broadcast_are_rejected(
    name: str, noise: Callable[..., Any], dims: int, dtype: type
) -> None:
    with pytest.raises(InvalidArgumentValue, match="broadcast"):
        noise(1, np.zeros(3), np.zeros(4), *([0.5] * (dims - 2)))


@pytest.mark.parametrize(("name", "noise", "dims", "dtype"), EVALUATORS, ids=IDS)
def test_wrong_number_of_coordinates(
    name: str, noise: Callable[..., Any], dims: int, dtype: type
) -> None:
    with pytest.raises(TypeError):
        noise(1, *([0.5] * (dims + 1)))


def test_seeds_matter_and_extreme_seeds_work() -> None:
    xs = np.linspace(-10, 10, 101)
    values = {
        seed: np.asarray(opensimplex2s.noise3_improve_xz(seed, xs, 0.5, 1.5)).tobytes()
        for seed in (0, 1, -1, 2**63 - 1, -(2**63))
    }
    assert len(set(values.values())) == 5


# --- fractal --------------------------------------------------------------------------------

FRACTALS_2D: list[Callable[..., Any]] = [fractal.fbm2, fractal.ridged2, fractal.billow2]
FRACTALS_3D: list[Callable[..., Any]] = [fractal.fbm3, fractal.ridged3, fractal.billow3]


def _fractal_points(dims: int, count: int = 20_000) -> Any:
    return np.random.default_rng(1).uniform(-500, 500, size=(dims, count))


@pytest.mark.parametrize("function", FRACTALS_2D + FRACTALS_3D, ids=lambda f: f.__name__)
def test_fractals_are_bounded(function: Callable[..., Any]) -> None:
    dims = 2 if function in FRACTALS_2D else 3
    noise = opensimplex2s.noise2 if dims == 2 else opensimplex2s.noise3_improve_xz
    values = function(noise, 42, *_fractal_points(dims), octaves=5, lacunarity=2.0, gain=0.5)
    low = 0.0 if function.__name__.startswith("ridged") else -1.0
    assert values.min() >= low
    assert values.max() <= 1.0
    assert values.std() > 0.05


SHAPES: dict[str, Callable[[Any], Any]] = {
    "fbm": lambda n: n,
    "ridged": lambda n: 1.0 - np.abs(n),
    "billow": lambda n: 2.0 * np.abs(n) - 1.0,
}
"""What each fractal sums per octave, from the module's documentation: the noise itself, a
ridge ``1 - |n|`` (crests where the noise crosses zero) and a billow ``2 |n| - 1``."""


@pytest.mark.parametrize("function", FRACTALS_2D + FRACTALS_3D, ids=lambda f: f.__name__)
def test_fractals_are_the_documented_octave_sums_of_the_base_noise(
    function: Callable[..., Any],
) -> None:
    # Computed here from the evaluator alone: octave i at seed + i, frequency and amplitude by
    # repeated products (a lacunarity that is no power of two, a gain other than a half).
    dims = 2 if function in FRACTALS_2D else 3
    noise = opensimplex2s.noise2 if dims == 2 else opensimplex2s.noise3_improve_xz
    shape = SHAPES[function.__name__[:-1]]
    points = _fractal_points(dims, 2_000)
    octaves, lacunarity, gain, seed = 5, 1.9, 0.55, -7
    total = np.zeros(points.shape[1])
    norm, frequency, amplitude = 0.0, 1.0, 1.0
    for octave in range(octaves):
        base = np.asarray(noise(seed + octave, *(points * frequency)), dtype=np.float64)
        total += amplitude * shape(base)
        norm += amplitude
        frequency *= lacunarity
        amplitude *= gain
    values = function(noise, seed, *points, octaves=octaves, lacunarity=lacunarity, gain=gain)
    np.testing.assert_allclose(values, total / norm, rtol=0, atol=1e-12)


def test_fractals_are_the_same_in_a_fresh_process() -> None:
    names = [f.__name__ for f in FRACTALS_2D + FRACTALS_3D]
    child = in_fresh_process(
        "import sys\n"
        "import numpy as np\n"
        "from worldgen.noise import fractal, opensimplex2s\n"
        "for name in sys.argv[1:]:\n"
        "    dims = int(name[-1])\n"
        "    noise = opensimplex2s.noise2 if dims == 2 else opensimplex2s.noise3_improve_xz\n"
        "    points = np.random.default_rng(1).uniform(-500, 500, size=(dims, 20_000))\n"
        "    values = getattr(fractal, name)(noise, 42, *points, octaves=5)\n"
        "    print(sha256(values.tobytes()))\n",
        *names,
    )
    expected = []
    for function in FRACTALS_2D + FRACTALS_3D:
        dims = 2 if function in FRACTALS_2D else 3
        noise = opensimplex2s.noise2 if dims == 2 else opensimplex2s.noise3_improve_xz
        expected.append(sha256(function(noise, 42, *_fractal_points(dims), octaves=5).tobytes()))
    assert child.split() == expected


def test_fbm_is_the_documented_octave_sum() -> None:
    x, y, z = 3.7, -1.25, 9.5
    expected: Any = 0.0
    norm = 0.0
    for octave in range(4):
        frequency, amplitude = 2.0**octave, 0.5**octave
        expected += amplitude * opensimplex2s.noise3_improve_xz(
            100 + octave, x * frequency, y * frequency, z * frequency
        )
        norm += amplitude
    assert fractal.fbm3(opensimplex2s.noise3_improve_xz, 100, x, y, z, octaves=4) == pytest.approx(
        expected / norm, abs=1e-12
    )


def test_octave_seeds_wrap_at_64_bits() -> None:
    top = 2**63 - 1
    a = fractal.fbm2(opensimplex2f.noise2, top, 0.3, 0.7, octaves=2)
    expected = (
        opensimplex2f.noise2(top, 0.3, 0.7) + 0.5 * opensimplex2f.noise2(-(2**63), 0.6, 1.4)
    ) / 1.5
    assert a == pytest.approx(expected, abs=1e-12)


def test_warp_displaces_by_at_most_the_amplitude() -> None:
    xs = np.linspace(-50, 50, 1000)
    warped = fractal.warp3(
        opensimplex2s.noise3_improve_xz, 9, xs, 2.0, -3.0, amplitude=4.0, frequency=0.1
    )
    assert warped.shape == (3, 1000)
    assert np.abs(warped[0] - xs).max() <= 4.0
    assert np.abs(warped[0] - xs).max() > 1.0
    assert fractal.warp2(opensimplex2s.noise2, 9, 1.0, 2.0, amplitude=0.0) == (1.0, 2.0)


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"octaves": 0}, InvalidArgumentValue),
        ({"octaves": 17}, InvalidArgumentValue),
        ({"octaves": 2.0}, InvalidArgumentType),
        ({"lacunarity": float("nan")}, InvalidArgumentValue),
        ({"gain": "0.5"}, InvalidArgumentType),
    ],
)
def test_fractal_parameters_are_checked(kwargs: dict[str, Any], error: type) -> None:
    with pytest.raises(error):
        fractal.fbm2(opensimplex2s.noise2, 1, 0.5, 0.5, **kwargs)


def test_fractal_rejects_something_that_is_not_an_evaluator() -> None:
    with pytest.raises(InvalidArgumentType, match="evaluator"):
        fractal.fbm2(np.sin, 1, 0.5, 0.5)
