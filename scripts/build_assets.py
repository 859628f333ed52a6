"""Copy the pages' browser libraries from ``web/node_modules`` into ``app/static/vendor``.

The service's pages (``/viewer``, ``/map``) load three.js and Leaflet from the service itself,
never from the network. The libraries come from npm, pinned by ``web/package-lock.json``;
this script copies the files the pages import (ES modules, as published: no bundler) into
``app/static/vendor``, which is committed and shipped as package data, so running the service
needs no Node.js. Run it after changing ``web/package.json``::

    cd web && npm ci && cd .. && python scripts/build_assets.py

``--check`` compares instead of copying and exits 1 when the committed files differ from the
installed packages. ``tests/test_viewer.py`` checks, without npm, that the vendored files are
the versions the lock file pins and exactly the files listed here.
"""

from __future__ import annotations

import argparse
import filecmp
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
}
"""Source under ``web/node_modules`` -> destination under ``app/static/vendor``."""


def differences() -> list[str]:
    """Destinations missing or unlike their source."""
    return [
        target
        for source, target in FILES.items()
        if not (VENDOR / target).exists()
        or not filecmp.cmp(MODULES / source, VENDOR / target, shallow=False)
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
        shutil.copyfile(MODULES / source, VENDOR / target)
    print(f"copied {len(FILES)} files into {VENDOR.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
