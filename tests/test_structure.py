"""The shape of the code, checked from its source with the standard library's `ast`: data flows
one way, no import circle (between modules or between perception's rooms), small functions,
library code that neither reads argparse namespaces nor exits, a console script per command."""

from __future__ import annotations

import ast
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("scenes", "perception", "grasp_demo")
MAX_FUNCTION_LINES = 80


def _modules() -> dict[str, ast.Module]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = ast.parse(path.read_text(), str(path))
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    """The project module an import names (a module, or the package holding a name)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(tree: ast.Module, module: str) -> set[str]:
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # `from pkg import sub` imports the submodule; `from pkg import name`, the package.
            names = [
                f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in MODULES else node.module
                for a in node.names
            ]
        else:
            continue
        for n in names:
            target = _resolve(n)
            if target is not None and target != module:
                found.add(target)
    return found


GRAPH = {m: _imports(t, m) for m, t in MODULES.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of `graph`, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node], _ = 1, stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node], _ = 2, stack.pop()
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def _is_command(tree: ast.Module) -> bool:
    return any(isinstance(n, ast.If) and "__main__" in ast.unparse(n.test) for n in tree.body)


def test_the_checker_finds_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_circle_between_modules():
    assert _cycle(GRAPH) is None


def test_no_circle_between_perceptions_rooms():
    def room(m: str) -> str:  # perception.data.bop -> perception.data; top modules alone
        return ".".join(m.split(".")[:2])

    rooms: dict[str, set[str]] = {}
    for m, targets in GRAPH.items():
        if m.startswith("perception."):
            r = room(m)
            rooms.setdefault(r, set()).update(
                room(t) for t in targets if t.startswith("perception.") and room(t) != r
            )
    assert _cycle(rooms) is None


def test_data_flows_one_way():
    for m, targets in GRAPH.items():
        if m.startswith("scenes"):
            assert not {t for t in targets if not t.startswith("scenes")}, m
        if m.startswith("perception"):
            assert not {t for t in targets if t.startswith("grasp_demo")}, m


def test_no_function_is_longer_than_80_lines():
    long = []
    for pkg in (*PACKAGES, "benchmarks"):
        for path in (ROOT / pkg).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    n = node.end_lineno - node.lineno + 1
                    if n > MAX_FUNCTION_LINES:
                        long.append(f"{path.relative_to(ROOT)}:{node.name} ({n} lines)")
    assert not long


def test_library_code_takes_no_namespace_and_never_exits():
    for m, tree in MODULES.items():
        command = _is_command(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.Raise) and node.exc is not None:
                assert "SystemExit" not in ast.unparse(node.exc), m
            if isinstance(node, ast.FunctionDef) and not command:
                for arg in node.args.args + node.args.kwonlyargs:
                    note = ast.unparse(arg.annotation) if arg.annotation else ""
                    assert "Namespace" not in note and arg.arg != "args", (m, node.name)


def test_every_command_has_a_console_script():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    targets = {v.split(":")[0] for v in scripts.values()}
    commands = {m for m, t in MODULES.items() if _is_command(t)}
    assert commands == targets
    assert all(v.endswith(":main") for v in scripts.values())
