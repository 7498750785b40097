"""The package's import graph against its floors: data flows one way and no module circles back.

Every ``import`` and ``from ... import`` of the package's own modules counts, those inside functions too (they hide
circles from Python, not from a reader), except under ``if TYPE_CHECKING:``. Two rules:

- an arrow never climbs: a module imports only modules on its own floor or below (:data:`FLOORS`);
- no circles between modules (an edge to one's own package ``__init__`` is how Python loads a package, not a
  dependency, so edges to ancestors are left out).

The floors follow the stereo taxonomy (ARCHITECTURE.md): io -> images -> cost -> aggregate/optimize -> refine ->
pipeline -> the rooms built on it (mvs, learned, mono, active, batch, ...) -> bench -> cli.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

import stereodepth

PACKAGE_ROOT = Path(stereodepth.__file__).parent

#: Floor of each top-level module or subpackage of ``stereodepth`` (lower = more basic). A module imports only
#: from its own floor or below.
FLOORS: dict[str, int] = {
    "errors": 0,
    "io": 1, "filters": 1, "scratch": 1, "registry": 1,
    "images": 2,
    "depth": 3, "viz": 3, "datasets": 3, "geometry": 3,
    "cost": 4,
    "aggregate": 5, "optimize": 5,
    "refine": 6, "metrics": 6,
    "pipeline": 7, "tiling": 7, "": 7,  # "" is stereodepth/__init__.py, the public face over the pipeline
    "mvs": 8, "learned": 8, "mono": 8, "active": 8, "batch": 8, "synthesis": 8, "completion": 8, "focus": 8,
    "sfm": 8, "viewer": 8, "tsdf": 8, "model_cache": 1,
    # conversions to other toolkits (Open3D, Rerun) take any room's results: above the rooms, below the CLI
    "interop": 9,
    "bench": 9,
    # a module below its package's floor: scale-and-shift fits of a relative map to metric points (array math, no
    # network), which the fusion step on refine's floor uses
    "mono.alignment": 6,
    "cli": 10, "__main__": 10,
}

#: Arrows that break the rules today, each with what will remove it (issue 28). The test fails on any arrow not
#: listed here, and on a listed one that no longer exists (so the list only shrinks).
KNOWN_DEBT: dict[tuple[str, str], str] = {}


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE_ROOT.rglob("*.py"):
        parts = path.relative_to(PACKAGE_ROOT.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(tree: ast.AST):
    """Import nodes of ``tree``, skipping ``if TYPE_CHECKING:`` bodies."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node):
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def import_graph() -> dict[str, set[str]]:
    """module -> the package modules it imports (names resolved to modules where ``from X import name`` names one)."""
    modules = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        targets: set[str] = set()
        for node in _imports(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                candidates = [alias.name for alias in node.names]
            else:
                if node.level:
                    base = name.split(".") if is_package else name.split(".")[:-1]
                    base = base[:len(base) - node.level + 1]
                    stem = ".".join(base + ([node.module] if node.module else []))
                else:
                    stem = node.module or ""
                candidates = [f"{stem}.{alias.name}" if f"{stem}.{alias.name}" in modules else stem
                              for alias in node.names]
            for target in candidates:
                while target and target not in modules:  # `import a.b.c` where c is a name: its module
                    target = target.rpartition(".")[0]
                if target.startswith("stereodepth") and target != name and not name.startswith(target + "."):
                    targets.add(target)
        graph[name] = targets
    return graph


def floor(module: str) -> int:
    parts = module.split(".")
    if ".".join(parts[1:3]) in FLOORS:
        return FLOORS[".".join(parts[1:3])]
    key = parts[1] if len(parts) > 1 else ""
    assert key in FLOORS, f"{module}: give stereodepth.{key} a floor in tests/test_layering.py FLOORS"
    return FLOORS[key]


def climbing_arrows(graph: dict[str, set[str]]) -> set[tuple[str, str]]:
    return {(a, b) for a, targets in graph.items() for b in targets if floor(b) > floor(a)}


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


#: The order issue 28 asks for, lowest first; rooms on one line share a floor.
ISSUE_ORDER = [["io"], ["images"], ["cost"], ["aggregate", "optimize"], ["refine"], ["pipeline"],
               ["mvs", "learned", "mono", "active", "batch", "completion", "focus", "sfm", "viewer", "tsdf"],
               ["bench"], ["cli"]]


def test_floors_follow_the_issue_order():
    for lower, upper in zip(ISSUE_ORDER, ISSUE_ORDER[1:]):
        assert len({FLOORS[r] for r in lower}) == 1, f"{lower} should share one floor"
        assert FLOORS[lower[0]] < FLOORS[upper[0]], f"{lower} must sit below {upper}"
    rooms = max(FLOORS[r] for r in ISSUE_ORDER[6])
    assert rooms < FLOORS["interop"] < FLOORS["cli"], "interop sits above the rooms it converts, below the CLI"


def test_every_module_has_a_floor():
    for module in import_graph():
        floor(module)


def test_no_arrow_climbs():
    arrows = climbing_arrows(import_graph())
    new = sorted(arrows - set(KNOWN_DEBT))
    assert not new, "imports that climb a floor (see FLOORS):\n" + "\n".join(f"{a} -> {b}" for a, b in new)
    gone = sorted(set(KNOWN_DEBT) - arrows)
    assert not gone, "KNOWN_DEBT lists arrows that are gone; remove them:\n" + "\n".join(f"{a} -> {b}" for a, b in gone)


def test_no_circles():
    found = circles(import_graph())
    assert not found, "import circles:\n" + "\n".join(" <-> ".join(c) for c in found)


def test_the_checker_sees_climbs_and_circles():
    graph = {"stereodepth.io.pfm": {"stereodepth.pipeline"}, "stereodepth.pipeline": {"stereodepth.io.pfm"}}
    assert climbing_arrows(graph) == {("stereodepth.io.pfm", "stereodepth.pipeline")}
    assert circles(graph) == [["stereodepth.io.pfm", "stereodepth.pipeline"]]
    assert circles({"stereodepth.io.pfm": {"stereodepth.errors"}, "stereodepth.errors": set()}) == []


@pytest.mark.parametrize("source, expected", [
    ("from ..pipeline import match\n", {"stereodepth.pipeline"}),
    ("def f():\n    from ..pipeline import match\n", {"stereodepth.pipeline"}),
    ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ..pipeline import Pipeline\n", set()),
])
def test_function_level_imports_count_and_type_checking_ones_do_not(tmp_path, monkeypatch, source, expected):
    package = tmp_path / "stereodepth"
    (package / "io").mkdir(parents=True)
    for path in (package / "__init__.py", package / "io" / "__init__.py", package / "pipeline.py"):
        path.write_text("")
    (package / "io" / "pfm.py").write_text(source)
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE_ROOT", package)
    assert import_graph()["stereodepth.io.pfm"] == expected
