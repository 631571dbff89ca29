"""The import graph of this repository's packages, read from the source (nothing is imported).

Every ``import`` / ``from ... import`` statement of every module of ``candere``, ``analysis``
and ``tune_configs`` is an edge to the module it names (``from package import name`` names
``package.name`` when that is a module), classed by where it stands:

- ``top``: in the module's body, run on import;
- ``function``: inside a function, class or ``if`` / ``try`` block, run when reached;
- ``type_checking``: under ``if TYPE_CHECKING:``, never run (reported apart).

Edges to other packages (numpy, torch, ...) are left out. :func:`unresolved_imports` lists
the imports of the repository's own packages that name no module of theirs (an old path).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("candere", "analysis", "tune_configs")
TOP, FUNCTION, TYPE_CHECKING = "top", "function", "type_checking"


@dataclass(frozen=True)
class Edge:
    """``source`` imports ``target`` (both dotted module names) at ``line`` of ``path``."""

    source: str
    target: str
    kind: str
    path: str
    line: int


def module_name(path: Path, root: Path = ROOT) -> str:
    """``candere/runs/run.py`` -> ``candere.runs.run``; a package's ``__init__.py`` is the package."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules(root: Path = ROOT, packages: tuple[str, ...] = PACKAGES) -> dict[str, Path]:
    """Every module of ``packages`` under ``root``, by dotted name."""
    return {module_name(p, root): p for package in packages for p in sorted((root / package).rglob("*.py"))}


def _type_checking_nodes(tree: ast.Module) -> set[int]:
    inside = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            inside |= {id(child) for statement in node.body for child in ast.walk(statement)}
    return inside


def _targets(node: ast.Import | ast.ImportFrom, source: str, is_package: bool,
             known: dict[str, Path]) -> list[str]:
    if isinstance(node, ast.Import):
        names = [alias.name for alias in node.names]
    else:
        if node.level:
            base = source.split(".") if is_package else source.split(".")[:-1]
            base = base[:len(base) - (node.level - 1)]
            module = ".".join(base + ([node.module] if node.module else []))
        else:
            module = node.module or ""
        names = [f"{module}.{alias.name}" if f"{module}.{alias.name}" in known else module
                 for alias in node.names]
    found = []
    for name in names:
        while name and name not in known:
            name = name.rpartition(".")[0]
        if name and name not in found:
            found.append(name)
    return found


def read_edges(root: Path = ROOT, packages: tuple[str, ...] = PACKAGES) -> list[Edge]:
    """Every import edge between the modules of ``packages`` (see the module docstring)."""
    known = modules(root, packages)
    edges = []
    for source, path in known.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        guarded = _type_checking_nodes(tree)
        body = {id(statement) for statement in tree.body}
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            kind = TYPE_CHECKING if id(node) in guarded else TOP if id(node) in body else FUNCTION
            for target in _targets(node, source, path.name == "__init__.py", known):
                if target != source:
                    edges.append(Edge(source, target, kind, path.relative_to(root).as_posix(), node.lineno))
    return edges


def circles(edges: list[Edge], kinds: frozenset[str] = frozenset({TOP, FUNCTION})) -> list[list[str]]:
    """The import circles over the edges of ``kinds``: each strongly connected set of two or
    more modules, sorted (Tarjan's algorithm)."""
    graph: dict[str, set[str]] = {}
    for edge in edges:
        if edge.kind in kinds:
            graph.setdefault(edge.source, set()).add(edge.target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return sorted(found)


def describe(circle: list[str], edges: list[Edge]) -> str:
    """A circle as its files and the import lines that close it."""
    members, paths = set(circle), {e.source: e.path for e in edges}
    lines = sorted({f"{e.path}:{e.line} ({e.kind}) -> {e.target}" for e in edges
                    if e.source in members and e.target in members})
    return " <-> ".join(paths.get(m, m) for m in circle) + "\n    " + "\n    ".join(lines)


def unresolved_imports(root: Path = ROOT, packages: tuple[str, ...] = PACKAGES,
                       readers: tuple[str, ...] = (*PACKAGES, "tests", "bench", "scripts")) -> list[str]:
    """``path:line imports NAME`` for each absolute import, in the Python files under
    ``readers``, of a module of ``packages`` that does not exist: ``import a.b`` and ``from
    a.b import c`` need the module ``a.b`` (``c`` may be a name in it or a submodule)."""
    known = modules(root, packages)
    found = []
    for folder in readers:
        for path in sorted((root / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                    names = [node.module]
                else:
                    continue
                found += [f"{path.relative_to(root).as_posix()}:{node.lineno} imports {name}"
                          for name in names if name.split(".")[0] in packages and name not in known]
    return sorted(found)
