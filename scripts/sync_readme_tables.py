"""Keep the generated parts of the documentation in step with their sources.

README.md shows headline tables between markers::

    <!-- results:NAME -->
    ...
    <!-- /results:NAME -->

where NAME is a file stem in benchmarks/results: the block holds that file's content minus its
first ``# `` heading line. docs/configuration.md holds the configuration reference between
``<!-- generated:config -->`` and ``<!-- /generated:config -->``, generated from conf/ and the
typed dataclasses (read with ``ast``: nothing is imported).

    .venv/bin/python scripts/sync_readme_tables.py          # rewrite the blocks
    .venv/bin/python scripts/sync_readme_tables.py --check  # exit 1 naming each stale block

A results file that does not exist leaves its block as it is (with a warning), and ``--check``
counts it as stale.
"""

from __future__ import annotations

import argparse
import ast
import inspect
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS_DIR = ROOT / "benchmarks" / "results"
README = ROOT / "README.md"
CONFIG_PAGE = ROOT / "docs" / "configuration.md"

_BLOCK = re.compile(
    r"<!-- results:(?P<name>[\w.-]+) -->\n(?P<body>.*?)<!-- /results:(?P=name) -->", re.DOTALL
)
_CONFIG_BLOCK = re.compile(
    r"(?P<open><!-- generated:config -->\n)(?P<body>.*?)(?P<close><!-- /generated:config -->)",
    re.DOTALL,
)


# --------------------------------------------------------------------------------------------
# README: results blocks
def results_block(name: str, results_dir: Path) -> str | None:
    """benchmarks/results/NAME.md minus its first ``# `` heading line; None if it is missing."""
    path = Path(results_dir) / f"{name}.md"
    if not path.is_file():
        return None
    lines = path.read_text().split("\n")
    for i, line in enumerate(lines):
        if line.startswith("# "):
            del lines[i]
            break
    return "\n".join(lines).strip("\n")


def _block(name: str, content: str) -> str:
    return f"<!-- results:{name} -->\n\n{content}\n\n<!-- /results:{name} -->"


def sync(text: str, results_dir: Path) -> str:
    """``text`` with every results block replaced by its file's current content.

    A block whose file is missing is left as it is, with a warning on stderr.
    """

    def replace(m: re.Match) -> str:
        content = results_block(m["name"], results_dir)
        if content is None:
            print(
                f"sync_readme_tables: warning: {Path(results_dir) / (m['name'] + '.md')} "
                "does not exist; block left as it is",
                file=sys.stderr,
            )
            return m.group(0)
        return _block(m["name"], content)

    return _BLOCK.sub(replace, text)


def stale(text: str, results_dir: Path) -> list[str]:
    """Names of the results blocks that differ from their file (or whose file is missing)."""
    out = []
    for m in _BLOCK.finditer(text):
        content = results_block(m["name"], results_dir)
        if content is None or m.group(0) != _block(m["name"], content):
            out.append(m["name"])
    return out


# --------------------------------------------------------------------------------------------
# docs/configuration.md: the configuration reference
MODULES = (
    "nlos_render/config/schema.py",
    "nlos_render/config/__init__.py",
    "nlos_render/corpus/config.py",
    "nlos_learn/config.py",
)
APPS = ("render", "generate", "train", "eval", "bound")  # nlos-<app> reads conf/<app>.yaml


@dataclass
class Field:
    name: str
    type: str
    default: str  # source text; "" for a nested dataclass, "MISSING" for none
    nested: str | None  # the dataclass it holds, if any
    comment: str


@dataclass
class Schema:
    name: str
    module: str
    doc: str
    bases: list[str]
    fields: list[Field] = field(default_factory=list)


def _comments(src: str) -> dict[int, tuple[str, bool]]:
    """line -> (comment text, whether the line holds nothing else)."""
    import io
    import tokenize

    out = {}
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.COMMENT:
            alone = not tok.line[: tok.start[1]].strip()
            out[tok.start[0]] = (tok.string.lstrip("#").strip(), alone)
    return out


def _clean_comment(text: str) -> str:
    """A comment less a leading ``noqa: CODE`` and the remark in parentheses that explains it."""
    m = re.match(r"noqa(: [A-Z0-9, ]+)?\s*", text)
    if not m:
        return text
    text = text[m.end() :]
    return "" if re.fullmatch(r"\(.*\)", text) else text


def _field_comment(node: ast.AnnAssign, comments: dict[int, tuple[str, bool]]) -> str:
    above, line = [], node.lineno - 1
    while line in comments and comments[line][1]:
        above.insert(0, comments[line][0])
        line -= 1
    trailing = [
        comments[n][0]
        for n in range(node.lineno, node.end_lineno + 1)
        if n in comments and not comments[n][1]
    ]
    parts = [_clean_comment(c) for c in above + trailing]
    return " ".join(p for p in parts if p)


def _default(node: ast.AnnAssign, src: str) -> tuple[str, str | None]:
    """(default as source text, the nested dataclass name if the default builds one)."""
    value = node.value
    if value is None:
        return "MISSING", None
    if isinstance(value, ast.Call) and getattr(value.func, "id", "") == "field":
        for kw in value.keywords:
            if kw.arg == "default_factory":
                f = kw.value
                if isinstance(f, ast.Lambda):
                    return ast.get_source_segment(src, f.body), None
                if isinstance(f, ast.Name) and f.id in ("list", "dict"):
                    return "[]" if f.id == "list" else "{}", None
                if isinstance(f, ast.Name):
                    return "", f.id
            if kw.arg == "default":
                return ast.get_source_segment(src, kw.value), None
    return ast.get_source_segment(src, value), None


def _is_dataclass(node: ast.ClassDef) -> bool:
    return any(getattr(d, "id", getattr(d, "attr", "")) == "dataclass" for d in node.decorator_list)


def read_schemas(root: Path) -> tuple[dict[str, Schema], dict[str, str], dict[str, list[str]]]:
    """The dataclasses of MODULES, the ConfigStore's named schemas (name -> class) and its
    group schemas (group -> classes), all read from the source."""
    schemas: dict[str, Schema] = {}
    named: dict[str, str] = {}
    groups: dict[str, list[str]] = {}
    for module in MODULES:
        src = (root / module).read_text()
        tree = ast.parse(src)
        comments = _comments(src)
        for node in tree.body:
            if isinstance(node, ast.ClassDef) and _is_dataclass(node):
                s = Schema(
                    node.name,
                    module,
                    inspect.cleandoc(ast.get_docstring(node, clean=False) or ""),
                    [b.id for b in node.bases if isinstance(b, ast.Name)],
                )
                for item in node.body:
                    if isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
                        default, nested = _default(item, src)
                        s.fields.append(
                            Field(
                                item.target.id,
                                ast.unparse(item.annotation),
                                default,
                                nested,
                                _field_comment(item, comments),
                            )
                        )
                schemas[s.name] = s
        for call in ast.walk(tree):
            if not (isinstance(call, ast.Call) and getattr(call.func, "attr", "") == "store"):
                continue
            kw = {k.arg: k.value for k in call.keywords}
            if "node" not in kw or not isinstance(kw["node"], ast.Name):
                continue
            cls = kw["node"].id
            if "group" in kw:
                groups.setdefault(kw["group"].value, []).append(cls)
            else:
                named[kw["name"].value] = cls
    for s in schemas.values():  # an annotation naming a dataclass is a nested node too
        for f in s.fields:
            if f.nested is None and f.type in schemas:
                f.nested = f.type
    return schemas, named, groups


def _md(text: str) -> str:
    """reST-ish source text as markdown: ``x`` and :role:`x` become `x`; outside code, escape
    ``<`` (not a tag) and ``|`` (not a table cell)."""
    text = re.sub(r":\w+:`([^`]+)`", r"``\1``", text)
    text = re.sub(r"``([^`]+)``", r"`\1`", text)
    parts = text.split("`")
    for i in range(0, len(parts), 2):
        parts[i] = parts[i].replace("<", "&lt;").replace("|", "\\|")
    return "`".join(parts)


def _paragraphs(doc: str) -> str:
    paras = [" ".join(p.split()) for p in re.split(r"\n\s*\n", doc) if p.strip()]
    return "\n\n".join(_md(p) for p in paras)


def _yaml_comment(path: Path) -> str:
    """The leading comment of a config file, less ``@package`` lines and the indented example
    commands (``#   nlos-bound ...``)."""
    words = []
    for line in path.read_text().split("\n"):
        if not line.startswith("#"):
            break
        body = line[1:]
        if body.startswith("   ") or body.strip().startswith("@package"):
            continue
        words.append(body.strip())
    return " ".join(w for w in words if w)


def _defaults(path: Path) -> list[str]:
    """The entries of a config file's ``defaults:`` list, as written."""
    out, inside = [], False
    for line in path.read_text().split("\n"):
        if line.startswith("defaults:"):
            inside = True
        elif inside and line.startswith("  - "):
            out.append(line[4:].split("#")[0].strip())
        elif inside and line.strip() and not line.startswith(" "):
            break
    return out


def _anchor(name: str) -> str:
    return f"[{name}](#{name.lower()})"


def _field_table(s: Schema, groups: dict[str, list[str]]) -> list[str]:
    rows = ["| key | type | default | description |", "|---|---|---|---|"]
    for f in s.fields:
        typ = _anchor(f.nested) if f.nested else _md(f.type.replace(" | ", " or "))
        if f.default == "MISSING":
            choices = groups.get(f.name)
            default = f"group `{f.name}`" if choices else "required"
        else:
            default = f"`{f.default}`" if f.default else ""
        comment = _md(f.comment)
        if f.default == "MISSING" and groups.get(f.name) and not f.nested:
            comment = "one of " + ", ".join(_anchor(c) for c in groups[f.name])
        rows.append(f"| `{f.name}` | {typ} | {default} | {comment} |")
    return rows


def config_reference(root: Path = ROOT) -> str:
    """The generated part of docs/configuration.md."""
    root = Path(root)
    schemas, named, groups = read_schemas(root)
    conf = root / "conf"
    out: list[str] = []
    out += ["## The five apps", ""]
    for app in APPS:
        path = conf / f"{app}.yaml"
        entries = _defaults(path)
        schema = named.get(entries[0]) if entries else None
        picks = ", ".join(f"`{e}`" for e in entries[1:] if e != "_self_")
        line = f"- **`nlos-{app}`**: `conf/{app}.yaml`"
        if schema:
            line += f", typed by {_anchor(schema)}"
        if picks:
            line += f"; defaults {picks}"
        out.append(line + f". {_md(_yaml_comment(path))}")
    out += [""]

    out += ["## Config groups", ""]
    out += [
        "Pick an option with `group=option` on the command line (`scene=attainable`); a file "
        "marked *global* is an `@package _global_` preset that may set keys of any node.",
        "",
    ]
    for group_dir in sorted(p for p in conf.rglob("*") if p.is_dir()):
        files = sorted(group_dir.glob("*.yaml"))
        if not files:
            continue
        group = group_dir.relative_to(conf).as_posix()
        typed = groups.get(group, [])
        typed_txt = f" (typed by {', '.join(_anchor(c) for c in typed)})" if typed else ""
        out += [f"### `{group}/`{typed_txt}", ""]
        for f in files:
            glob = " *global*" if "@package _global_" in f.read_text() else ""
            about = _md(_yaml_comment(f))
            out.append(f"- `{group}={f.stem}`{glob}" + (f": {about}" if about else ""))
        out.append("")

    out += ["## Typed dataclasses", ""]
    out += [
        "Each table lists a dataclass's fields as its source declares them, with the comments "
        "written beside them (units included). A nested node links to its own table.",
        "",
    ]
    order: list[str] = []

    def visit(name: str) -> None:
        if name not in schemas or name in order:
            return
        s = schemas[name]
        for b in s.bases:
            visit(b)
        order.append(name)
        for f in s.fields:
            if f.nested:
                visit(f.nested)
            if f.default == "MISSING" and f.name in groups and not f.nested:
                for c in groups[f.name]:
                    visit(c)

    for app in APPS:
        entries = _defaults(conf / f"{app}.yaml")
        if entries and entries[0] in named:
            visit(named[entries[0]])
    for classes in groups.values():
        for c in classes:
            visit(c)
    for name in schemas:
        visit(name)
    for name in order:
        s = schemas[name]
        out += [f"### {name}", "", f"`{s.module}`" + (f". {_paragraphs(s.doc)}" if s.doc else "")]
        known = [b for b in s.bases if b in schemas]
        if known:
            out += ["", "Extends " + ", ".join(_anchor(b) for b in known) + " by:"]
        out += [""] + _field_table(s, groups) + [""]
    return "\n".join(out).rstrip("\n") + "\n"


def sync_config(text: str, root: Path = ROOT) -> str:
    """``text`` (docs/configuration.md) with its generated block regenerated."""
    ref = config_reference(root)
    return _CONFIG_BLOCK.sub(lambda m: m["open"] + "\n" + ref + "\n" + m["close"], text)


# --------------------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="report stale blocks, write nothing")
    args = parser.parse_args(argv)
    readme = README.read_text()
    page = CONFIG_PAGE.read_text()
    if args.check:
        bad = stale(readme, RESULTS_DIR)
        if sync_config(page) != page:
            bad.append("config")
        for name in bad:
            print(name)
        return 1 if bad else 0
    new_readme, new_page = sync(readme, RESULTS_DIR), sync_config(page)
    if new_readme != readme:
        README.write_text(new_readme)
    if new_page != page:
        CONFIG_PAGE.write_text(new_page)
    return 0


if __name__ == "__main__":
    sys.exit(main())
