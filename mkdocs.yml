# The documentation site: `python -m mkdocs build --strict` (tests/test_docs.py runs it).
site_name: worldgen
site_description: Voxel world generation service and library
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false  # pages as .html files: the built site opens from disk too

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default
      toggle: { icon: material/weather-night, name: Dark mode }
    - scheme: slate
      toggle: { icon: material/weather-sunny, name: Light mode }

markdown_extensions:
  - tables
  - toc:
      permalink: true

# every link and anchor between pages must resolve; links out of docs/ are not written as links
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Using it:
      - The API: api.md
      - Data formats: formats.md
      - Far terrain: far-terrain.md
      - Worlds: worlds.md
      - The viewer and tiles: viewer-and-tiles.md
      - Exports: exports.md
  - Running it:
      - Configuration: configuration.md
      - Deployment and scaling: deployment.md
      - Operations: operations.md
      - Capacity: capacity.md
  - Measurements:
      - Performance: performance.md
      - Noise: noise.md
  - Development and testing: testing.md
