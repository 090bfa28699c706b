"""The imports of egomine's and the stages' modules, read from the source with ``ast``.

``python -m egomine.tools.import_graph`` prints a mermaid graph of the package-level imports made
at module level (what docs/architecture.md shows); tests/test_architecture.py checks the floors
and the absence of cycles on the same data. Nothing is imported: the files are only parsed.
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("egomine", "stages")


@dataclass(frozen=True)
class Import:
    source: str  # the importing module, e.g. "egomine.engine.runner"
    target: str  # the imported module (or package), e.g. "egomine.engine.store"
    line: int
    in_function: bool  # inside a def (runs when called), not when the module is imported


def module_files(root: Path = ROOT, packages: Iterable[str] = PACKAGES) -> dict[str, Path]:
    """Module name -> file of every ``.py`` under the packages (a package is its ``__init__``)."""
    out: dict[str, Path] = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute name ``from ... import`` names, relative levels resolved against ``module``."""
    if not node.level:
        return node.module or ""
    base = module.split(".")
    base = base[: len(base) - node.level + (1 if is_package else 0)]
    return ".".join(base + ([node.module] if node.module else []))


class _Visitor(ast.NodeVisitor):
    def __init__(self, module: str, is_package: bool, known: set[str]):
        self.module, self.is_package, self.known = module, is_package, known
        self.depth = 0
        self.found: list[Import] = []

    def _add(self, target: str, line: int) -> None:
        self.found.append(Import(self.module, target, line, self.depth > 0))

    def _function(self, node: ast.AST) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _function

    def visit_If(self, node: ast.If) -> None:
        # ``if TYPE_CHECKING:`` imports never run: they are not dependencies.
        test = node.test
        if (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
                isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"):
            for child in node.orelse:
                self.visit(child)
            return
        self.generic_visit(node)

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(alias.name, node.lineno)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        base = _resolve(self.module, self.is_package, node)
        for alias in node.names:
            # ``from pkg import mod`` imports the module pkg.mod; ``from mod import name``, mod.
            sub = f"{base}.{alias.name}"
            self._add(sub if sub in self.known else base, node.lineno)


def imports(root: Path = ROOT, packages: Iterable[str] = PACKAGES) -> list[Import]:
    """Every import statement of the packages' modules (third-party ones included)."""
    files = module_files(root, packages)
    known = set(files)
    out: list[Import] = []
    for module, path in files.items():
        v = _Visitor(module, path.name == "__init__.py", known)
        v.visit(ast.parse(path.read_text(encoding="utf-8"), str(path)))
        out.extend(v.found)
    return out


def internal(found: Iterable[Import], packages: Iterable[str] = PACKAGES) -> list[Import]:
    """The imports whose target is one of the packages' modules."""
    prefixes = tuple(packages)
    return [i for i in found if i.target.split(".")[0] in prefixes]


def module_graph(found: Iterable[Import]) -> dict[str, set[str]]:
    """Module -> modules it imports at module level (the imports that run on ``import``)."""
    graph: dict[str, set[str]] = {}
    for i in found:
        graph.setdefault(i.source, set())
        if not i.in_function and i.target != i.source:
            graph[i.source].add(i.target)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a path ``[a, b, ..., a]``, or None when it has none."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)) is not None:
                return cycle
        path.pop()
        state[node] = 2
        return None

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph) + 100))
    for start in sorted(graph):
        if start not in state and (cycle := visit(start)) is not None:
            return cycle
    return None


def room(module: str) -> str:
    """The package a module lives in, one level below the top (``egomine.engine.store`` ->
    ``egomine.engine``); egomine's top-level modules are their own room (``egomine.manifest``),
    and the stages are one room (``stages``)."""
    parts = module.split(".")
    return parts[0] if parts[0] == "stages" else ".".join(parts[:2])


def package_graph(found: Iterable[Import], hide: Iterable[str] = ()) -> dict[str, set[str]]:
    """Room -> rooms it imports at module level, without the rooms in ``hide``."""
    hidden = set(hide)
    graph: dict[str, set[str]] = {}
    for src, targets in module_graph(found).items():
        a = room(src)
        if a in hidden:
            continue
        graph.setdefault(a, set())
        for t in targets:
            b = room(t)
            if b != a and b not in hidden:
                graph[a].add(b)
                graph.setdefault(b, set())
    return graph


def mermaid(graph: dict[str, set[str]]) -> str:
    """``graph`` as a mermaid flowchart, importer above what it imports."""
    def node(name: str) -> str:
        return name.replace(".", "_")

    lines = ["flowchart TD"]
    for name in sorted(graph):
        label = name.removeprefix("egomine.")
        lines.append(f'    {node(name)}["{label}"]')
    for a in sorted(graph):
        for b in sorted(graph[a]):
            lines.append(f"    {node(a)} --> {node(b)}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m egomine.tools.import_graph", description=__doc__.split("\n")[0])
    ap.add_argument("--modules", action="store_true", help="one node per module, not per package")
    ap.add_argument("--hide", nargs="*", default=[], metavar="ROOM",
                    help="packages to leave out (e.g. egomine.errors egomine.types, which everything imports)")
    args = ap.parse_args(argv)
    found = internal(imports())
    graph = module_graph(found) if args.modules else package_graph(found, args.hide)
    print(mermaid(graph))
    return 0


if __name__ == "__main__":
    sys.exit(main())
