"""The layers and their one-way arrows (docs/architecture.md):

    app → planners → mechanics → contact, geometry → foundation

- the foundation (errors, tol, materials, files, processes: the modules directly in
  src/hertzfix) imports no other layer;
- contact/ (the contact laws) and geometry/ (mesh or B-rep to contact geometry) import only the
  foundation, and not each other;
- mechanics/ (the held part) imports the foundation, contact/ and geometry/;
- the planners import the core, never the application layer; app/ may import anything.

Checked on the source with ``ast``, so imports inside functions (lazy ones) count too; imports
under ``if TYPE_CHECKING:`` never run and do not count.
"""

from __future__ import annotations

import ast
import importlib
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "src" / "hertzfix"
PLANNERS = ROOT / "planners"

#: layer -> the layers it may import (besides itself)
ALLOWED = {
    "foundation": set(),
    "contact": {"foundation"},
    "geometry": {"foundation"},
    "mechanics": {"foundation", "contact", "geometry"},
    "planners": {"foundation", "contact", "geometry", "mechanics"},
    "app": {"foundation", "contact", "geometry", "mechanics", "planners"},
}
PACKAGES = ("contact", "geometry", "mechanics", "planners", "app")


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


def layer_of(module: str) -> str | None:
    """The layer of a module name; None outside hertzfix."""
    parts = module.split(".")
    if parts[0] != "hertzfix":
        return None
    if len(parts) == 1:
        return "foundation"            # the package itself (its lazy front door)
    return parts[1] if parts[1] in PACKAGES else "foundation"


def layered_files():
    out = [(p, _package_of(p, CORE, "hertzfix")) for p in sorted(CORE.rglob("*.py"))]
    out += [(p, "hertzfix.planners") for p in sorted(PLANNERS.glob("*.py"))]
    return out


def _module_of(path: Path, package: str) -> str:
    return package if path.name == "__init__.py" else f"{package}.{path.stem}"


def test_the_tree_shows_the_layers():
    names = {p.name for p in CORE.iterdir()}
    assert {"contact", "geometry", "mechanics", "app"} <= names
    assert (PLANNERS / "api.py").exists()
    # nothing but the foundation's modules directly in src/hertzfix
    loose = sorted(p.stem for p in CORE.glob("*.py"))
    assert loose == ["__init__", "_aliases", "errors", "files", "materials", "processes", "tol"]


@pytest.mark.parametrize("path,package", layered_files(),
                         ids=[str(p.relative_to(ROOT)) for p, _ in layered_files()])
def test_imports_follow_the_arrows(path, package):
    own = layer_of(_module_of(path, package))
    assert own is not None
    bad = []
    for line, mod in imported_modules(path, package):
        dep = layer_of(mod)
        if dep is not None and dep != own and dep not in ALLOWED[own]:
            bad.append((line, mod, f"{own} -> {dep}"))
    assert bad == [], f"{path.relative_to(ROOT)} breaks the arrows: {bad}"


def test_part_and_regions_do_not_import_each_other_both_ways():
    """The circle issue 27 broke: their shared data classes live in geometry/types.py."""
    g = CORE / "geometry"
    part = {m for _, m in imported_modules(g / "part.py", "hertzfix.geometry")}
    regions = {m for _, m in imported_modules(g / "regions.py", "hertzfix.geometry")}
    types = {m for _, m in imported_modules(g / "types.py", "hertzfix.geometry")}
    assert not any(m.startswith("hertzfix.geometry.part") for m in regions)
    assert not any(m.startswith(("hertzfix.geometry.part", "hertzfix.geometry.regions"))
                   for m in types)
    assert any(m.startswith("hertzfix.geometry.regions") for m in part)   # one way only


def test_the_checker_sees_lazy_and_relative_imports(tmp_path):
    """The checker itself: a relative import inside a function is found and resolved, and a
    wrong arrow (geometry importing mechanics, lazily) is caught."""
    f = tmp_path / "mod.py"
    f.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .app import x\n"
                 "def g():\n    from .planners.api import plan_part\n    import hertzfix.app.cli\n"
                 "    from hertzfix.mechanics.quality import spatial_inertia\n")
    mods = sorted(m for _, m in imported_modules(f, "hertzfix"))
    assert mods == ["hertzfix.app.cli", "hertzfix.mechanics.quality", "hertzfix.planners.api",
                    "typing"]
    assert layer_of("hertzfix.mechanics.quality") not in ALLOWED["geometry"]


OLD_PATHS = {"hertzfix.hertz": "hertzfix.contact", "hertzfix.part": "hertzfix.geometry.part",
             "hertzfix.loads": "hertzfix.mechanics.loads",
             "hertzfix.grasp.analysis": "hertzfix.mechanics.grasp.analysis",
             "hertzfix.mesh.repair": "hertzfix.geometry.mesh.repair",
             "hertzfix.limits": "hertzfix.contact.limits"}


@pytest.mark.parametrize("old,new", sorted(OLD_PATHS.items()))
def test_old_module_paths_still_work_with_a_warning(old, new):
    """Release 0.1's paths are deprecated aliases of the new modules, for one release."""
    import sys

    sys.modules.pop(old, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mod = importlib.import_module(old)
    assert mod is importlib.import_module(new)
    assert any(issubclass(w.category, DeprecationWarning) and new in str(w.message)
               for w in caught)


def test_the_public_names_still_work():
    import hertzfix as hf
    from hertzfix.hertz import point_force  # noqa: F401  (the old path, as users wrote it)

    for name in hf.__all__:
        assert getattr(hf, name) is not None


def test_an_old_path_is_the_same_module_not_a_copy():
    import sys

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        old = importlib.import_module("hertzfix.part")
    new = importlib.import_module("hertzfix.geometry.part")
    assert old is new and sys.modules["hertzfix.part"] is new
    assert new.__name__ == "hertzfix.geometry.part"
    assert new.__spec__.name == "hertzfix.geometry.part"
    assert old.Part is new.Part
