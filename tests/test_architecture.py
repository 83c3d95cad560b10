"""The package's layering, read from its source: no import cycle (function-local imports
included), configuration below the simulator and the solvers, a small package root."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = "robust_centroidal"
SRC = Path(__file__).resolve().parents[1] / "src" / PKG


def _modules() -> dict[str, Path]:
    out = {}
    for path in SRC.rglob("*.py"):
        parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _package_of(module: str) -> str:
    is_package = MODULES[module].name == "__init__.py"
    return module if is_package else module.rpartition(".")[0]


def _ancestors(module: str) -> list[str]:
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def _targets(module: str, node: ast.AST) -> list[str]:
    """The package modules one import statement executes."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    elif isinstance(node, ast.ImportFrom):
        if node.level:
            base = _package_of(module).split(".")
            base = base[: len(base) - (node.level - 1)]
            prefix = ".".join([*base, *([node.module] if node.module else [])])
        else:
            prefix = node.module or ""
        names = [prefix]
        names += [f"{prefix}.{a.name}" for a in node.names if f"{prefix}.{a.name}" in MODULES]
    else:
        return []
    out = []
    for name in names:
        if name in MODULES:
            out += [*_ancestors(name), name]
    own = set(_ancestors(module))
    return [t for t in dict.fromkeys(out) if t != module and t not in own and t != PKG]


def import_graph() -> dict[str, set[str]]:
    """module -> the package modules it imports anywhere in its body (the package root's
    ``__init__`` left out: it only re-exports)."""
    graph = {}
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(), str(path))
        deps: set[str] = set()
        for node in ast.walk(tree):
            deps.update(_targets(module, node))
        graph[module] = deps
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_between_modules():
    assert _cycles(import_graph()) == []


#: What configuration may import: it is the bottom floor (no simulator, solver or controller).
CONFIG_MAY_IMPORT = ("config", "errors", "validation", "qp", "contact", "centroidal.dynamics")


def test_configuration_imports_no_simulator_solver_or_controller():
    graph = import_graph()
    allowed = tuple(f"{PKG}.{m}" for m in CONFIG_MAY_IMPORT)
    for module, deps in graph.items():
        if module == f"{PKG}.config" or module.startswith(f"{PKG}.config."):
            bad = sorted(d for d in deps if not d.startswith(allowed) and d != f"{PKG}.centroidal")
            assert bad == [], f"{module} imports {bad}"


def test_package_root_holds_at_most_twelve_modules():
    root = sorted(p.name for p in SRC.glob("*.py"))
    assert len(root) <= 12, root


@pytest.mark.parametrize("module", sorted(MODULES))
def test_every_module_imports(module):
    __import__(module)


#: The longest a function may be, in lines from its ``def`` to its last line.
MAX_FUNCTION_LINES = 80
#: Functions allowed to be longer: the rollout's hot loop reads as one piece (every simulator
#: step's order of operations in one place).
LONG_FUNCTIONS_ALLOWED = {
    "sim.rollout._rollout",  # the hot loop: one simulator step's operations in order
}


def _function_lengths(tree: ast.AST, prefix: str) -> dict[str, int]:
    """Qualified name -> lines of every function and method in ``tree`` (nested ones too)."""
    out = {}
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            out[prefix + node.name] = node.end_lineno - node.lineno + 1
            out.update(_function_lengths(node, f"{prefix}{node.name}."))
        elif isinstance(node, ast.ClassDef):
            out.update(_function_lengths(node, f"{prefix}{node.name}."))
        else:
            out.update(_function_lengths(node, prefix))
    return out


def test_the_function_measure_counts_lines_of_nested_functions_and_methods():
    source = "class A:\n    def f(self):\n        def g():\n            pass\n        return 1\n"
    assert _function_lengths(ast.parse(source), "") == {"A.f": 4, "A.f.g": 2}


def test_no_function_is_longer_than_80_lines():
    long = {}
    for module, path in MODULES.items():
        name = module.removeprefix(f"{PKG}.")
        for func, n in _function_lengths(ast.parse(path.read_text()), f"{name}.").items():
            if n > MAX_FUNCTION_LINES and func not in LONG_FUNCTIONS_ALLOWED:
                long[func] = n
    assert long == {}, f"functions over {MAX_FUNCTION_LINES} lines: {long}"
