"""The package's floor plan: no module imports one that imports it back (counting imports
inside functions, which only hide a circle until the function runs), and no file grows past
the size of one room."""

from __future__ import annotations

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "python" / "bearingrs"
MAX_LINES = 600


def _modules() -> dict[str, pathlib.Path | None]:
    """Every module of the package by dotted name: its source, or None for a compiled one."""
    found: dict[str, pathlib.Path | None] = {}
    for path in PACKAGE.rglob("*"):
        rel = path.relative_to(PACKAGE.parent)
        if path.suffix == ".py":
            parts = list(rel.with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
        elif path.suffix in (".so", ".pyd", ".pyi"):
            # _core.abi3.so, _core.pyi: the extension, a module that imports nothing of ours
            name = ".".join([*rel.parent.parts, path.name.split(".")[0]])
            found.setdefault(name, None)
    return found


def _edges(name: str, path: pathlib.Path, modules: dict) -> list[tuple[str, int]]:
    """The package modules ``name`` imports, at module level, in functions or under
    ``TYPE_CHECKING``, with the line of each import. A submodule's implicit import of its
    parent package is not an edge (every submodule has it)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        targets: list[str] = []
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                targets.append(sub if sub in modules else source)
        elif isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        out += [(t, node.lineno) for t in targets if t in modules and t != name]
    return out


def _cycle(graph: dict[str, list[tuple[str, int]]]) -> list[str] | None:
    """One circle of imports as ``module:line -> module`` steps, or None."""
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    path: list[tuple[str, int]] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        for target, line in graph.get(node, []):
            path.append((node, line))
            if state.get(target) == 1:
                start = next(i for i, (n, _) in enumerate(path) if n == target)
                loop = path[start:]
                return [f"{n}:{ln}" for n, ln in loop] + [target]
            if target not in state:
                found = visit(target)
                if found:
                    return found
            path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_the_import_graph_has_no_circle():
    modules = _modules()
    assert "bearingrs.scenario" in modules and "bearingrs._core" in modules
    graph = {name: _edges(name, path, modules) for name, path in modules.items() if path}
    assert any(graph.values()), "the parser found no imports at all"
    cycle = _cycle(graph)
    assert cycle is None, "import circle: " + " -> ".join(cycle or [])


def test_a_circle_is_found():
    graph = {"a": [("b", 3)], "b": [("c", 7)], "c": [("a", 1)], "d": []}
    assert _cycle(graph) == ["a:3", "b:7", "c:1", "a"]
    assert _cycle({"a": [("b", 1)], "b": []}) is None


def test_no_file_is_larger_than_a_room():
    long = {
        str(p.relative_to(ROOT)): n
        for p in PACKAGE.rglob("*.py")
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert not long, f"files over {MAX_LINES} lines (split them by topic): {long}"
