"""The floors of the house (docs/architecture.md), checked on the source: every module of egomine/
and stages/ is parsed with ``ast`` (imports at module level and inside functions, relative ones
resolved); nothing is imported."""

from __future__ import annotations

from pathlib import Path

from egomine.tools.import_graph import Import, find_cycle, imports, internal, module_graph

FOUND = internal(imports())


def under(module: str, *packages: str) -> bool:
    return any(module == p or module.startswith(p + ".") for p in packages)


def listing(bad: list[Import]) -> str:
    rows = sorted({(i.source, i.line, i.target, i.in_function) for i in bad})
    return "".join(f"\n  {s}:{n} imports {t}" + (" (in a function)" if f else "") for s, n, t, f in rows)


def test_no_import_cycle_at_module_level() -> None:
    cycle = find_cycle(module_graph(FOUND))
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_only_bench_synth_and_the_cli_import_bench_or_synth() -> None:
    # The benchmark and the synthetic worlds sit on top: the engine, the stages and the library
    # never need them; the CLI reaches them only inside the commands that use them.
    bad = [i for i in FOUND if under(i.target, "egomine.bench", "egomine.synth")
           and not under(i.source, "egomine.bench", "egomine.synth")
           and not (under(i.source, "egomine.cli") and i.in_function)]
    assert not bad, "imports of bench or synth from below them:" + listing(bad)


def test_shards_import_nothing_of_the_engine() -> None:
    bad = [i for i in FOUND if under(i.source, "egomine.shards") and under(i.target, "egomine.engine")]
    assert not bad, "egomine.shards must stand without the engine:" + listing(bad)


def test_grasp_backends_and_shards_import_neither_bench_nor_synth() -> None:
    bad = [i for i in FOUND if under(i.source, "egomine.grasp", "egomine.backends", "egomine.shards")
           and under(i.target, "egomine.bench", "egomine.synth")]
    assert not bad, "library packages importing bench or synth:" + listing(bad)


# -- the checker itself: it must see what it is for ---------------------------------------------
def _package(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_the_checker_finds_a_cycle_through_relative_imports(tmp_path: Path) -> None:
    _package(tmp_path, {
        "egomine/__init__.py": "",
        "egomine/a/__init__.py": "",
        "egomine/a/one.py": "from .two import f\n",
        "egomine/a/two.py": "from egomine.b import three\n",
        "egomine/b/__init__.py": "",
        "egomine/b/three.py": "from ..a import one\n",
    })
    cycle = find_cycle(module_graph(internal(imports(tmp_path, ["egomine"]))))
    assert cycle == ["egomine.a.one", "egomine.a.two", "egomine.b.three", "egomine.a.one"]


def test_the_checker_tells_imports_in_functions_from_module_level(tmp_path: Path) -> None:
    _package(tmp_path, {
        "egomine/__init__.py": "",
        "egomine/x.py": "import egomine.y\n",
        "egomine/y.py": ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from egomine import z\n"
                         "def f():\n    from egomine import x\n"),
        "egomine/z.py": "",
    })
    found = internal(imports(tmp_path, ["egomine"]))
    assert {(i.source, i.target, i.in_function) for i in found} == {
        ("egomine.x", "egomine.y", False), ("egomine.y", "egomine.x", True)}
    assert find_cycle(module_graph(found)) is None  # y imports x only when f is called
