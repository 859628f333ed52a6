"""The ``worldgen`` command: ``serve | chunk | pregen | map | export | texture | loadtest |
warmup``.

Run ``worldgen COMMAND --help`` for each command's options. Bad input (a library
``InvalidRequest``) prints one line on stderr and exits with status 2, like argparse's own
usage errors; an interrupted ``pregen`` exits with 130 (128 + SIGINT), as shells do.

The library's own commands are defined here; other packages add theirs through the
``worldgen.commands`` entry point group (a function that takes the sub-command parsers): that
is how the HTTP service in ``app`` adds ``serve`` without the library importing it. Importing
this module imports neither the HTTP service nor uvicorn.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from fractions import Fraction
from importlib.metadata import entry_points
from pathlib import Path
from typing import TYPE_CHECKING

from worldgen.errors import InvalidRequest
from worldgen.tools import export

if TYPE_CHECKING:
    from worldgen.terrain import World
    from worldgen.terrain.config import WorldConfig
    from worldgen.tools.pregen import PregenJob, PregenSummary

EXIT_USAGE = 2
"""Bad input: argparse's status for usage errors, used for library input errors too."""
EXIT_FAILED = 1
"""The command ran and found a problem (a load test with errors, a failed chunk)."""
EXIT_INTERRUPTED = 128 + signal.SIGINT
"""Stopped by Ctrl-C, as a shell reports it."""

Handler = Callable[[argparse.Namespace], int]

COMMAND_GROUP = "worldgen.commands"
"""Entry point group of commands added by other packages (``app.serve:add_command``)."""


# --- chunk --------------------------------------------------------------------------------


def _chunk(args: argparse.Namespace) -> int:
    from worldgen.formats.block_glb import chunk_block_mesh
    from worldgen.formats.chunk import (
        check_faces_option,
        check_textures_option,
        encode_chunk,
        get_format,
    )
    from worldgen.formats.exports import EXPORT_FORMATS, export_meshes
    from worldgen.terrain.lod import parse_faces

    world = _world(args)
    check_textures_option(args.mesh, args.textures)
    faces: tuple[str, ...] | None = None
    if args.faces is not None:
        faces = check_faces_option(args.format, args.lod, parse_faces(args.faces), args.mesh)
    chunk = world.chunk(args.cx, args.cy, args.cz, lod=args.lod)
    if args.format in EXPORT_FORMATS:
        mesh = chunk_block_mesh(chunk, faces or ()).mesh if args.mesh == "blocks" else chunk.mesh()
        data = export_meshes([(mesh, chunk.origin)], args.format)
    else:
        fmt = get_format(args.format)
        data = encode_chunk(
            world,
            chunk,
            fmt,
            quantize=args.quantize,
            compression=args.compression,
            faces=faces,
            mesh=args.mesh,
            textures=args.textures,
        ).data
    _write(data, args.output)
    return 0


def _world(args: argparse.Namespace) -> World:
    """The world of ``args.seed`` and ``--preset``, or of ``--config FILE``."""
    from worldgen.terrain import World

    config = _config(args)
    return World(args.seed, args.preset) if config is None else World.from_config(config, args.seed)


def _config(args: argparse.Namespace) -> WorldConfig | None:
    """The config of ``--config FILE`` (None without one)."""
    from worldgen.service.worlds import read_config

    return None if args.config is None else read_config(args.config)


def _write(data: bytes, output: Path | None) -> None:
    if output is None:
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
    else:
        output.write_bytes(data)


# --- pregen -------------------------------------------------------------------------------


def _pregen(args: argparse.Namespace) -> int:
    from worldgen.tools import pregen

    job = pregen.PregenJob(
        seed=args.seed,
        center=pregen.parse_pair(args.center, "--center"),
        radius=args.radius,
        y_range=pregen.parse_range(args.y_range, "--y-range") if args.y_range else None,
        fmt=args.format,
        preset=args.preset,
        lod=args.lod,
        config=_config(args),
    )
    summary: PregenSummary
    if args.dask:
        from worldgen.tools.dask_pregen import DaskPregenerator

        summary = DaskPregenerator(args.dask, args.store).run(job)
    else:
        summary = asyncio.run(_run_pregen(job, args))
    sys.stderr.write(summary.describe() + "\n")
    if summary.interrupted:
        return EXIT_INTERRUPTED
    return EXIT_FAILED if summary.failed else 0


async def _run_pregen(job: PregenJob, args: argparse.Namespace) -> PregenSummary:
    from worldgen.tools.pregen import Pregenerator, open_store, pregen_service

    if args.rate is not None and args.rate <= 0:
        raise InvalidRequest(f"--rate must be positive, got {args.rate}", parameter="rate")
    service = pregen_service(open_store(args.store), workers=args.workers)
    try:
        runner = Pregenerator(service, rate=args.rate)
        runner.stop_on_signals()
        return await runner.run(job)
    finally:
        await service.close()


# --- map ----------------------------------------------------------------------------------


def _map(args: argparse.Namespace) -> int:
    from worldgen.terrain import biomes, topdown

    render_map = biomes.render_map if args.biomes else topdown.render_map
    png = render_map(_world(args), args.x, args.z, args.size, args.scale)
    args.output.write_bytes(png)
    return 0


# --- texture ------------------------------------------------------------------------------


def _texture(args: argparse.Namespace) -> int:
    from worldgen.noise import texture

    spec = texture.check_texture(
        args.family, args.seed, args.size, args.frequency, args.octaves, args.period, args.frames
    )
    args.output.write_bytes(texture.texture_png(spec))
    return 0


def _frequency(text: str) -> float:
    """A float, or a fraction such as ``1/32`` (exact periods are easier to get that way)."""
    try:
        return float(Fraction(text))
    except (ValueError, ZeroDivisionError) as error:
        raise argparse.ArgumentTypeError(f"not a number or fraction: {text!r}") from error


# --- loadtest -----------------------------------------------------------------------------


def _loadtest(args: argparse.Namespace) -> int:
    from worldgen.tools import loadtest

    test = loadtest.LoadTest(
        url=args.url,
        players=args.players,
        duration_seconds=args.duration,
        radius=args.radius,
        seed=args.seed,
        preset=args.preset,
    )
    test.check()
    try:
        results = asyncio.run(loadtest.run(test))
    except loadtest.Unreachable as error:
        sys.stderr.write(f"worldgen loadtest: error: {error}\n")
        return EXIT_FAILED
    print(results.report())
    return EXIT_FAILED if results.errors or not results.requests else 0


# --- warmup -------------------------------------------------------------------------------


def _warmup(args: argparse.Namespace) -> int:
    import worldgen
    import worldgen.terrain.topdown  # registers the map kernels with the warm-up

    started = time.perf_counter()
    outcome = worldgen.warmup()
    print(f"warm-up took {time.perf_counter() - started:.1f} s: {outcome.describe()}")
    return 0


# --- the parser ---------------------------------------------------------------------------


def _chunk_formats() -> Sequence[str]:
    from worldgen.formats.chunk import FORMATS

    return tuple(FORMATS)


def _export_formats() -> Sequence[str]:
    from worldgen.formats.exports import EXPORT_FORMATS

    return EXPORT_FORMATS


class _FormatChoices:
    """The ``choices`` of a ``--format`` option: the names of format registries, each imported
    only when argparse first looks into it (the exports' registry imports trimesh, about two
    seconds that no other command should pay; an explicit ``metavar`` keeps argparse from
    listing the choices before they are needed)."""

    def __init__(self, *registries: Callable[[], Sequence[str]]) -> None:
        self._registries = registries

    def __contains__(self, name: object) -> bool:
        return any(name in registry() for registry in self._registries)

    def __iter__(self) -> Iterator[str]:
        for registry in self._registries:
            yield from registry()


def _add_preset(parser: argparse.ArgumentParser, *, config: bool = False) -> None:
    """``--preset``, and with ``config`` ``--config FILE`` in its place (one or the other)."""
    if not config:
        parser.add_argument("--preset", default="default", help="world preset (default: default)")
        return
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--preset", default="default", help="world preset (default: default)")
    group.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        help="a WorldConfig as JSON (as /v1/presets/NAME or /v1/worlds/ID show it) in place "
        "of --preset: the same keys and ETags as its world=ID URLs",
    )


def _add_lod(parser: argparse.ArgumentParser, counted: str) -> None:
    parser.add_argument(
        "--lod",
        type=int,
        default=0,
        help=f"level of detail 0..6: {counted} count chunks of 32 * 2^LOD blocks, samples "
        "2^LOD blocks apart (default: 0)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command."""
    parser = argparse.ArgumentParser(
        prog="worldgen", description="Voxel world generation: serve, export, pre-generate."
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    for command in entry_points(group=COMMAND_GROUP):
        command.load()(commands)

    chunk = commands.add_parser(
        "chunk",
        help="write one chunk to a file or stdout",
        description="Generate one chunk directly (no cache) and write it in a format.",
    )
    chunk.add_argument("seed", type=int)
    chunk.add_argument("cx", type=int)
    chunk.add_argument("cy", type=int)
    chunk.add_argument("cz", type=int)
    chunk.add_argument(
        "--format",
        required=True,
        choices=_FormatChoices(_chunk_formats, _export_formats),
        metavar="FORMAT",
        help="%(choices)s",
    )
    _add_preset(chunk, config=True)
    _add_lod(chunk, "CX, CY and CZ")
    chunk.add_argument("--quantize", action="store_true", help="KHR_mesh_quantization (glb)")
    chunk.add_argument(
        "--compression",
        choices=("none", "meshopt"),
        default="none",
        help="EXT_meshopt_compression over KHR_mesh_quantization (glb)",
    )
    chunk.add_argument(
        "--mesh",
        choices=("smooth", "blocks"),
        default="smooth",
        help="the marching-cubes surface, or the voxels as cubes: greedy quads with ambient "
        "occlusion (glb and the mesh exports)",
    )
    chunk.add_argument(
        "--textures",
        choices=("referenced", "embedded"),
        default="referenced",
        help="glb with --mesh blocks: texture images as URIs relative to the chunk's URL on the "
        "service (its bytes), or embedded: a GLB that needs no other file",
    )
    chunk.add_argument(
        "--faces",
        metavar="FACES",
        help="glb: the faces whose neighbour is of another level, comma-separated in the "
        "order -x,+x,-y,+y,-z,+z, or none: with --lod >= 1 the transition parts and morph "
        "targets a smooth GLB carries (default: all six), with --mesh blocks at any level the "
        "faces that get skirts (default: none)",
    )
    chunk.add_argument("-o", "--output", type=Path, help="output file (default: stdout)")
    chunk.set_defaults(handler=_chunk)

    pregen = commands.add_parser(
        "pregen",
        help="pre-generate the chunks around a point into a store",
        description="Pre-generate every chunk column within RADIUS chunks of the centre "
        "column, spiralling outward, into a store. Resumable (stored chunks are skipped); "
        "Ctrl-C stops cleanly with a summary (exit status 130).",
    )
    pregen.add_argument("seed", type=int)
    pregen.add_argument(
        "--center", required=True, metavar="X,Z", help="centre column, in chunk coordinates"
    )
    pregen.add_argument("--radius", type=int, required=True, help="radius in chunks")
    pregen.add_argument(
        "--y-range",
        metavar="A:B",
        help="chunk rows A..B inclusive, e.g. --y-range=-1:2 (default: the rows the "
        "preset's surface can reach)",
    )
    pregen.add_argument(
        "--format",
        default="glb",
        choices=_FormatChoices(_chunk_formats),
        metavar="FORMAT",
        help="%(choices)s (default: %(default)s)",
    )
    _add_preset(pregen, config=True)
    _add_lod(pregen, "--center, --radius and --y-range")
    pregen.add_argument("--workers", type=int, help="generation threads (default: one per core)")
    pregen.add_argument(
        "--store",
        metavar="disk:PATH|redis://...",
        help="where to store (default: the server's default disk cache)",
    )
    pregen.add_argument("--rate", type=float, metavar="CHUNKS_PER_S", help="generation limit")
    pregen.add_argument(
        "--dask",
        metavar="tcp://HOST:PORT|local:N",
        help="run on a Dask cluster: a scheduler's address, or N local worker processes "
        "(needs worldgen[dask]; the store must be shared, e.g. Redis)",
    )
    pregen.set_defaults(handler=_pregen)

    top = commands.add_parser(
        "map",
        help="draw a top-down map as PNG",
        description="Draw SIZE x SIZE pixels of the world seen from above, each SCALE blocks, "
        "centred on block (X, Z): shaded height, surface materials, water tinted by depth.",
    )
    top.add_argument("seed", type=int)
    top.add_argument("--x", type=int, required=True, help="centre x, in blocks")
    top.add_argument("--z", type=int, required=True, help="centre z, in blocks")
    top.add_argument("--size", type=int, required=True, help="pixels per side")
    top.add_argument("--scale", type=int, default=1, help="blocks per pixel (default: 1)")
    _add_preset(top, config=True)
    top.add_argument(
        "--biomes",
        action="store_true",
        help="colour each pixel by its column's biome instead (GET /v1/biomes lists the "
        "colours; black in a world without biomes)",
    )
    top.add_argument("-o", "--output", type=Path, required=True, help="PNG file to write")
    top.set_defaults(handler=_map)

    export.add_command(commands)

    tex = commands.add_parser(
        "texture",
        help="draw a noise texture (tileable, or a looping animation) as PNG",
        description="Draw SIZE x SIZE pixels of fBm noise, pixel (i, j) at world point "
        "(i, j) * FREQUENCY. --period makes it repeat every PERIOD pixels (an image whose size "
        "is a multiple tiles seamlessly); --frames writes an animated PNG that loops with no "
        "jump. The OpenSimplex2 families cannot do both at once.",
    )
    tex.add_argument(
        "--family", required=True, choices=("opensimplex2s", "opensimplex2f", "perlin", "value")
    )
    tex.add_argument("--seed", type=int, default=0, help="noise seed (default: 0)")
    tex.add_argument("--size", type=int, required=True, help="pixels per side")
    tex.add_argument(
        "--frequency",
        type=_frequency,
        default=1 / 32,
        help="world units per pixel, e.g. 0.03125 or 1/32 (default: 1/32)",
    )
    tex.add_argument("--octaves", type=int, default=1, help="fBm octaves (default: 1)")
    tex.add_argument("--period", type=int, help="repeat every PERIOD pixels on both axes")
    tex.add_argument("--frames", type=int, help="an animated PNG of FRAMES frames that loops")
    tex.add_argument("-o", "--output", type=Path, required=True, help="PNG file to write")
    tex.set_defaults(handler=_texture)

    load = commands.add_parser(
        "loadtest",
        help="simulate players against a server",
        description="Simulated players walk through the world and fetch the chunks around "
        "them as a game client does; prints throughput, latency percentiles, errors and "
        "cache hit ratios. Exits with 1 on any error.",
    )
    load.add_argument("url", help="the server, e.g. http://127.0.0.1:8000")
    load.add_argument("--players", type=int, required=True)
    load.add_argument("--duration", type=float, required=True, help="seconds")
    load.add_argument("--radius", type=int, default=2, help="view radius in chunks")
    load.add_argument("--seed", type=int, default=0, help="world seed")
    _add_preset(load)
    load.set_defaults(handler=_loadtest)

    warm = commands.add_parser(
        "warmup",
        help="compile and cache every kernel",
        description="Compile every numba kernel into numba's cache (NUMBA_CACHE_DIR).",
    )
    warm.set_defaults(handler=_warmup)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default: ``sys.argv[1:]``); return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    handler: Handler = args.handler
    try:
        return handler(args)
    except InvalidRequest as error:
        sys.stderr.write(f"worldgen {args.command}: error: {error}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write(f"worldgen {args.command}: interrupted\n")
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
