"""The documentation: the mkdocs site builds strictly, relative links resolve, and the generated
parts (README's results blocks, docs/configuration.md's reference, the snippet line ranges)
match their sources."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _sync_module():
    spec = importlib.util.spec_from_file_location(
        "sync_readme_tables", ROOT / "scripts" / "sync_readme_tables.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def _mkdocs() -> list[str]:
    if importlib.util.find_spec("mkdocs") is not None:
        return [sys.executable, "-m", "mkdocs"]
    exe = Path(sys.executable).with_name("mkdocs")
    if exe.is_file():
        return [str(exe)]
    pytest.fail("mkdocs is not installed: .venv/bin/pip install -e '.[test]'")


def test_mkdocs_builds_strictly(tmp_path):
    # No -q: in mkdocs 1.6 --quiet also hides the warnings --strict counts.
    run = subprocess.run(
        [*_mkdocs(), "build", "--strict", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert (tmp_path / "site" / "index.html").is_file()
    assert (tmp_path / "site" / "benchmarks" / "results" / "bound_sweep.png").is_file()


_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _prose(text: str) -> str:
    """The text outside fenced code blocks and inline code."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.DOTALL | re.MULTILINE)
    return re.sub(r"`[^`\n]*`", "", text)


def test_relative_links_resolve():
    broken = []
    for page in PAGES:
        for target in _LINK.findall(_prose(page.read_text())):
            if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
                continue  # a URL or an anchor on the same page
            path = target.split("#")[0]
            if not (page.parent / path).exists():
                broken.append(f"{page.relative_to(ROOT)}: {target}")
    assert not broken, "links to files that do not exist:\n" + "\n".join(broken)


def test_readme_results_blocks_are_current():
    sync = _sync_module()
    text = (ROOT / "README.md").read_text()
    stale = sync.stale(text, RESULTS)
    missing = [name for name in stale if not (RESULTS / f"{name}.md").is_file()]
    assert not missing, (
        f"README.md shows results blocks {missing} whose benchmarks/results/<name>.md does not "
        "exist: run its benchmark, then `.venv/bin/python scripts/sync_readme_tables.py`"
    )
    assert not stale and sync.sync(text, RESULTS) == text, (
        f"README.md's results blocks {stale} differ from benchmarks/results/<name>.md: "
        "run `.venv/bin/python scripts/sync_readme_tables.py`"
    )


def test_configuration_reference_is_current():
    sync = _sync_module()
    text = (ROOT / "docs" / "configuration.md").read_text()
    assert sync.sync_config(text, ROOT) == text, (
        "docs/configuration.md's generated reference differs from conf/ and the dataclasses: "
        "run `.venv/bin/python scripts/sync_readme_tables.py`"
    )


_SNIPPET = re.compile(r'^--8<-- "(?P<path>[^":]+)(?::(?P<start>\d+)(?::(?P<end>\d+))?)?"$', re.M)


def test_snippet_line_ranges_hold_whole_tables():
    """A snippet ``file.md:a:b`` includes exactly one table; ``file.md:a`` starts one, or a
    ``## `` section (the rest of a results file after its title)."""
    bad = []
    for page in PAGES:
        for m in _SNIPPET.finditer(page.read_text()):
            if m["start"] is None:
                continue
            lines = (ROOT / m["path"]).read_text().split("\n")
            a = int(m["start"])
            b = int(m["end"]) if m["end"] else None
            chosen = lines[a - 1 : b]
            if b is None and chosen and chosen[0].startswith("## "):
                continue  # the file's sections after its title
            ok = (
                len(chosen) >= 2
                and chosen[0].startswith("|")
                and re.fullmatch(r"\|(\s*:?-+:?\s*\|)+", chosen[1]) is not None
                and (a == 1 or not lines[a - 2].startswith("|"))
            )
            if b is not None:
                ok = ok and all(ln.startswith("|") for ln in chosen)
                ok = ok and (b >= len(lines) or not lines[b].startswith("|"))
            if not ok:
                bad.append(f"{page.relative_to(ROOT)}: {m.group(0)}")
    assert not bad, (
        "snippet line ranges no longer hold a whole table (the results file changed shape): "
        "fix the line numbers in\n" + "\n".join(bad)
    )
