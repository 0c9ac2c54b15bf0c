"""The package's layout: imports follow the data flow, with no circle and no private name used across modules.

Every import in the package, at the top of a module or inside a function, is
read from the source (nothing is imported), so a deferred import counts too.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "hte_sweep"

# The stages in the order of the data flow (config -> study -> cases -> kernels -> results -> store
# -> sweep -> analysis -> outputs); a module may import its own stage and earlier ones only. The
# store knows nothing of the sweep that fills it. The engine works
# on arrays and systems and comes first: the study checks its inputs against the engine's registries.
LAYERS = ("errors", "engine", "study", "results", "store", "sweep", "analysis", "outputs", "front", "cli")
FRONT_DOORS = {"inprocess", "tracing", "accessor"}  # simulate(), trace() and ds.hte: the doors of this process
MAX_TOP_MODULES = 6


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports(name: str, path: Path, known) -> set[str]:
    """The package's modules that ``name`` imports (a name imported from a package counts as its
    submodule where there is one)."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "hte_sweep"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if source.split(".")[0] != "hte_sweep":
                continue
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                found.add(sub if sub in known else source)
    return found - {name}


def layer(name: str) -> int:
    parts = name.split(".")
    if len(parts) == 1:
        return len(LAYERS)  # the package itself: its lazy public names
    top = parts[1]
    return LAYERS.index("front") if top in FRONT_DOORS else LAYERS.index(top)


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    known = modules()
    return {name: imports(name, path, known) for name, path in known.items()}


def test_at_most_six_modules_at_the_top():
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(top) <= MAX_TOP_MODULES, top


def test_every_module_belongs_to_a_stage(graph):
    for name in graph:
        layer(name)  # ValueError for a module of no stage


def test_no_import_runs_back_up_the_stages(graph):
    upward = []
    for name, targets in graph.items():
        for target in targets:
            if target == "hte_sweep":
                continue  # ``from hte_sweep import __version__``: the package's metadata
            if layer(target) > layer(name):
                upward.append(f"{name} -> {target}")
    assert not upward, "\n".join(sorted(upward))


def test_no_import_circle(graph):
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for target in sorted(graph.get(node, ())):
            if target == "hte_sweep":
                continue
            if state.get(target) == 1:
                raise AssertionError("import circle: " + " -> ".join(stack[stack.index(target) :] + [target]))
            if target not in state:
                visit(target)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)


def test_no_private_name_is_used_across_modules():
    known = modules()
    crossing = []

    def private(attr: str) -> bool:
        return attr.startswith("_") and not attr.startswith("__")

    for name, path in known.items():
        tree = ast.parse(path.read_text())
        aliases = set()  # names bound to the package's modules: ``from hte_sweep.x import y as z``
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("hte_sweep"):
                crossing += [f"{name}: {node.module}.{a.name}" for a in node.names if private(a.name)]
                aliases |= {a.asname or a.name for a in node.names if f"{node.module}.{a.name}" in known}
            elif isinstance(node, ast.Import):
                aliases |= {a.asname for a in node.names if a.asname and a.name in known}
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
                and private(node.attr)
            ):
                crossing.append(f"{name}: {node.value.id}.{node.attr}")
    assert not crossing, "\n".join(crossing)
