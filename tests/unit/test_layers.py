"""Layering: the pure core imports nothing that touches files, the terminal or the CLI."""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[2] / "occfuse"
FORBIDDEN = {
    "click",
    "mcap",
    "rosbags",
    "yaml",
    "rich",
    "occfuse.io",
    "occfuse.cli",
    "occfuse.sim",
    "occfuse.pipeline",
    "occfuse.config",
    "cv2.imwrite",
    "builtins",
}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_core_imports_no_io() -> None:
    offenders = []
    for path in sorted((PKG / "core").rglob("*.py")):
        for name in _imports(path):
            if any(name == f or name.startswith(f + ".") for f in FORBIDDEN):
                offenders.append(f"{path.relative_to(PKG)} imports {name}")
    assert not offenders, offenders


def test_core_never_opens_files() -> None:
    for path in sorted((PKG / "core").rglob("*.py")):
        tree = ast.parse(path.read_text())
        calls = [
            n.func.id
            for n in ast.walk(tree)
            if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
        ]
        assert "open" not in calls and "print" not in calls, path
