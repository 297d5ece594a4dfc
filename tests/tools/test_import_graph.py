"""The tools' package has no import cycle (issue 17: spy.py <-> scenario.py was one). The graph is
every `from .x import ...` / `from . import x` / `import reflex_tools.x` in each module of
tools/reflex_tools, at module level and inside functions alike: an import deferred into a function
only hides a cycle until that function runs. Every module must also import on its own."""
import ast
import importlib
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "tools" / "reflex_tools"
MODULES = sorted(p.stem for p in PKG.glob("*.py") if p.stem != "__init__")


def package_imports(path: Path) -> set[str]:
    """The reflex_tools modules that the module at `path` imports (anywhere in it)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level == 1 and node.module:            # from .x import y
                out.add(node.module.split(".")[0])
            elif node.level == 1:                           # from . import x, y
                out.update(a.name for a in node.names)
            elif node.level == 0 and (node.module or "").startswith("reflex_tools."):
                out.add(node.module.split(".")[1])
            elif node.level == 0 and node.module == "reflex_tools":
                out.update(a.name for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name.split(".")[1] for a in node.names if a.name.startswith("reflex_tools."))
    return out & set(MODULES)


def graph() -> dict[str, set[str]]:
    return {m: package_imports(PKG / f"{m}.py") - {m} for m in MODULES}


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (as a path a -> ... -> a) per strongly connected group of modules that import
    each other, found by depth-first search."""
    found, done = [], set()

    def visit(m, stack):
        if m in stack:
            found.append(stack[stack.index(m):] + [m])
            return
        if m in done:
            return
        for n in sorted(g.get(m, ())):
            visit(n, stack + [m])
        done.add(m)

    for m in sorted(g):
        visit(m, [])
    return found


def test_the_cycle_finder_finds_a_cycle():
    """Known answers: a <-> b and a -> b -> c -> a are cycles, a chain is none."""
    assert cycles({"a": {"b"}, "b": {"a"}}) == [["a", "b", "a"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_the_parser_sees_deferred_imports(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("from .spy import x\n\ndef f():\n    from . import scenario, paths\n"
                 "    import reflex_tools.launch\n")
    assert package_imports(f) == {"spy", "scenario", "paths", "launch"}


def test_no_import_cycle_in_reflex_tools():
    g = graph()
    assert "spy" in g and "scenario" in g["spy_check"]   # the graph is the package's
    assert cycles(g) == []


@pytest.mark.parametrize("name", MODULES)
def test_every_module_imports(name):
    importlib.import_module(f"reflex_tools.{name}")
