"""mkdocs hooks (mkdocs.yml): serve the benchmark figures that docs pages link.

Pages link them as ``../benchmarks/results/<file>``, which is right in the repository (and on
GitHub) but outside ``docs_dir``, so mkdocs would neither find nor copy them. ``on_files`` adds
every non-markdown file of ``benchmarks/results`` to the site as ``benchmarks/results/<file>``
and ``on_page_markdown`` points the links at those copies.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File

RESULTS = "benchmarks/results"
_LINK = re.compile(r"(\]\()([^)\s]+)")


def _root(config) -> Path:
    return Path(config.config_file_path).resolve().parent


def on_files(files, config):
    for path in sorted((_root(config) / RESULTS).iterdir()):
        if path.is_file() and path.suffix != ".md":
            files.append(File.generated(config, f"{RESULTS}/{path.name}", abs_src_path=str(path)))
    return files


def on_page_markdown(markdown, page, config, files):
    docs = Path(config.docs_dir).resolve().relative_to(_root(config)).as_posix()
    page_dir = posixpath.dirname(page.file.src_uri)

    def rewrite(m: re.Match) -> str:
        target = m.group(2)
        in_repo = posixpath.normpath(posixpath.join(docs, page_dir, target))
        if not in_repo.startswith(RESULTS + "/"):
            return m.group(0)
        return m.group(1) + posixpath.relpath(in_repo, page_dir or ".")

    return _LINK.sub(rewrite, markdown)
