"""The tree's shape (issue 27): rooms by role, no import cycle of any length in the packages or
the benchmarks, nlos_render never importing nlos_learn, modules of a readable size and every
package's ``__init__`` saying in a short docstring what lives there."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("nlos_render", "nlos_learn")
MAX_LINES = 560  # "no module over ~500 lines"
ROOMS = {
    "nlos_render": {"scene", "transport", "mitsuba", "camera", "corpus", "config", "cli"},
    "nlos_learn": {"models", "decoders", "bayes", "cli"},
}


def _modules() -> dict[str, Path]:
    """Dotted name -> file of every module of the packages and of benchmarks/ (whose scripts
    import each other by their bare names, as benchmarks/ is their sys.path[0])."""
    mods = {}
    for pkg in PACKAGES:
        for p in (ROOT / pkg).rglob("*.py"):
            mods[".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")] = p
    for p in (ROOT / "benchmarks").glob("*.py"):
        mods[p.stem] = p
    return mods


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports anywhere in its file (lazy imports included);
    ``from pkg import mod`` counts as importing ``pkg.mod`` where that is a module."""
    mods = _modules()
    graph = {}
    for name, path in mods.items():
        deps = set()
        for n in ast.walk(ast.parse(path.read_text())):
            if isinstance(n, ast.Import):
                deps |= {a.name for a in n.names if a.name in mods}
            elif isinstance(n, ast.ImportFrom) and n.module in mods and n.level == 0:
                subs = {f"{n.module}.{a.name}" for a in n.names} & mods.keys()
                deps |= subs or {n.module}
                if len(subs) < len(n.names):  # names that are not modules: the package itself
                    deps.add(n.module)
        graph[name] = deps - {name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[str]:
    """The modules left on a cycle after Kahn's algorithm peels every module whose imports
    are all peeled."""
    deps = {m: set(ds) for m, ds in graph.items()}
    while True:
        leaves = {m for m, ds in deps.items() if not ds}
        if not leaves:
            return sorted(deps)
        deps = {m: ds - leaves for m, ds in deps.items() if m not in leaves}


def test_cycle_finder_finds_a_cycle():
    """The check can fail: a three-module ring and a self-free chain beside it."""
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}) == [
        "a",
        "b",
        "c",
        "d",
    ]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_imports_form_no_cycle():
    assert cycles(import_graph()) == []


def test_render_never_imports_learn():
    bad = {
        m: sorted(d for d in ds if d.startswith("nlos_learn"))
        for m, ds in import_graph().items()
        if m.startswith("nlos_render")
    }
    assert {m: ds for m, ds in bad.items() if ds} == {}


@pytest.mark.parametrize("pkg", PACKAGES)
def test_rooms_by_role(pkg):
    """Each package keeps its subpackages (its rooms), and each has an ``__init__``."""
    rooms = {p.parent.name for p in (ROOT / pkg).glob("*/__init__.py")}
    assert rooms == ROOMS[pkg]


def test_modules_are_short():
    long = {
        str(p.relative_to(ROOT)): n
        for name, p in _modules().items()
        if "." in name and (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert long == {}


def test_every_package_says_what_lives_there():
    for pkg in PACKAGES:
        for init in (ROOT / pkg).rglob("__init__.py"):
            doc = ast.get_docstring(ast.parse(init.read_text()))
            assert doc, f"{init.relative_to(ROOT)} has no docstring"
            assert len(doc.split("\n\n")[0].splitlines()) <= 3, init.relative_to(ROOT)
