"""Materials: elastic constants, density and an allowable stress; the effective modulus E*.

SI units throughout: E and allowable stress in Pa, density in kg/m^3.

The allowable stress σ_a is the working stress that the contact stress limit of FORMULAS §6 is
compared with (τ_max = 0.31 p_max ≤ γ σ_a). Unless a line says otherwise it is the tensile yield
strength divided by a safety factor of 1.5; for plain steel it is the paper's own value.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from .errors import InvalidMaterial

__all__ = ["Material", "MATERIALS", "get_material", "parse_material", "effective_modulus"]


@dataclass(frozen=True)
class Material:
    """An isotropic linear-elastic material.

    Attributes
    ----------
    E : float, Pa            Young's modulus.
    nu : float, 1            Poisson's ratio, in (-1, 0.5).
    density : float, kg/m^3  Mass density (for mass properties of the part).
    allowable_stress : float, Pa  Working stress σ_a for the contact stress limit.
    name : str               Display name.
    """

    E: float
    nu: float
    density: float = float("nan")
    allowable_stress: float = float("nan")
    name: str = "custom"

    def __post_init__(self):
        for field, value in (("E", self.E), ("nu", self.nu)):
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InvalidMaterial(f"material {self.name!r}: {field} must be a finite number, "
                                      f"got {value!r}")
        if self.E <= 0:
            raise InvalidMaterial(f"material {self.name!r}: E must be > 0 Pa, got {self.E!r}")
        if not -1.0 < self.nu < 0.5:
            raise InvalidMaterial(f"material {self.name!r}: nu must be in (-1, 0.5), "
                                  f"got {self.nu!r}")
        for field in ("density", "allowable_stress"):
            value = getattr(self, field)
            if not isinstance(value, (int, float)) or math.isinf(value) or (
                    math.isfinite(value) and value <= 0):
                raise InvalidMaterial(f"material {self.name!r}: {field} must be a positive number, "
                                      f"got {value!r}")

    @property
    def compliance(self) -> float:
        """(1 − ν²)/E, 1/Pa: one body's share of 1/E* (FORMULAS §6)."""
        return (1.0 - self.nu**2) / self.E


MATERIALS: dict[str, Material] = {
    # Steel as in the paper's examples (Lin, Burdick & Rimon, Sec. 6): E = 207 GPa, nu = 0.3,
    # sigma_a = 140 MPa. Density of carbon steel, 7850 kg/m^3 (ASM Handbook Vol. 1).
    "steel": Material(207e9, 0.30, 7850.0, 140e6, "steel"),
    # AISI 304 annealed (ASM Handbook Vol. 1; MatWeb): E = 193 GPa, nu = 0.29, 8000 kg/m^3,
    # yield 215 MPa -> sigma_a = 215/1.5.
    "stainless-steel": Material(193e9, 0.29, 8000.0, 215e6 / 1.5, "stainless-steel"),
    # 6061-T6 (ASM Aerospace Specification Metals / MatWeb): E = 68.9 GPa, nu = 0.33,
    # 2700 kg/m^3, yield 276 MPa -> sigma_a = 276/1.5.
    "aluminium-6061": Material(68.9e9, 0.33, 2700.0, 276e6 / 1.5, "aluminium-6061"),
    # Ti-6Al-4V grade 5 annealed (ASM Aerospace Specification Metals): E = 113.8 GPa,
    # nu = 0.342, 4430 kg/m^3, yield 880 MPa -> sigma_a = 880/1.5.
    "titanium-ti6al4v": Material(113.8e9, 0.342, 4430.0, 880e6 / 1.5, "titanium-ti6al4v"),
    # Free-cutting brass C36000, half hard (Copper Development Association data sheet):
    # E = 97 GPa, nu = 0.31, 8500 kg/m^3, yield 310 MPa -> sigma_a = 310/1.5.
    "brass": Material(97e9, 0.31, 8500.0, 310e6 / 1.5, "brass"),
    # POM acetal homopolymer, DuPont Delrin 100 data sheet: E = 3.1 GPa, nu = 0.35,
    # 1420 kg/m^3, yield 71 MPa -> sigma_a = 71/1.5.
    "pom": Material(3.1e9, 0.35, 1420.0, 71e6 / 1.5, "pom"),
}

_ALIASES = {
    "stainless": "stainless-steel", "ss304": "stainless-steel", "aisi304": "stainless-steel",
    "aluminium": "aluminium-6061", "aluminum": "aluminium-6061", "aluminum-6061": "aluminium-6061",
    "aluminium-6061-t6": "aluminium-6061", "aluminum-6061-t6": "aluminium-6061",
    "al6061": "aluminium-6061", "6061-t6": "aluminium-6061",
    "titanium": "titanium-ti6al4v", "ti6al4v": "titanium-ti6al4v", "ti-6al-4v": "titanium-ti6al4v",
    "acetal": "pom", "delrin": "pom",
}

_SPEC_KEYS = {"e": "E", "nu": "nu", "density": "density", "rho": "density",
              "allowable": "allowable_stress", "allowable_stress": "allowable_stress",
              "sigma_a": "allowable_stress"}


def get_material(name: str) -> Material:
    """Look a named material up, case-insensitively (spaces and underscores count as '-')."""
    if not isinstance(name, str):
        raise InvalidMaterial(f"material name must be a string, got {name!r}")
    key = re.sub(r"[\s_]+", "-", name.strip().lower())
    key = _ALIASES.get(key, key)
    if key not in MATERIALS:
        raise InvalidMaterial(f"unknown material {name!r}; known: {', '.join(MATERIALS)}, or a "
                              "spec like E=207e9,nu=0.3,density=7850,allowable=140e6")
    return MATERIALS[key]


def parse_material(spec) -> Material:
    """A Material from a name, a ``E=..,nu=..,density=..,allowable=..`` spec, a dict or a Material.

    Dict keys follow the grasp format: ``material`` (a name) or ``E``, ``nu``, ``density``,
    ``allowable_stress``.
    """
    if isinstance(spec, Material):
        return spec
    if isinstance(spec, dict):
        if "material" in spec:
            return get_material(spec["material"])
        missing = [k for k in ("E", "nu") if k not in spec]
        if missing:
            raise InvalidMaterial(f"material needs 'material' (a name) or 'E' and 'nu'; "
                                  f"missing {', '.join(missing)}")
        kwargs = {}
        for key in ("E", "nu", "density", "allowable_stress"):
            if key in spec:
                value = spec[key]
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise InvalidMaterial(f"material field {key!r} must be a number, got {value!r}")
                kwargs[key] = float(value)
        return Material(name="custom", **kwargs)
    if isinstance(spec, str) and "=" in spec:
        kwargs = {}
        for part in spec.split(","):
            if not part.strip():
                continue
            key, sep, value = part.partition("=")
            field = _SPEC_KEYS.get(key.strip().lower())
            if not sep or field is None:
                raise InvalidMaterial(f"material spec {spec!r}: cannot read {part.strip()!r}; "
                                      "expected keys E, nu, density, allowable")
            try:
                kwargs[field] = float(value)
            except ValueError:
                raise InvalidMaterial(f"material spec {spec!r}: {key.strip()} must be a number, "
                                      f"got {value.strip()!r}") from None
        missing = [k for k in ("E", "nu") if k not in kwargs]
        if missing:
            raise InvalidMaterial(f"material spec {spec!r}: missing {', '.join(missing)}")
        return Material(name="custom", **kwargs)
    return get_material(spec)


def effective_modulus(a: Material, b: Material) -> float:
    """E* of a pair, Pa: 1/E* = (1 − ν_A²)/E_A + (1 − ν_B²)/E_B (FORMULAS §6)."""
    return 1.0 / (a.compliance + b.compliance)
