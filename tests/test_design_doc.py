"""docs/design.md kept true to the code (docs/design.md, "Layers").

The layer table names every package and top-level module of src/passivearm, each once and
nothing else; its rows run bottom up in the order of the import-linter ``layers`` contract of
pyproject.toml; its "imports" column is what each one really imports (read from the source
with ast, imports under ``if TYPE_CHECKING:`` left out, as import-linter leaves them out);
every ``file.py:function`` and ``package.module.name`` it cites is a real definition
(parsed with ast, imports followed), and every file it names exists. Each check is a
function of the document's text, so the tests below also run it on small synthetic
documents with a wrong name, a missing package, a swapped order and a wrong import, and
see it fail.
"""

from __future__ import annotations

import ast
import re
import tomllib
from functools import cache
from pathlib import Path
from typing import NamedTuple

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "src" / "passivearm"
DOC = ROOT / "docs" / "design.md"

#: an inline code span that cites a definition: ``path/file.py:Name[.attr]`` or a dotted
#: ``[passivearm.]package.module.Name[.attr]``, maybe followed by a call's ``(...)``
FILE_REF = re.compile(r"^(?P<file>[\w/]+\.py):(?P<qual>[A-Za-z_][\w.]*)(\(.*\))?$")
DOTTED_REF = re.compile(r"^(?P<dotted>[A-Za-z_]\w*(\.[A-Za-z_]\w*)+)(\(.*\))?$")
#: ``Class.member`` without its module: some class of that name in src/passivearm (or one
#: of its bases there) defines the member
MEMBER_REF = re.compile(r"^(?P<cls>[A-Z]\w*)\.(?P<member>[A-Za-z_]\w*)(\(.*\))?$")
#: an inline code span that names a file: ``dir/name.ext`` (resolved under src/passivearm,
#: then the repository root)
PATH_REF = re.compile(r"^[\w.-]+(/[\w.-]+)+\.(py|c|h|md|toml)$")
#: a file name, never a dotted reference (``control.py``)
FILE_NAME = re.compile(r"\.(py|c|h|md|toml|urdf|xml|json|csv|npz|css|js|html)$")
SPAN = re.compile(r"`([^`\n]+)`")
#: sections other files cite by title (src's "Saving", tests/test_docs_blocks.py's "Code
#: blocks in the docs"), and the ones this document keeps for its readers
REQUIRED_SECTIONS = ("Layers", "One control period, from simulate to the RK4 step",
                     "Where each formula lives", "Kernel inputs", "Saving",
                     "Code blocks in the docs", "Principles")


@cache
def top_level_names(pkg: Path = PKG) -> frozenset[str]:
    """Every package (a folder with __init__.py) and module directly in src/passivearm,
    the package root as ``__init__``."""
    names = {p.stem for p in pkg.glob("*.py")}
    names |= {p.name for p in pkg.iterdir() if (p / "__init__.py").is_file()}
    return frozenset(names)


class Row(NamedTuple):
    names: tuple[str, ...]
    holds: str
    imports: frozenset[str]


def _names(cell: str) -> list[str]:
    return [s.rstrip("/") for s in SPAN.findall(cell)]


def layer_table(text: str) -> list[Row]:
    """The rows of the first table under the heading "## Layers" (bottom up): the names of
    the first column (``kernels/`` -> kernels), the second column's text, the names of the
    third ("imports")."""
    m = re.search(r"^## Layers\b.*?$(.*?)(?=^## )", text, re.MULTILINE | re.DOTALL)
    if m is None:
        return []
    rows, started = [], False
    for line in m.group(1).splitlines():
        if not line.startswith("|"):
            if started:
                break
            continue
        started = True
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 3 or set(cells[0]) <= set("-: ") or cells[0] == "layer":
            continue
        rows.append(Row(tuple(_names(cells[0])), cells[1],
                        frozenset(n for n in _names(cells[2]) if n != "nothing")))
    return rows


def contract_layers(pyproject: str) -> list[set[str]]:
    """The ``layers`` contract's layers, top down, as sets of top-level names."""
    cfg = tomllib.loads(pyproject)
    for c in cfg["tool"]["importlinter"]["contracts"]:
        if c["type"] == "layers":
            return [{m.strip().removeprefix("passivearm.") for m in layer.split("|")}
                    for layer in c["layers"]]
    raise AssertionError("pyproject.toml has no layers contract")


def _type_checking(node: ast.AST) -> bool:
    t = getattr(node, "test", None)
    return isinstance(node, ast.If) and (
        (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING")
        or (isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"))


def _imported_modules(tree: ast.AST, module: str) -> set[str]:
    """The passivearm modules a module's source imports, anywhere in it (function bodies
    too), except under ``if TYPE_CHECKING:``; relative imports resolved from ``module``."""
    out: set[str] = set()

    def visit(node):
        if _type_checking(node):
            return
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = module.split(".")[:len(module.split(".")) - node.level]
                base = ".".join(parts + ([base] if base else []))
            out.update([base] + [f"{base}.{a.name}" for a in node.names])
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return {m for m in out if m == "passivearm" or m.startswith("passivearm.")}


@cache
def real_imports(name: str, pkg: Path = PKG) -> frozenset[str]:
    """The other top-level names of passivearm that ``name`` (a package: all its modules)
    imports at run time."""
    if name == "__init__":
        files = [pkg / "__init__.py"]
    elif (pkg / name).is_dir():
        files = sorted((pkg / name).rglob("*.py"))
    else:
        files = [pkg / f"{name}.py"]
    out: set[str] = set()
    for f in files:
        rel = f.relative_to(pkg.parent).with_suffix("")
        module = ".".join(p for p in rel.parts if p != "__init__")
        if f.name == "__init__.py":
            module += ".__init__"  # a package's relative imports start at the package
        for m in _imported_modules(ast.parse(f.read_text(encoding="utf-8")), module):
            parts = m.split(".")
            if len(parts) > 1:
                top = parts[1]
                if top != name and top in top_level_names(pkg):
                    out.add(top)
    return frozenset(out)


def table_problems(text: str, pkg: Path = PKG) -> list[str]:
    """Names missing from the layer table, names in it that are not in src/passivearm,
    names given twice, files of a row's second column that its package does not hold."""
    rows = layer_table(text)
    if not rows:
        return ["no layer table under '## Layers'"]
    listed = [n for r in rows for n in r.names]
    have = top_level_names(pkg)
    bad = [f"{n}: not a package or module of src/passivearm" for n in listed if n not in have]
    bad += [f"{n}: missing from the layer table" for n in sorted(have - set(listed))]
    bad += [f"{n}: in the layer table twice" for n in sorted(set(listed))
            if listed.count(n) > 1]
    for r in rows:
        for f in SPAN.findall(r.holds):
            if not re.fullmatch(r"[\w/.-]+\.(py|c|h)|[\w/-]+/", f):
                continue
            if not any((pkg / n / f).exists() or (pkg / f).exists() for n in r.names):
                bad.append(f"{'/'.join(r.names)}: names {f!r}, which is not in it")
    return bad


def order_problems(text: str, pyproject: str) -> list[str]:
    """Rows (bottom up) whose contract layer is above a later row's, and contract layers
    split over rows that are not adjacent."""
    layers = contract_layers(pyproject)
    index = {n: i for i, layer in enumerate(layers) for n in layer}
    seq = [(n, index[n]) for r in layer_table(text) for n in r.names if n in index]
    bad = [f"{a} (contract layer {len(layers) - i}) is listed below {b} (layer "
           f"{len(layers) - j}), which the contract puts under it"
           for (a, i), (b, j) in zip(seq, seq[1:], strict=False) if j > i]
    missing = sorted(set(index) - {n for n, _ in seq})
    bad += [f"{n}: in the layers contract, not in the table" for n in missing]
    return bad


def import_problems(text: str, pkg: Path = PKG) -> list[str]:
    """Rows whose "imports" column is not what the row's names really import (for a row of
    several names, their union)."""
    bad = []
    for r in layer_table(text):
        real: set[str] = set()
        for n in r.names:
            if n in top_level_names(pkg):
                real |= real_imports(n, pkg)
        real -= set(r.names)
        if real != set(r.imports):
            extra, missing = sorted(real - r.imports), sorted(r.imports - real)
            bad.append(f"{'/'.join(r.names)}: imports column {sorted(r.imports)}; the code "
                       f"imports {sorted(real)}"
                       + (f" (not listed: {extra})" if extra else "")
                       + (f" (listed, not imported: {missing})" if missing else ""))
    return bad


@cache
def _parse(path: Path) -> ast.Module | None:
    return ast.parse(path.read_text(encoding="utf-8")) if path.is_file() else None


def _module_file(parts: list[str], pkg: Path) -> Path | None:
    base = pkg.joinpath(*parts)
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    return None


def _bound(body, name: str):
    """The node in ``body`` (a module's or class's statements, ``if`` and ``try`` blocks
    included) that binds ``name``: a def, a class, an assignment, or an import."""
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            if node.name == name:
                return node
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                for e in ast.walk(t):
                    if isinstance(e, ast.Name) and e.id == name:
                        return node
        elif isinstance(node, ast.AnnAssign):
            if isinstance(node.target, ast.Name) and node.target.id == name:
                return node
        elif isinstance(node, (ast.ImportFrom, ast.Import)):
            for a in node.names:
                if (a.asname or a.name.split(".")[0]) == name:
                    return node
        elif isinstance(node, (ast.If, ast.Try)):
            for block in (node.body, getattr(node, "orelse", []),
                          getattr(node, "finalbody", []),
                          *[h.body for h in getattr(node, "handlers", [])]):
                found = _bound(block, name)
                if found is not None:
                    return found
    return None


def resolve(module: list[str], qual: list[str], pkg: Path = PKG, depth: int = 0) -> bool:
    """Whether ``qual`` (Name or Class.member) is defined in the passivearm module
    ``module`` (its parts below passivearm), following ``from passivearm... import``."""
    f = _module_file(module, pkg)
    tree = _parse(f) if f is not None else None
    if tree is None or depth > 10:
        return False
    node = _bound(tree.body, qual[0])
    if node is None:
        return False
    if isinstance(node, ast.ImportFrom):
        a = next(a for a in node.names if (a.asname or a.name) == qual[0])
        src = (node.module or "").split(".")
        if node.level:
            here = module if f is not None and f.name == "__init__.py" else module[:-1]
            src = here[:len(here) - node.level + 1] + [p for p in src if p]
        elif src[0] != "passivearm":
            return len(qual) == 1  # a name from another library: it exists if imported
        else:
            src = src[1:]
        if _module_file(src + [a.name], pkg) is not None:  # a submodule
            return resolve_dotted(src + [a.name] + qual[1:], pkg)
        return resolve(src, [a.name, *qual[1:]], pkg, depth + 1)
    for name in qual[1:]:
        if not isinstance(node, ast.ClassDef):
            return False
        node = _bound(node.body, name)
        if node is None:
            return False
    return True


def resolve_dotted(parts: list[str], pkg: Path = PKG) -> bool:
    """Whether ``parts`` (below passivearm) is a module, or a module's longest prefix then
    a definition in it."""
    for i in range(len(parts), 0, -1):
        if _module_file(parts[:i], pkg) is not None:
            return i == len(parts) or resolve(parts[:i], parts[i:], pkg)
    return False


@cache
def _classes(pkg: Path = PKG) -> dict[str, list[ast.ClassDef]]:
    """Every class defined at the top of a module of src/passivearm, by name."""
    out: dict[str, list[ast.ClassDef]] = {}
    for f in sorted(pkg.rglob("*.py")):
        tree = _parse(f)
        for node in tree.body if tree is not None else ():
            if isinstance(node, ast.ClassDef):
                out.setdefault(node.name, []).append(node)
    return out


def has_member(cls: str, member: str, pkg: Path = PKG, depth: int = 0) -> bool:
    """Whether a class ``cls`` of src/passivearm, or a base of it defined there, binds
    ``member`` in its body (a method, a property, a field)."""
    for node in _classes(pkg).get(cls, []) if depth < 10 else []:
        if _bound(node.body, member) is not None:
            return True
        bases = [b.id if isinstance(b, ast.Name) else getattr(b, "attr", "")
                 for b in node.bases]
        if any(has_member(b, member, pkg, depth + 1) for b in bases if b):
            return True
    return False


def _spans(text: str):
    """(line number, inline code span, whether the line is a row of the layer table)
    outside fenced blocks."""
    fenced, section = False, ""
    for i, line in enumerate(text.splitlines(), 1):
        if line.startswith("## "):
            section = line[3:].strip()
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        if not fenced:
            for s in SPAN.findall(line):
                yield i, s, section == "Layers" and line.startswith("|")


def reference_problems(text: str, pkg: Path = PKG, root: Path = ROOT) -> list[str]:
    """Every cited definition that does not resolve and every named file that does not
    exist (module doc)."""
    tops = top_level_names(pkg)
    bad = []
    for line, s, in_table in _spans(text):
        m = FILE_REF.match(s)
        if m is not None:
            path = m.group("file")
            if not (pkg / path).is_file():
                bad.append(f"line {line}: {s}: no file src/passivearm/{path}")
                continue
            parts = list(Path(path).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            if not resolve(parts, m.group("qual").split("."), pkg):
                bad.append(f"line {line}: {s}: {m.group('qual')} is not defined in {path}")
            continue
        m = MEMBER_REF.match(s)
        if m is not None and m.group("cls") in _classes(pkg):
            if not has_member(m.group("cls"), m.group("member"), pkg):
                bad.append(f"line {line}: {s}: class {m.group('cls')} has no "
                           f"{m.group('member')}")
            continue
        m = DOTTED_REF.match(s)
        if m is not None and not FILE_NAME.search(s):
            parts = m.group("dotted").split(".")
            if parts[0] == "passivearm":
                parts = parts[1:]
            if parts and parts[0] in tops and not resolve_dotted(parts, pkg):
                bad.append(f"line {line}: {s}: not a module or definition of passivearm")
            continue
        # (the files of the layer table are its rows' own: table_problems)
        if PATH_REF.match(s) and not in_table and not (
                (pkg / s).exists() or (root / s).exists()):
            bad.append(f"line {line}: {s}: no such file")
    return bad


def section_problems(text: str) -> list[str]:
    heads = set(re.findall(r"^## (.+?)\s*$", text, re.MULTILINE))
    return [f"no section '## {s}'" for s in REQUIRED_SECTIONS if s not in heads]


# -- the document as it is -------------------------------------------------------------------

@pytest.fixture(scope="module")
def doc() -> str:
    return DOC.read_text(encoding="utf-8")


def test_every_package_and_module_is_in_the_layer_table_once(doc):
    assert not table_problems(doc), "\n".join(table_problems(doc))


def test_the_table_runs_in_the_order_of_the_layers_contract(doc):
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert not order_problems(doc, pyproject), "\n".join(order_problems(doc, pyproject))


def test_the_imports_column_is_what_the_code_imports(doc):
    assert not import_problems(doc), "\n".join(import_problems(doc))


def test_every_cited_definition_and_file_exists(doc):
    refs = [s for _, s, _ in _spans(doc) if FILE_REF.match(s)]
    assert len(refs) >= 40  # the control period and the formulas are cited by file:function
    assert not reference_problems(doc), "\n".join(reference_problems(doc))


def test_the_sections_other_files_cite_exist(doc):
    assert not section_problems(doc)


# -- the checks fail on a wrong document -----------------------------------------------------

GOOD_REFS = """
`sim/loop.py:run_loop` calls `control/interface.py:control_period`, then
`sim/simulator.py:Simulator.step` (`kernels.dynamics.planar_hold_step`, through
`passivearm.sim.dynamics.planar_rk4_step`, an import followed), `passivearm.simulate`,
`Simulator.clip` (inherited from `EngineBase`), `CouplingController.fast`,
`kernels/generated/planar.py` and `csource/c/law.c`.
"""


def test_a_wrong_name_is_caught():
    assert reference_problems(GOOD_REFS) == []
    bad = reference_problems(
        "`sim/loop.py:run_loops` and `sim/simulator.py:Simulator.steps`, "
        "`sim/nothere.py:run`, `kernels.pid.pid_kernal`, `control.lawz.coupling_law` "
        "and `csource/c/nothere.c`, `CouplingController.compute_fast`; not names: "
        "`arm.coordinates(names)`, `t_k`")
    assert len(bad) == 7, bad
    for name in ("run_loops", "Simulator.steps", "nothere.py", "pid_kernal", "lawz",
                 "nothere.c", "compute_fast"):
        assert any(name in b for b in bad), (name, bad)


def _table(rows: list[tuple[str, str, str]]) -> str:
    lines = ["## Layers", "", "| layer | holds | imports |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines) + "\n\n## Next\n"


def test_a_wrong_layer_table_is_caught(doc):
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    rows = [(" ".join(f"`{n}`" for n in r.names), r.holds,
             " ".join(f"`{n}`" for n in sorted(r.imports)) or "nothing")
            for r in layer_table(doc)]
    assert not table_problems(_table(rows)) and not order_problems(_table(rows), pyproject)
    assert not import_problems(_table(rows))
    at = {r[0]: i for i, r in enumerate(rows)}
    sim, control = at["`sim`"], at["`control`"]

    # a package left out, and one that does not exist
    gone = [r for r in rows if r[0] != "`sim`"] + [("`kernelz/`", "", "nothing")]
    problems = table_problems(_table(gone))
    assert any("sim: missing" in p for p in problems)
    assert any("kernelz: not a package" in p for p in problems)

    # sim listed below control, which the contract puts under it
    swapped = list(rows)
    swapped[sim], swapped[control] = swapped[control], swapped[sim]
    assert any(p.startswith("sim ") for p in order_problems(_table(swapped), pyproject))

    # an import the column leaves out (sim imports control) and one it claims
    wrong = list(rows)
    wrong[sim] = (rows[sim][0], rows[sim][1], "`kernels` `model` `report`")
    problems = import_problems(_table(wrong))
    assert len(problems) == 1 and "'control'" in problems[0] and "'report'" in problems[0]

    # a file the row's package does not hold
    wrong = list(rows)
    wrong[sim] = (rows[sim][0], "`loop.py`, `looping.py`", rows[sim][2])
    assert table_problems(_table(wrong)) == ["sim: names 'looping.py', which is not in it"]
