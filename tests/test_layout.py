"""The package's architecture: module-level imports form no cycle, and nothing below the envs imports them."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "sb3_trmrl"
#: modules the envs build on: they must never import sb3_trmrl.envs
BELOW_ENVS = (
    "utils",
    "layout",
    "tasks",
    "initialization",
    "torch_layers",
    "schedules",
    "wrappers",
    "policies",
    "checkpoints",
    "run_folders",
)


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _top_level_imports(path: Path) -> set[str]:
    """The sb3_trmrl modules a file imports when it is imported (not inside functions or TYPE_CHECKING blocks)."""
    found = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("sb3_trmrl"):
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.startswith("sb3_trmrl"))
    return found


def _with_parent_packages(imported: set[str]) -> set[str]:
    """Importing ``a.b.c`` runs ``a/b/__init__.py`` first: a subpackage import is an import of its package too."""
    found: set[str] = set()
    for name in imported:
        parts = name.split(".")
        found.update(".".join(parts[:k]) for k in range(2, len(parts) + 1))
    return found


def _graph() -> dict[str, set[str]]:
    modules = {_module_name(path): path for path in PACKAGE.rglob("*.py")}
    return {
        name: {
            m
            for m in _with_parent_packages(_top_level_imports(path))
            if m in modules and m != name and not name.startswith(m + ".")
        }
        for name, path in modules.items()
    }


def test_no_import_cycles():
    graph = _graph()
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for child in graph[node]:
            if state.get(child) == 1:
                raise AssertionError(f"import cycle: {' -> '.join([*stack, node, child])}")
            if child not in state:
                visit(child, [*stack, node])
        state[node] = 2

    for module in graph:
        if module not in state:
            visit(module, [])


def test_nothing_below_the_envs_imports_them():
    graph = _graph()
    for name in BELOW_ENVS:
        module = f"sb3_trmrl.{name}"
        assert not any(m.startswith("sb3_trmrl.envs") or m == "sb3_trmrl" for m in graph[module]), (module, graph[module])


def test_the_ablations_never_import_the_cli():
    """Not even inside a function: ``sb3-trmrl ablate`` and ``sb3-trmrl`` share argument types through
    ``sb3_trmrl.arguments``, so the two CLIs form no cycle that a lazy import holds apart."""
    for path in (PACKAGE / "ablations").glob("*.py"):
        imported = {
            node.module for node in ast.walk(ast.parse(path.read_text())) if isinstance(node, ast.ImportFrom) and node.module
        }
        assert "sb3_trmrl.cli" not in imported, path
