"""The one-way arrow of the layers (DESIGN: core → planners → app).

The core (every module of src/hertzfix outside app/) never imports the planners or the
application layer; the planners never import the application layer. Checked on the source with
``ast``, so imports inside functions (lazy ones) count too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "src" / "hertzfix"
PLANNERS = ROOT / "planners"


def _runtime_nodes(tree):
    """Every node except those under ``if TYPE_CHECKING:`` (type-only imports never run: the
    front door's PEP 562 names ``hf.plan``/``hf.Plan`` are declared that way)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) \
                and node.test.id == "TYPE_CHECKING":
            stack.extend(node.orelse)
            continue
        stack.extend(ast.iter_child_nodes(node))


def imported_modules(path: Path, package: str) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import statement in the file that runs."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = []
    for node in _runtime_nodes(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names = [f"{mod}.{a.name}" for a in node.names] if node.level and not node.module \
                else [mod]
            out += [(node.lineno, n) for n in names]
    return out


def _package_of(path: Path, top: Path, name: str) -> str:
    rel = path.relative_to(top).with_suffix("")
    parts = [name] + list(rel.parts[:-1])
    return ".".join(parts)


def core_files():
    return [p for p in CORE.rglob("*.py") if "app" not in p.relative_to(CORE).parts]


def test_the_tree_has_the_three_layers():
    assert (CORE / "app" / "cli.py").exists() and (PLANNERS / "api.py").exists()
    assert len(core_files()) > 20


@pytest.mark.parametrize("path", core_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_core_never_imports_planners_or_app(path):
    bad = [(line, mod) for line, mod in imported_modules(path, _package_of(path, CORE, "hertzfix"))
           if mod.startswith(("hertzfix.planners", "hertzfix.app"))]
    assert bad == [], f"{path.relative_to(ROOT)} imports the upper layers: {bad}"


@pytest.mark.parametrize("path", sorted(PLANNERS.glob("*.py")), ids=lambda p: p.name)
def test_planners_never_import_app(path):
    mods = imported_modules(path, "hertzfix.planners")
    bad = [(line, mod) for line, mod in mods if mod.startswith("hertzfix.app")]
    assert bad == [], f"planners/{path.name} imports the application layer: {bad}"


def test_the_checker_sees_lazy_and_relative_imports(tmp_path):
    """The checker itself: a relative import inside a function is found and resolved."""
    f = tmp_path / "mod.py"
    f.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .app import x\n"
                 "def g():\n    from .planners.api import plan_part\n    import hertzfix.app.cli\n")
    mods = sorted(m for _, m in imported_modules(f, "hertzfix"))
    assert mods == ["hertzfix.app.cli", "hertzfix.planners.api", "typing"]
