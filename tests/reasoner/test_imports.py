"""The reasoner is a library: nothing in ``reasoner/`` imports the application (``kbs``)."""

from __future__ import annotations

import ast
from pathlib import Path

import reasoner

PACKAGE = Path(reasoner.__file__).parent


def _imported_modules(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every absolute import in a file, function-level ones included."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
    return out


def test_reasoner_imports_nothing_of_kbs() -> None:
    files = sorted(PACKAGE.glob("*.py"))
    assert len(files) > 5
    bad = [
        f"{path.name}:{line}: {module}"
        for path in files
        for line, module in _imported_modules(path)
        if module == "kbs" or module.startswith("kbs.")
    ]
    assert bad == []
