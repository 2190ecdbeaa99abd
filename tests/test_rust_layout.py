"""The Rust crates keep their floors: the numerics crate knows nothing of the core or of
Python, the core's modules import each other without a circle, and no source file is past
the size where it should be split."""

from __future__ import annotations

import pathlib
import re

import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[1]
CORE = ROOT / "crates" / "bearing-core" / "src"
MAX_LINES = 600


def _module_of(path: pathlib.Path, src: pathlib.Path) -> str:
    parts = list(path.relative_to(src).with_suffix("").parts)
    if parts[-1] in ("mod", "lib"):
        parts = parts[:-1]
    return "::".join(parts)


def _production_text(path: pathlib.Path) -> str:
    """The file without its `#[cfg(test)]` module (test files are skipped altogether)."""
    text = path.read_text()
    cut = text.find("#[cfg(test)]")
    text = text if cut < 0 else text[:cut]
    # comments name modules without importing them
    return re.sub(r"//.*", "", text)


def _is_test_file(path: pathlib.Path) -> bool:
    return path.stem == "tests" or path.stem.endswith("_tests")


def module_graph(src: pathlib.Path) -> dict[str, set[str]]:
    """File-level graph: an edge from each module to every module of the crate it names by
    path (`crate::a::b`, `super::x`), tests left out."""
    files = [p for p in src.rglob("*.rs") if not _is_test_file(p)]
    modules = {_module_of(p, src): p for p in files}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for module, path in modules.items():
        text = _production_text(path)
        for ref in re.findall(r"\bcrate::((?:[a-z_][a-z0-9_]*::)*[a-z_][a-z0-9_]*)", text):
            parts = ref.split("::")
            # the longest prefix that is a file of the crate
            for k in range(len(parts), 0, -1):
                target = "::".join(parts[:k])
                if target in modules:
                    if target != module and not module.startswith(target + "::"):
                        graph[module].add(target)
                    break
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_cycle_finder_sees_a_planted_circle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    cycle = find_cycle(graph)
    assert cycle is not None and cycle[0] == cycle[-1] and set(cycle) == {"a", "b", "c"}
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_core_modules_import_without_a_circle() -> None:
    graph = module_graph(CORE)
    assert "engine::closed_loop" in graph and "paper::models" in graph
    cycle = find_cycle(graph)
    assert cycle is None, " -> ".join(cycle or [])


FLOORS = {"paper": 1, "analysis": 2, "engine": 2}
BESIDE = {"generators", "problems", "testing"}


def _floor(module: str) -> int | None:
    top = module.split("::")[0]
    if top in BESIDE:
        return None
    return FLOORS.get(top, 0)


def test_no_core_import_runs_back_up_a_floor() -> None:
    # ground floor (errors, limits, memory, ...) < the paper's objects < analysis, engine
    upward = []
    for module, targets in module_graph(CORE).items():
        here = _floor(module)
        for target in targets:
            there = _floor(target)
            if here is not None and there is not None and there > here:
                upward.append(f"{module} -> {target}")
    assert not upward, "\n".join(sorted(upward))


def test_no_rust_source_file_is_past_the_split_size() -> None:
    long = []
    for crate in (ROOT / "crates").iterdir():
        for path in (crate / "src").rglob("*.rs"):
            if _is_test_file(path):
                continue
            lines = _production_text(path).count("\n")
            if lines > MAX_LINES:
                long.append(f"{path.relative_to(ROOT)}: {lines} lines")
    assert not long, "\n".join(long)


def test_the_numerics_crate_depends_on_neither_the_core_nor_python() -> None:
    manifest = tomllib.loads((ROOT / "crates" / "bearing-linalg" / "Cargo.toml").read_text())
    names = set()
    for table in ("dependencies", "dev-dependencies", "build-dependencies"):
        names |= set(manifest.get(table, {}))
    assert names and not names & {"bearing-core", "bearing-py", "pyo3", "numpy"}, names
    for path in (ROOT / "crates" / "bearing-linalg" / "src").rglob("*.rs"):
        text = path.read_text()
        assert "bearing_core" not in text and "pyo3" not in text, path
