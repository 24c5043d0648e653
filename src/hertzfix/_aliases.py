"""The module paths of release 0.1, kept for one release as deprecated aliases.

Issue 27 moved the core's modules into ``contact/`` (contact laws), ``geometry/`` (mesh and
B-rep to contact geometry) and ``mechanics/`` (the held part); docs/architecture.md gives the
map. ``import hertzfix.part`` (or ``from hertzfix.hertz import point_force``) still works: it
returns the module at its new path and warns once (``DeprecationWarning``). The finder is
installed by ``hertzfix/__init__.py``; it only answers for the names below.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

#: old module path -> new module path
OLD_TO_NEW: dict[str, str] = {
    "hertzfix.batch": "hertzfix.mechanics.batch",
    "hertzfix.brep": "hertzfix.geometry.brep",
    "hertzfix.curvature": "hertzfix.geometry.curvature",
    "hertzfix.formats": "hertzfix.mechanics.formats",
    "hertzfix.formats.analysis": "hertzfix.mechanics.formats.analysis",
    "hertzfix.formats.grasp": "hertzfix.mechanics.formats.grasp",
    "hertzfix.frames": "hertzfix.mechanics.frames",
    "hertzfix.grasp": "hertzfix.mechanics.grasp",
    "hertzfix.grasp.analysis": "hertzfix.mechanics.grasp.analysis",
    "hertzfix.grasp.model": "hertzfix.mechanics.grasp.model",
    "hertzfix.grasp.motions": "hertzfix.mechanics.grasp.motions",
    "hertzfix.hertz": "hertzfix.contact",
    "hertzfix.hertz._validate": "hertzfix.contact._validate",
    "hertzfix.hertz.ellipse": "hertzfix.contact.ellipse",
    "hertzfix.hertz.line": "hertzfix.contact.line",
    "hertzfix.hertz.linear": "hertzfix.contact.linear",
    "hertzfix.hertz.point": "hertzfix.contact.point",
    "hertzfix.hertz.table": "hertzfix.contact.table",
    "hertzfix.hertz.validity": "hertzfix.contact.validity",
    "hertzfix.limits": "hertzfix.contact.limits",
    "hertzfix.loads": "hertzfix.mechanics.loads",
    "hertzfix.locating": "hertzfix.mechanics.locating",
    "hertzfix.mesh": "hertzfix.geometry.mesh",
    "hertzfix.mesh.distance": "hertzfix.geometry.mesh.distance",
    "hertzfix.mesh.repair": "hertzfix.geometry.mesh.repair",
    "hertzfix.paper": "hertzfix.mechanics.paper",
    "hertzfix.part": "hertzfix.geometry.part",
    "hertzfix.preload": "hertzfix.mechanics.preload",
    "hertzfix.preload.feasibility": "hertzfix.mechanics.preload.feasibility",
    "hertzfix.preload.nearest": "hertzfix.mechanics.preload.nearest",
    "hertzfix.preload.program": "hertzfix.mechanics.preload.program",
    "hertzfix.preload.solver": "hertzfix.mechanics.preload.solver",
    "hertzfix.preload.wrench": "hertzfix.mechanics.preload.wrench",
    "hertzfix.quality": "hertzfix.mechanics.quality",
    "hertzfix.reach": "hertzfix.geometry.reach",
    "hertzfix.recognize": "hertzfix.geometry.recognize",
    "hertzfix.regions": "hertzfix.geometry.regions",
    "hertzfix.spin": "hertzfix.geometry.spin",
    "hertzfix.step": "hertzfix.geometry.step",
    "hertzfix.stiffness": "hertzfix.mechanics.stiffness",
    "hertzfix.subsurface": "hertzfix.contact.subsurface",
    "hertzfix.surface": "hertzfix.geometry.surface",
}


class _AliasLoader(importlib.abc.Loader):
    """Returns the module at its new path. The import system stamps the alias's spec on the
    module it is given; exec_module puts the module's own spec back, so that the module keeps
    its one identity (name, spec, file) under both paths."""

    def __init__(self, new: str):
        self.new = new
        self.spec = None

    def create_module(self, spec):
        module = importlib.import_module(self.new)
        self.spec = module.__spec__
        return module

    def exec_module(self, module):
        module.__spec__ = self.spec


class AliasFinder(importlib.abc.MetaPathFinder):
    """Finds the old module paths of :data:`OLD_TO_NEW` and returns the new modules."""

    def find_spec(self, fullname, path=None, target=None):
        new = OLD_TO_NEW.get(fullname)
        if new is None:
            return None
        warnings.warn(f"{fullname} is now {new}; the old path goes in the next release",
                      DeprecationWarning, stacklevel=2)
        return importlib.util.spec_from_loader(fullname, _AliasLoader(new),
                                               is_package=new in _PACKAGES)


_PACKAGES = {"hertzfix.contact", "hertzfix.geometry.mesh", "hertzfix.mechanics.grasp",
             "hertzfix.mechanics.loads",
             "hertzfix.mechanics.preload", "hertzfix.mechanics.formats"}


def install() -> None:
    """Put the finder first on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, AliasFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, AliasFinder())   # before the path finder: a submodule of
        # an old package path (hertzfix.mesh.repair) must not load a second copy
