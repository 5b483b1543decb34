"""The package's layers import one way: every module imports only from its own subpackage and the
ones below it (hypoflow/__init__.py lists them in order), and no two modules import each other."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "hypoflow"
LAYERS = ("support", "laws", "homogeneous", "fe", "evolution", "output", "studies", "cli")


def _modules() -> dict[str, Path]:
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def _imports(path: Path) -> set[str]:
    """Every hypoflow module that ``path`` imports, at the top or inside a function."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names |= {f"{node.module}.{alias.name}" for alias in node.names}
    return {name for name in names if name.split(".")[0] == "hypoflow"}


def _layer(module: str) -> int | None:
    parts = module.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None


MODULES = _modules()
GRAPH = {
    name: {m for m in _imports(path) if m in MODULES and m != name}
    for name, path in MODULES.items()
}


def test_every_module_is_in_a_layer():
    loose = [name for name in MODULES if name.count(".") == 1 and _layer(name) is None]
    assert loose == ["hypoflow.__main__"]


@pytest.mark.parametrize("module", sorted(m for m in MODULES if _layer(m) is not None))
def test_imports_point_down(module):
    own = _layer(module)
    upward = sorted(m for m in GRAPH[module] if (_layer(m) or 0) > own)
    assert not upward, f"{module} ({LAYERS[own]}) imports from a layer above it: {upward}"


def test_no_import_cycles():
    # a module imported by its own subpackage's __init__ is a dependency of the package, not a cycle
    edges = {
        name: {m for m in deps if not name.startswith(m + ".")} for name, deps in GRAPH.items()
    }
    state: dict[str, int] = {}

    def visit(name: str, path: list[str]) -> list[str] | None:
        state[name] = 1
        for dep in sorted(edges[name]):
            if state.get(dep) == 1:
                return path + [name, dep]
            if dep not in state and (cycle := visit(dep, path + [name])):
                return cycle
        state[name] = 2
        return None

    for name in sorted(edges):
        if name not in state:
            cycle = visit(name, [])
            assert cycle is None, " -> ".join(cycle[cycle.index(cycle[-1]) :])
