"""Materials: elastic constants, density and yield strength; the effective modulus E*.

SI units throughout: E and yield strength in Pa, density in kg/m^3.

The yield strength σY is the stress at which the material first yields (0.2 % offset, in
compression for the hardened steels and carbide, where that is the figure their makers rate).
A contact's stress limit is first yield in either body, each with its own ν and σY, divided by
a safety factor (docs/theory.md §6b; :mod:`hertzfix.contact.subsurface`). The paper's own rule (an
"allowable stress" of 140 MPa compared with 0.31 p_max) lives in :mod:`hertzfix.mechanics.paper`
only.

``steel`` is a structural steel (S355), not a hardened tip: for locator and finger tips use
``bearing-steel`` (AISI 52100, 60 HRC), ``tool-steel`` (D2, 60 HRC) or ``carbide``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from hertzfix.errors import InvalidMaterial

__all__ = ["Material", "MATERIALS", "NOTES", "get_material", "parse_material",
           "effective_modulus", "material_table"]


@dataclass(frozen=True)
class Material:
    """An isotropic linear-elastic material.

    Attributes
    ----------
    E : float, Pa                 Young's modulus.
    nu : float, 1                 Poisson's ratio, in (-1, 0.5).
    density : float, kg/m^3       Mass density (for mass properties of the part); NaN: unknown.
    yield_strength : float, Pa    First-yield stress σY; NaN: unknown (no stress limit).
    name : str                    Display name.
    """

    E: float
    nu: float
    density: float = float("nan")
    yield_strength: float = float("nan")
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
        for field in ("density", "yield_strength"):
            value = getattr(self, field)
            if not isinstance(value, (int, float)) or math.isinf(value) or (
                    math.isfinite(value) and value <= 0):
                raise InvalidMaterial(f"material {self.name!r}: {field} must be a positive number, "
                                      f"got {value!r}")

    def to_dict(self) -> dict:
        """The material as the grasp format writes it (read back by :func:`parse_material`).

        Returns
        -------
        dict
            ``{"material": name}`` for a named material; else ``E`` (Pa) and ``nu`` with
            ``density`` (kg/m^3) and ``yield_strength`` (Pa) where they are known.
        """
        if self.name != "custom":
            return {"material": self.name}
        out = {"E": self.E, "nu": self.nu}
        if math.isfinite(self.density):
            out["density"] = self.density
        if math.isfinite(self.yield_strength):
            out["yield_strength"] = self.yield_strength
        return out

    @property
    def compliance(self) -> float:
        """(1 − ν²)/E, 1/Pa: one body's share of 1/E* (docs/theory.md §6)."""
        return (1.0 - self.nu**2) / self.E


MATERIALS: dict[str, Material] = {
    # Structural steel EN 10025-2 S355 (t <= 16 mm): minimum yield 355 MPa; E = 207 GPa,
    # nu = 0.30, 7850 kg/m^3 (carbon steels, ASM Handbook Vol. 1; the paper's E). Not a
    # hardened tip: use bearing-steel.
    "steel": Material(207e9, 0.30, 7850.0, 355e6, "steel"),
    # AISI 1045, cold drawn (ASM Handbook Vol. 1; MatWeb): yield 530 MPa, E = 205 GPa,
    # nu = 0.29, 7870 kg/m^3.
    "steel-1045": Material(205e9, 0.29, 7870.0, 530e6, "steel-1045"),
    # AISI 304 annealed (ASTM A240 minimum 205 MPa; typical 215 MPa, ASM Handbook Vol. 1):
    # yield 215 MPa, E = 193 GPa, nu = 0.29, 8000 kg/m^3.
    "stainless-steel": Material(193e9, 0.29, 8000.0, 215e6, "stainless-steel"),
    # 6061-T6 (ASM Aerospace Specification Metals; Aluminum Association): yield 276 MPa,
    # E = 68.9 GPa, nu = 0.33, 2700 kg/m^3.
    "aluminium-6061": Material(68.9e9, 0.33, 2700.0, 276e6, "aluminium-6061"),
    # 7075-T6 (ASM Aerospace Specification Metals): yield 503 MPa, E = 71.7 GPa, nu = 0.33,
    # 2810 kg/m^3.
    "aluminium-7075": Material(71.7e9, 0.33, 2810.0, 503e6, "aluminium-7075"),
    # Ti-6Al-4V grade 5 annealed (ASM Aerospace Specification Metals): yield 880 MPa,
    # E = 113.8 GPa, nu = 0.342, 4430 kg/m^3.
    "titanium-ti6al4v": Material(113.8e9, 0.342, 4430.0, 880e6, "titanium-ti6al4v"),
    # Free-cutting brass C36000, half-hard rod (temper H02; Copper Development Association
    # data sheet): yield 310 MPa (annealed O61: 124 MPa; the temper matters by 2.5x),
    # E = 97 GPa, nu = 0.31, 8500 kg/m^3.
    "brass": Material(97e9, 0.31, 8500.0, 310e6, "brass"),
    # POM acetal homopolymer, DuPont Delrin 100 data sheet (ISO 527, 23 °C): yield 71 MPa,
    # E = 3.1 GPa, nu = 0.35, 1420 kg/m^3. POM creeps: under a sustained preload its apparent
    # modulus halves within ~1000 h (Delrin design guide, creep modulus curves).
    "pom": Material(3.1e9, 0.35, 1420.0, 71e6, "pom"),
    # Ductile (nodular) cast iron ASTM A536 grade 65-45-12: yield 310 MPa (45 ksi),
    # E = 169 GPa, nu = 0.29, 7100 kg/m^3 (ASM Handbook Vol. 1, ductile iron).
    "cast-iron": Material(169e9, 0.29, 7100.0, 310e6, "cast-iron"),
    # Bearing steel AISI 52100 through-hardened to 60 HRC: compressive yield ~2.0 GPa, E = 210
    # GPa, nu = 0.30, 7810 kg/m^3 (ASM Handbook Vol. 1; Harris & Kotzalas, Rolling Bearing
    # Analysis). First yield at p0 = 1.6 σY = 3.3 GPa is consistent with ISO 76's static rating
    # p0 = 4.2 GPa for a permanent set of 1e-4 D.
    "bearing-steel": Material(210e9, 0.30, 7810.0, 2.0e9, "bearing-steel"),
    # Tool steel AISI D2 hardened and tempered to 60 HRC: compressive yield ~2.2 GPa,
    # E = 210 GPa, nu = 0.29, 7700 kg/m^3 (ASM Handbook Vol. 1, tool steels; makers' data).
    "tool-steel": Material(210e9, 0.29, 7700.0, 2.2e9, "tool-steel"),
    # Cemented carbide WC-6Co: E = 630 GPa, nu = 0.22, 14900 kg/m^3; carbide does not yield
    # plastically: 4.0 GPa is its compressive elastic (proportional) limit, below the
    # compressive strength of ~5.4 GPa (ASM Handbook Vol. 2; makers' grade data). Brittle:
    # take a larger safety factor.
    "carbide": Material(630e9, 0.22, 14900.0, 4.0e9, "carbide"),
}

#: One line per material for ``--help``, the README and the docs.
NOTES = {
    "steel": "structural steel S355 (not a hardened tip; use bearing-steel for tips)",
    "steel-1045": "AISI 1045 cold drawn",
    "stainless-steel": "AISI 304 annealed",
    "aluminium-6061": "6061-T6",
    "aluminium-7075": "7075-T6",
    "titanium-ti6al4v": "Ti-6Al-4V grade 5 annealed",
    "brass": "C36000 half hard (H02); annealed is 124 MPa",
    "pom": "acetal (Delrin 100); creeps: modulus halves within ~1000 h under preload",
    "cast-iron": "ductile iron ASTM A536 65-45-12",
    "bearing-steel": "AISI 52100, 60 HRC: locator and finger tips",
    "tool-steel": "AISI D2, 60 HRC",
    "carbide": "WC-6Co; brittle, elastic limit in compression",
}

_ALIASES = {
    "stainless": "stainless-steel", "ss304": "stainless-steel", "aisi304": "stainless-steel",
    "structural-steel": "steel", "s355": "steel",
    "1045": "steel-1045", "aisi1045": "steel-1045",
    "aluminium": "aluminium-6061", "aluminum": "aluminium-6061", "aluminum-6061": "aluminium-6061",
    "aluminium-6061-t6": "aluminium-6061", "aluminum-6061-t6": "aluminium-6061",
    "al6061": "aluminium-6061", "6061-t6": "aluminium-6061",
    "aluminum-7075": "aluminium-7075", "aluminium-7075-t6": "aluminium-7075",
    "aluminum-7075-t6": "aluminium-7075", "al7075": "aluminium-7075", "7075-t6": "aluminium-7075",
    "titanium": "titanium-ti6al4v", "ti6al4v": "titanium-ti6al4v", "ti-6al-4v": "titanium-ti6al4v",
    "acetal": "pom", "delrin": "pom",
    "ductile-iron": "cast-iron", "cast-iron-a536": "cast-iron",
    "52100": "bearing-steel", "aisi52100": "bearing-steel",
    "d2": "tool-steel", "tool-steel-d2": "tool-steel",
    "tungsten-carbide": "carbide", "wc-co": "carbide",
}

_SPEC_KEYS = {"e": "E", "nu": "nu", "density": "density", "rho": "density",
              "yield": "yield_strength", "yield_strength": "yield_strength",
              "sigma_y": "yield_strength"}

#: Keys of the first format, refused with a message saying what to give instead.
_OLD_KEYS = ("allowable", "allowable_stress", "sigma_a")
_OLD_MESSAGE = ("'{key}' (an allowable stress) is no longer used: give the material's yield "
                "strength instead ({new}, Pa); the safety factor is --safety-factor")


def get_material(name: str) -> Material:
    """Look a named material up, case-insensitively (spaces and underscores count as '-').

    Parameters
    ----------
    name : str
        A name of :data:`MATERIALS` or an alias (e.g. "aluminium", "52100").

    Returns
    -------
    Material

    Raises
    ------
    InvalidMaterial
        Unknown name, listing the known ones.
    """
    if not isinstance(name, str):
        raise InvalidMaterial(f"material name must be a string, got {name!r}")
    key = re.sub(r"[\s_]+", "-", name.strip().lower())
    key = _ALIASES.get(key, key)
    if key not in MATERIALS:
        raise InvalidMaterial(f"unknown material {name!r}; known: {', '.join(MATERIALS)}, or a "
                              "spec like E=207e9,nu=0.3,density=7850,yield=355e6")
    return MATERIALS[key]


def parse_material(spec) -> Material:
    """A Material from a name, an ``E=..,nu=..,density=..,yield=..`` spec, a dict or a Material.

    Parameters
    ----------
    spec : str, dict or Material
        Dict keys follow the grasp format: ``material`` (a name) or ``E`` (Pa), ``nu``,
        ``density`` (kg/m^3), ``yield_strength`` (Pa). The old ``allowable``/``allowable_stress``
        are refused with a message saying what to give instead.

    Returns
    -------
    Material

    Raises
    ------
    InvalidMaterial
        One line naming the field or spec part that is wrong.
    """
    if isinstance(spec, Material):
        return spec
    if isinstance(spec, dict):
        for key in _OLD_KEYS:
            if key in spec:
                raise InvalidMaterial(_OLD_MESSAGE.format(key=key, new="'yield_strength'"))
        if "material" in spec:
            return get_material(spec["material"])
        missing = [k for k in ("E", "nu") if k not in spec]
        if missing:
            raise InvalidMaterial(f"material needs 'material' (a name) or 'E' and 'nu'; "
                                  f"missing {', '.join(missing)}")
        kwargs = {}
        for key in ("E", "nu", "density", "yield_strength"):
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
            if key.strip().lower() in _OLD_KEYS:
                raise InvalidMaterial(f"material spec {spec!r}: "
                                      + _OLD_MESSAGE.format(key=key.strip(), new="yield=..."))
            field = _SPEC_KEYS.get(key.strip().lower())
            if not sep or field is None:
                raise InvalidMaterial(f"material spec {spec!r}: cannot read {part.strip()!r}; "
                                      "expected keys E, nu, density, yield")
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
    """E* of a pair: 1/E* = (1 − ν_A²)/E_A + (1 − ν_B²)/E_B (docs/theory.md §6).

    Parameters
    ----------
    a, b : Material

    Returns
    -------
    float, Pa
    """
    return 1.0 / (a.compliance + b.compliance)


def material_table() -> str:
    """The named materials, one line each (name, E, ν, σY, note), for ``--help`` and docs."""
    return "\n".join(f"{k:17s} E {m.E / 1e9:5.4g} GPa  nu {m.nu:.3g}  "
                     f"yield {m.yield_strength / 1e6:5.4g} MPa  {NOTES[k]}"
                     for k, m in MATERIALS.items())
