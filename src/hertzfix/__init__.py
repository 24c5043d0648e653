"""hertzfix: stiffness of parts held by frictionless Hertzian contacts, and fixture planning.

The front door::

    import hertzfix as hf
    a = hf.analyze(hf.load_grasp("examples/grasps/block_321.json"))
    p = hf.plan("examples/parts/l_bracket.stl", contacts=7, tip_radius=10, units="mm")
    p.save("plan/")

The core (this package: mechanics, preload programs, geometry, formats) never imports the
planners. ``hf.plan`` and ``hf.Plan`` live in the application layer :mod:`hertzfix.app`.
Every name below is resolved on first use (PEP 562): ``import hertzfix`` costs nothing (the
command line starts fast), and it does not import :mod:`hertzfix.planners` until ``hf.plan`` is
used. The theory every function cites is in ``docs/theory.md``; the file formats in
``docs/formats.md``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from hertzfix import _aliases

__version__ = "0.1.0"

# the module paths of release 0.1 (hertzfix.hertz, hertzfix.part, ...) as deprecated
# aliases of their new homes, for one release (_aliases.py)
_aliases.install()

#: Public name -> the module that defines it (imported on first access).
_EXPORTS = {
    "HertzfixError": "hertzfix.errors",
    "Analysis": "hertzfix.mechanics.grasp", "Finger": "hertzfix.mechanics.grasp",
    "Grasp": "hertzfix.mechanics.grasp",
    "analyze": "hertzfix.mechanics.grasp",
    "load_grasp": "hertzfix.mechanics.formats",
    "MATERIALS": "hertzfix.materials", "Material": "hertzfix.materials",
    "get_material": "hertzfix.materials", "parse_material": "hertzfix.materials",
    "Part": "hertzfix.geometry.part", "load_part": "hertzfix.geometry.part",
    "part_from_trimesh": "hertzfix.geometry.part",
    # the application layer (imports the planners)
    "Plan": "hertzfix.app.python_api", "plan": "hertzfix.app.python_api",
}

__all__ = [
    "MATERIALS", "Analysis", "Finger", "Grasp", "HertzfixError", "Material", "Part", "Plan",
    "analyze", "get_material", "load_grasp", "load_part", "parse_material", "part_from_trimesh",
    "plan", "__version__",
]

if TYPE_CHECKING:          # for type checkers and IDEs; at run time __getattr__ serves these
    from hertzfix.app.python_api import Plan as Plan
    from hertzfix.app.python_api import plan as plan
    from hertzfix.errors import HertzfixError as HertzfixError
    from hertzfix.geometry.part import Part as Part
    from hertzfix.geometry.part import load_part as load_part
    from hertzfix.geometry.part import part_from_trimesh as part_from_trimesh
    from hertzfix.materials import MATERIALS as MATERIALS
    from hertzfix.materials import Material as Material
    from hertzfix.materials import get_material as get_material
    from hertzfix.materials import parse_material as parse_material
    from hertzfix.mechanics.formats import load_grasp as load_grasp
    from hertzfix.mechanics.grasp import Analysis as Analysis
    from hertzfix.mechanics.grasp import Finger as Finger
    from hertzfix.mechanics.grasp import Grasp as Grasp
    from hertzfix.mechanics.grasp import analyze as analyze


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'hertzfix' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value          # later lookups skip __getattr__
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
