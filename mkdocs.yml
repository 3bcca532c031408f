# Documentation site: `make docs` builds it into site/ (strict: a warning fails the build);
# `.venv/bin/mkdocs serve` previews it. Tables of measured numbers are included from
# benchmarks/results/*.md with pymdownx.snippets (`--8<-- "benchmarks/results/<name>.md"`).
site_name: nlos
docs_dir: docs
nav:
  - Getting started: index.md
  - Where things live: layout.md
  - Physics and geometry: physics.md
  - Path tracing: path-tracing.md
  - Corpora: corpora.md
  - Reconstruction: reconstruction.md
  - Measured speed and accuracy: benchmarks.md
  - Configuration: configuration.md
theme:
  name: readthedocs
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
# Docs pages link benchmark figures as ../benchmarks/results/<file> (right on GitHub); this
# hook copies those files into the site and points the links at the copies.
hooks:
  - scripts/mkdocs_hooks.py
# Every broken link or anchor is a warning, so `mkdocs build --strict` fails on it.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
