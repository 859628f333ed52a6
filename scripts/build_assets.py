"""Copy the pages' browser libraries from ``web/node_modules`` into ``app/static/vendor``.

The service's pages load their libraries from the service itself, never from the network:
three.js (``/viewer``), Leaflet (``/map``), Swagger UI (``/docs``) and ReDoc (``/redoc``). The
libraries come from npm, pinned by ``web/package-lock.json``; this script copies the files the
pages load, as published (ES modules, and the browser bundles of Swagger UI and ReDoc: no
bundler of ours) but for the one URL ``OFFLINE`` replaces, with their licences into
``app/static/vendor``, which is committed and shipped as package data, so running the service
needs no Node.js. Run it after changing ``web/package.json``::

    cd web && npm ci && cd .. && python scripts/build_assets.py

``--check`` compares instead of copying and exits 1 when the committed files differ from the
installed packages. ``tests/test_viewer.py`` checks, without npm, that the vendored files are
the versions the lock file pins and exactly the files listed here.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODULES = ROOT / "web" / "node_modules"
VENDOR = ROOT / "app" / "static" / "vendor"

FILES = {
    # three.js: the core (the module build imports three.core.js beside it) and the addons
    # the viewer imports; GLTFLoader imports the two utils, MeshoptDecoder is loaded only for
    # GLBs that require EXT_meshopt_compression.
    "three/build/three.module.js": "three/three.module.js",
    "three/build/three.core.js": "three/three.core.js",
    "three/examples/jsm/loaders/GLTFLoader.js": "three/addons/loaders/GLTFLoader.js",
    "three/examples/jsm/utils/BufferGeometryUtils.js": "three/addons/utils/BufferGeometryUtils.js",
    "three/examples/jsm/utils/SkeletonUtils.js": "three/addons/utils/SkeletonUtils.js",
    "three/examples/jsm/libs/meshopt_decoder.module.js": (
        "three/addons/libs/meshopt_decoder.module.js"
    ),
    "three/LICENSE": "three/LICENSE",
    # Leaflet: the browser build, its stylesheet and the marker images the stylesheet names.
    "leaflet/dist/leaflet.js": "leaflet/leaflet.js",
    "leaflet/dist/leaflet.css": "leaflet/leaflet.css",
    "leaflet/dist/images/layers.png": "leaflet/images/layers.png",
    "leaflet/dist/images/layers-2x.png": "leaflet/images/layers-2x.png",
    "leaflet/dist/images/marker-icon.png": "leaflet/images/marker-icon.png",
    "leaflet/dist/images/marker-icon-2x.png": "leaflet/images/marker-icon-2x.png",
    "leaflet/dist/images/marker-shadow.png": "leaflet/images/marker-shadow.png",
    "leaflet/LICENSE": "leaflet/LICENSE",
    # Swagger UI: the browser bundle (its base layout: /docs needs no standalone preset) and
    # its stylesheet; the bundle names the licences of what it contains in its LICENSE.txt.
    "swagger-ui-dist/swagger-ui-bundle.js": "swagger-ui/swagger-ui-bundle.js",
    "swagger-ui-dist/swagger-ui-bundle.js.LICENSE.txt": (
        "swagger-ui/swagger-ui-bundle.js.LICENSE.txt"
    ),
    "swagger-ui-dist/swagger-ui.css": "swagger-ui/swagger-ui.css",
    "swagger-ui-dist/LICENSE": "swagger-ui/LICENSE",
    "swagger-ui-dist/NOTICE": "swagger-ui/NOTICE",
    # ReDoc: the standalone bundle (React and its other dependencies inside), likewise.
    "redoc/bundles/redoc.standalone.js": "redoc/redoc.standalone.js",
    "redoc/bundles/redoc.standalone.js.LICENSE.txt": "redoc/redoc.standalone.js.LICENSE.txt",
    "redoc/LICENSE": "redoc/LICENSE",
}
"""Source under ``web/node_modules`` -> destination under ``app/static/vendor``."""

OFFLINE = {
    # ReDoc's menu always shows Redocly's logo from their CDN (no option turns it off): an
    # empty inline image in its place, and /redoc asks nobody but the service for anything.
    "redoc/redoc.standalone.js": (
        b'src:"https://cdn.redoc.ly/redoc/logo-mini.svg"',
        b"src:\"data:image/svg+xml,<svg xmlns='http://www.w3.org/2000/svg'/>\"",
    ),
}
"""Destination -> (bytes of the published file, what the vendored file has in their place)."""


def vendored(source: str, target: str) -> bytes:
    """What ``app/static/vendor/<target>`` must hold: the published file, made offline."""
    content = (MODULES / source).read_bytes()
    if target in OFFLINE:
        published, offline = OFFLINE[target]
        if content.count(published) != 1:
            raise SystemExit(f"{source} no longer holds {published.decode()}: update OFFLINE")
        content = content.replace(published, offline)
    return content


def differences() -> list[str]:
    """Destinations missing or unlike what they must hold."""
    return [
        target
        for source, target in FILES.items()
        if not (VENDOR / target).exists()
        or (VENDOR / target).read_bytes() != vendored(source, target)
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare only; exit 1 on a difference")
    args = parser.parse_args(argv)
    missing = [source for source in FILES if not (MODULES / source).exists()]
    if missing:
        print(f"not installed (run `npm ci` in web/): {', '.join(missing)}", file=sys.stderr)
        return 2
    if args.check:
        stale = differences()
        for target in stale:
            print(f"out of date: app/static/vendor/{target}", file=sys.stderr)
        return 1 if stale else 0
    if VENDOR.exists():
        shutil.rmtree(VENDOR)
    for source, target in FILES.items():
        (VENDOR / target).parent.mkdir(parents=True, exist_ok=True)
        (VENDOR / target).write_bytes(vendored(source, target))
    print(f"copied {len(FILES)} files into {VENDOR.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
