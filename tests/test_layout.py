"""The core's layout: files depend on each other in one direction (README "Development").

A file that imports a file that imports it is one concept split badly, or two sharing a third
that wants its own file (../shared/STYLE.md). Test modules (`#[cfg(test)] mod tests` at the end
of a file) may render whole frames and are left out.
"""

from __future__ import annotations

import re
from pathlib import Path

RUST = Path(__file__).resolve().parents[1] / "rust"


def module_of(path: Path) -> str:
    parts = list(path.relative_to(RUST).with_suffix("").parts)
    if parts[-1] in ("mod", "lib"):
        parts.pop()
    return "::".join(["crate", *parts])


def dependencies() -> dict[str, set[str]]:
    """Each file's module and the other files' modules its non-test code names."""
    files = sorted(RUST.rglob("*.rs"))
    modules = {module_of(f) for f in files}
    graph = {}
    for f in files:
        code = f.read_text()
        code = code[: code.index("#[cfg(test)]\nmod tests")] if "#[cfg(test)]\nmod tests" in code else code
        me = module_of(f)
        deps = set()
        for path in re.findall(r"crate::((?:\w+::)*\w+)", code):
            parts = ["crate", *path.split("::")]
            # The longest prefix that is a file's module: `crate::shade::model::reach` -> model.rs.
            for n in range(len(parts), 1, -1):
                name = "::".join(parts[:n])
                if name in modules:
                    if name != me:
                        deps.add(name)
                    break
        graph[me] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    found, done = [], set()

    def visit(node: str, path: list[str]) -> None:
        for dep in sorted(graph.get(node, ())):
            if dep in path:
                found.append(path[path.index(dep):] + [dep])
            elif dep not in done:
                visit(dep, path + [dep])
        done.add(node)

    for node in sorted(graph):
        if node not in done:
            visit(node, [node])
    return found


def test_no_file_imports_a_file_that_imports_it():
    graph = dependencies()
    assert len(graph) > 30 and "crate::shade::model" in graph["crate::shade::batch"]
    assert cycles(graph) == []


def test_the_cycle_finder_finds_a_circle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
