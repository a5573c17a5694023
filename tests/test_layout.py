"""The code's layout: imports go one way between layers, no import cycles,
the environment package stands alone, and no module is over 500 lines."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: trajopt's layers, lowest first: a module may import its own layer and lower ones
LAYERS = ("formulation", "solver", "outputs", "studies", "")
MAX_LINES = 500


def _modules(package: str) -> dict[str, Path]:
    found = {}
    for path in (ROOT / package).rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


def _imports(path: Path) -> set[str]:
    """Absolute names of the modules ``path`` imports (TYPE_CHECKING ones too)."""
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the module's package
                base = path.relative_to(ROOT).parent.parts
                base = base[: len(base) - node.level + 1]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            names.add(module)
            names.update(f"{module}.{alias.name}" for alias in node.names)
    return names


MODULES = {**_modules("trajopt"), **_modules("ollie_env"), **_modules("training")}


def _layer(module: str) -> int:
    parts = module.split(".")
    sub = parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in LAYERS) else ""
    return LAYERS.index(sub) if sub in LAYERS else len(LAYERS) - 1


def test_trajopt_imports_go_down_the_layers_only():
    wrong = []
    for name, path in MODULES.items():
        if not name.startswith("trajopt"):
            continue
        for target in _imports(path):
            if target.startswith("trajopt.") and target in MODULES:
                if _layer(target) > _layer(name):
                    wrong.append(f"{name} imports {target}")
    assert not wrong, wrong


def test_no_import_cycles():
    graph = {
        name: {t for t in _imports(path) if t in MODULES and t != name}
        for name, path in MODULES.items()
    }
    # a package's __init__ is not an edge to its modules
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in graph[node]:
            if state.get(nxt) == 1:
                pytest.fail("import cycle: " + " -> ".join([*stack, node, nxt]))
            if nxt not in state:
                visit(nxt, [*stack, node])
        state[node] = 2

    for name in graph:
        if name not in state:
            visit(name, [])


def test_the_environment_imports_nothing_from_the_optimiser_or_training():
    for name, path in MODULES.items():
        if name.startswith("ollie_env"):
            bad = [t for t in _imports(path) if t.split(".")[0] in ("trajopt", "training")]
            assert not bad, f"{name} imports {bad}"


@pytest.mark.parametrize("package", ("trajopt", "ollie_env", "training"))
def test_no_module_is_over_500_lines(package):
    long = {
        str(p.relative_to(ROOT)): n
        for p in (ROOT / package).rglob("*.py")
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert not long, long
