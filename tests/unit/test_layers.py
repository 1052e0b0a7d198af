"""The package contract: which layer may import which, no import cycles, a pure core.

Every import counts, those inside functions too (only ``if TYPE_CHECKING:`` blocks, which never
run, are left out). The layers, from the top: ``cli`` -> ``pipeline`` -> ``stages`` -> ``sim``
-> ``io`` -> ``core`` -> ``base`` (``errors``, ``types``, ``config``, ``imaging``, the package's
``__init__``); ``__main__`` only starts the CLI.
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[2] / "occfuse"

ALLOWED: dict[str, set[str]] = {
    "entry": {"cli"},
    "cli": {"cli", "pipeline", "stages", "io", "core", "base"},
    "pipeline": {"pipeline", "stages", "io", "core", "base"},
    "stages": {"stages", "sim", "io", "core", "base"},
    "sim": {"sim", "io", "core", "base"},
    "io": {"io", "core", "base"},
    "core": {"core", "base"},
    "base": {"base"},
}
"""Layer -> the layers its modules may import."""

CORE_FORBIDDEN = {"click", "mcap", "rosbags", "yaml", "rich", "builtins", "cv2.imwrite"}


def _modules() -> dict[str, Path]:
    mods = {}
    for path in sorted(PKG.rglob("*.py")):
        parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        mods[".".join(parts)] = path
    return mods


MODULES = _modules()


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(path: Path, module: str) -> set[str]:
    """Every module ``path`` imports (absolute names), wherever in the file."""
    names: set[str] = set()
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            for alias in node.names:  # ``from occfuse.stages import plan`` imports a module
                sub = f"{base}.{alias.name}"
                names.add(sub if sub in MODULES else base)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text()))
    return names


def _layer(module: str) -> str:
    parts = module.split(".")
    if module == "occfuse.__main__":
        return "entry"
    if len(parts) > 1 and parts[1] in ALLOWED and MODULES[module].parent != PKG:
        return parts[1]
    return "base"


GRAPH = {
    mod: {n for n in _imports(path, mod) if n in MODULES and n != mod}
    for mod, path in MODULES.items()
}


def test_the_layer_table_has_no_cycle() -> None:
    order: list[str] = []
    seen: set[str] = set()

    def down(layer: str, trail: tuple[str, ...]) -> None:
        assert layer not in trail, f"layer cycle {' -> '.join((*trail, layer))}"
        if layer in seen:
            return
        for lower in ALLOWED[layer] - {layer}:
            down(lower, (*trail, layer))
        seen.add(layer)
        order.append(layer)

    for layer in ALLOWED:
        down(layer, ())
    assert set(order) == set(ALLOWED)


def test_every_module_has_a_layer() -> None:
    assert {_layer(m) for m in MODULES} <= set(ALLOWED)
    assert _layer("occfuse.stages.fuse") == "stages" and _layer("occfuse.errors") == "base"
    assert _layer("occfuse.core.sensors.camera.model") == "core"


def test_imports_follow_the_layers() -> None:
    offenders = [
        f"{mod} ({_layer(mod)}) imports {dep} ({_layer(dep)})"
        for mod, deps in GRAPH.items()
        for dep in sorted(deps)
        if _layer(dep) not in ALLOWED[_layer(mod)]
    ]
    assert not offenders, offenders


def test_no_import_cycles() -> None:
    """Tarjan's strongly connected components of the module graph: all of size one."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in GRAPH:
        if v not in index:
            connect(v)
    assert not cycles, cycles


def test_the_cycle_check_finds_a_cycle() -> None:
    """The checks above can fail: a made-up module graph with a cycle is caught."""
    global GRAPH
    saved = GRAPH
    GRAPH = {**saved, "occfuse.errors": {"occfuse.types"}, "occfuse.types": {"occfuse.errors"}}
    try:
        try:
            test_no_import_cycles()
        except AssertionError as err:
            assert "occfuse.errors" in str(err)
        else:
            raise AssertionError("a cycle went unnoticed")
    finally:
        GRAPH = saved


def test_core_imports_no_io() -> None:
    offenders = []
    for mod, path in MODULES.items():
        if _layer(mod) != "core":
            continue
        for name in _imports(path, mod):
            if any(name == f or name.startswith(f + ".") for f in CORE_FORBIDDEN):
                offenders.append(f"{mod} imports {name}")
    assert not offenders, offenders


def test_core_never_opens_files() -> None:
    for mod, path in MODULES.items():
        if _layer(mod) != "core":
            continue
        tree = ast.parse(path.read_text())
        calls = [
            n.func.id
            for n in ast.walk(tree)
            if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
        ]
        assert "open" not in calls and "print" not in calls, path
