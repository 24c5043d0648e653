"""The catalogue of standard fixture elements: rest buttons (locators) and clamps, by name.

The packaged file ``mechanics/data/fixture_catalogue.json`` (format ``hertzfix.catalogue/1``,
SI units) holds typical catalogue values of flat and crowned rest buttons and of swing, toggle,
hydraulic and screw clamps (docs/theory.md §22: where the numbers come from; they are not a
vendor's data sheet). :func:`load_catalogue` reads and validates it (or a file of the same
format), :func:`element` returns one typed :class:`Element`, and :func:`resolve_finger` /
:func:`resolve_contact` turn a grasp file's ``"finger": {"element": "<name>"}`` into the plain
finger (and contact) JSON the ``hertzfix.grasp/1`` reader understands (docs/formats.md).

A flat face becomes the flat pad of docs/theory.md §21 (``shape`` "flat", ``radius`` =
diameter / 2, ``edge_radius``); a crowned face a sphere of the crown radius (valid while the
contact stays on the head).
"""

from __future__ import annotations

import difflib
import functools
import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from hertzfix.errors import InvalidGrasp, InvalidInput, InvalidMaterial
from hertzfix.materials import Material, parse_material

__all__ = ["CATALOGUE_FORMAT", "Element", "Catalogue", "load_catalogue", "element",
           "resolve_finger", "resolve_contact", "element_max_force"]

CATALOGUE_FORMAT = "hertzfix.catalogue/1"

KINDS = ("rest_button", "clamp")
FACES = ("flat", "crowned")
CLAMP_TYPES = ("swing", "toggle", "hydraulic", "screw")
ACTUATIONS = ("hydraulic", "pneumatic", "manual")
#: The range of a head or pad diameter (m) an element may have: 1 mm .. 100 mm.
DIAMETER_RANGE = (1e-3, 0.1)
#: The range of a crown radius (m): 1 mm .. 1 m.
CROWN_RANGE = (1e-3, 1.0)
#: The range of a clamp's maximum force (N): 1 N .. 1 MN.
FORCE_RANGE = (1.0, 1e6)
#: The range of a hardness (HRC) the file may state.
HARDNESS_RANGE = (20.0, 70.0)

_ELEMENT_FIELDS = {"name", "kind", "type", "actuation", "face", "diameter", "edge_radius",
                   "crown_radius", "material", "max_force", "actuator_stiffness", "locked",
                   "note"}


@dataclass(frozen=True)
class Element:
    """One standard fixture element (SI units).

    name : str; kind : "rest_button" (a locator) or "clamp"; face : "flat" or "crowned";
    diameter : m, the head or pad diameter; edge_radius : m or None (a flat face's rounded rim);
    crown_radius : m or None (a crowned face's sphere); material : Material, with its yield
    strength (the stress limits); hardness_hrc : HRC or None; for a clamp: type ("swing",
    "toggle", "hydraulic", "screw"), actuation ("hydraulic", "pneumatic", "manual"), max_force
    N, actuator_stiffness N/m (0: ideal force control), locked (a screw or toggle clamp locked
    after clamping); note : str.
    """

    name: str
    kind: str
    face: str
    diameter: float
    material: Material
    edge_radius: float | None = None
    crown_radius: float | None = None
    hardness_hrc: float | None = None
    type: str | None = None
    actuation: str | None = None
    max_force: float | None = None
    actuator_stiffness: float = 0.0
    locked: bool = False
    note: str = ""

    @property
    def role(self) -> str:
        """The contact role it plays: "locator" (a rest button) or "clamp"."""
        return "clamp" if self.kind == "clamp" else "locator"

    def finger_dict(self) -> dict:
        """The plain ``hertzfix.grasp/1`` finger of its face (docs/formats.md).

        Returns
        -------
        dict
            ``{"shape": "flat", "radius": D/2 m, "edge_radius": m, "material": ..}`` or
            ``{"shape": "sphere", "radius": crown radius m, "material": ..}``.
        """
        mat = self.material.to_dict()
        if self.face == "flat":
            out: dict[str, object] = {"shape": "flat", "radius": self.diameter / 2,
                                      "material": mat}
            if self.edge_radius is not None:
                out["edge_radius"] = self.edge_radius
            return out
        return {"shape": "sphere", "radius": self.crown_radius, "material": mat}


@dataclass(frozen=True)
class Catalogue:
    """The validated catalogue: ``elements`` name -> Element (in the file's order), the file's
    ``source`` statement and its path."""

    elements: dict
    source: str
    path: str

    def names(self) -> list:
        """The element names, in the file's order."""
        return list(self.elements)


def _fmt(value):
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return repr(value)


def _num(obj, key, where, lo, hi, unit, required=True):
    if key not in obj:
        if required:
            raise InvalidInput(f"{where}: missing field '{key}'")
        return None
    v = obj[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
            or not lo <= v <= hi:
        raise InvalidInput(f"{where}: {key} must be a number in [{lo:g}, {hi:g}] {unit}, got "
                           f"{_fmt(v)}")
    return float(v)


def _choice(obj, key, where, choices):
    v = obj.get(key)
    if v not in choices:
        raise InvalidInput(f"{where}: {key} must be one of {', '.join(choices)}, got {_fmt(v)}")
    return v


def _materials(data, where):
    """The file's own materials (name -> (Material, hardness)), validated."""
    out = {}
    mats = data.get("materials", {})
    if not isinstance(mats, dict):
        raise InvalidInput(f"{where}: 'materials' must be an object name -> material")
    for name, spec in mats.items():
        w = f"{where}: material '{name}'"
        if not isinstance(spec, dict):
            raise InvalidInput(f"{w} must be an object with E, nu, yield_strength")
        hard = _num(spec, "hardness_hrc", w, *HARDNESS_RANGE, "HRC", required=False)
        fields = {k: spec[k] for k in ("E", "nu", "density", "yield_strength") if k in spec}
        if "yield_strength" not in fields:
            raise InvalidInput(f"{w}: missing field 'yield_strength' (the stress limits need it)")
        try:
            m = parse_material(fields)
        except InvalidMaterial as exc:
            raise InvalidInput(f"{w}: {exc}") from None
        out[name] = (Material(m.E, m.nu, m.density, m.yield_strength, "custom"), hard)
    return out


def _material(spec, where, own):
    if isinstance(spec, str) and spec in own:
        return own[spec]
    try:
        m = parse_material(spec)
    except InvalidMaterial as exc:
        raise InvalidInput(f"{where}: {exc} (or one of the file's materials: "
                           f"{', '.join(own) or 'none'})") from None
    if not math.isfinite(m.yield_strength):
        raise InvalidInput(f"{where}: material {_fmt(spec)} has no yield strength (the stress "
                           "limits need it)")
    return m, None


def _element(obj, i, own, names):
    where = f"element {i}"
    if not isinstance(obj, dict):
        raise InvalidInput(f"{where} must be a JSON object, got {_fmt(obj)}")
    name = obj.get("name")
    if not isinstance(name, str) or not name.strip():
        raise InvalidInput(f"{where}: 'name' must be a non-empty string, got {_fmt(name)}")
    where = f"element '{name}'"
    if name.lower() in names:
        raise InvalidInput(f"{where}: the name is used by another element")
    unknown = set(obj) - _ELEMENT_FIELDS
    if unknown:
        raise InvalidInput(f"{where}: unknown field '{sorted(unknown)[0]}'")
    kind = _choice(obj, "kind", where, KINDS)
    face = _choice(obj, "face", where, FACES)
    d = _num(obj, "diameter", where, *DIAMETER_RANGE, "m")
    edge = crown = None
    if face == "flat":
        if "crown_radius" in obj:
            raise InvalidInput(f"{where}: a flat face has no crown_radius")
        edge = _num(obj, "edge_radius", where, 0.0, d / 2, "m (at most the head's radius)",
                    required=False)
    else:
        if "edge_radius" in obj:
            raise InvalidInput(f"{where}: a crowned face has no edge_radius")
        crown = _num(obj, "crown_radius", where, *CROWN_RANGE, "m")
        if crown < d / 2:
            raise InvalidInput(f"{where}: crown_radius {crown:g} m must be at least the head's "
                               f"radius {d / 2:g} m (a spherical cap on the head)")
    mat, hard = _material(obj.get("material"), f"{where}: material", own)
    note = obj.get("note", "")
    if not isinstance(note, str):
        raise InvalidInput(f"{where}: note must be a string, got {_fmt(note)}")
    common = dict(name=name, kind=kind, face=face, diameter=d, material=mat, edge_radius=edge,
                  crown_radius=crown, hardness_hrc=hard, note=note)
    clamp_fields = ("type", "actuation", "max_force", "actuator_stiffness", "locked")
    if kind == "rest_button":
        extra = [k for k in clamp_fields if k in obj]
        if extra:
            raise InvalidInput(f"{where}: '{extra[0]}' is a clamp's field (kind is "
                               "rest_button)")
        return Element(**common)
    typ = _choice(obj, "type", where, CLAMP_TYPES)
    act = _choice(obj, "actuation", where, ACTUATIONS)
    fmax = _num(obj, "max_force", where, *FORCE_RANGE, "N")
    k = _num(obj, "actuator_stiffness", where, 0.0, 1e12, "N/m", required=False) or 0.0
    locked = obj.get("locked", False)
    if not isinstance(locked, bool):
        raise InvalidInput(f"{where}: locked must be true or false, got {_fmt(locked)}")
    if locked and k > 0:
        raise InvalidInput(f"{where}: a locked clamp has no actuator_stiffness (it is a "
                           f"preloaded locator), got {k:g} N/m")
    return Element(**common, type=typ, actuation=act, max_force=fmax,
                   actuator_stiffness=k, locked=locked)


def catalogue_from_dict(data, path="<dict>") -> Catalogue:
    """Validate a ``hertzfix.catalogue/1`` object.

    Parameters
    ----------
    data : dict
        The parsed JSON, SI units.
    path : str
        Named in the errors.

    Returns
    -------
    Catalogue

    Raises
    ------
    InvalidInput
        One line naming the file, the element and the field.
    """
    where = f"fixture catalogue {path}"
    if not isinstance(data, dict):
        raise InvalidInput(f"{where} must be a JSON object, got {type(data).__name__}")
    if data.get("format") != CATALOGUE_FORMAT:
        raise InvalidInput(f"{where}: 'format' must be \"{CATALOGUE_FORMAT}\", got "
                           f"{_fmt(data.get('format'))}")
    source = data.get("source")
    if not isinstance(source, str) or not source.strip():
        raise InvalidInput(f"{where}: 'source' must say where the numbers come from")
    own = _materials(data, where)
    items = data.get("elements")
    if not isinstance(items, list) or not items:
        raise InvalidInput(f"{where}: 'elements' must be a non-empty list")
    out: dict[str, Element] = {}
    for i, obj in enumerate(items):
        try:
            e = _element(obj, i, own, {n.lower() for n in out})
        except InvalidInput as exc:
            raise InvalidInput(f"{where}: {exc}") from None
        out[e.name] = e
    return Catalogue(out, source, str(path))


@functools.lru_cache(maxsize=1)
def _packaged() -> Catalogue:
    ref = resources.files("hertzfix.mechanics").joinpath("data/fixture_catalogue.json")
    return catalogue_from_dict(json.loads(ref.read_text(encoding="utf-8")),
                               "data/fixture_catalogue.json")


def load_catalogue(path=None) -> Catalogue:
    """Read and validate the fixture catalogue.

    Parameters
    ----------
    path : str or Path, optional
        A ``hertzfix.catalogue/1`` file; default: the packaged catalogue (read once).

    Returns
    -------
    Catalogue

    Raises
    ------
    InvalidInput
        The file is missing, not JSON or not a valid catalogue (one line naming the element
        and the field).
    """
    if path is None:
        return _packaged()
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InvalidInput(f"fixture catalogue {p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInput(f"fixture catalogue {p}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise InvalidInput(f"fixture catalogue {p}: not valid JSON: {exc}") from None
    return catalogue_from_dict(data, str(p))


def element(name, catalogue: Catalogue | None = None) -> Element:
    """One element by name (case-insensitive).

    Parameters
    ----------
    name : str
    catalogue : Catalogue, optional
        Default: the packaged one.

    Returns
    -------
    Element

    Raises
    ------
    InvalidInput
        Unknown name: names it and lists the nearest names (difflib).
    """
    cat = load_catalogue() if catalogue is None else catalogue
    if not isinstance(name, str):
        raise InvalidInput(f"a fixture element's name must be a string, got {_fmt(name)}")
    lower = {n.lower(): n for n in cat.elements}
    key = name.strip().lower()
    if key in lower:
        return cat.elements[lower[key]]
    near = difflib.get_close_matches(key, list(lower), n=4, cutoff=0.5)
    hint = f"; nearest: {', '.join(lower[n] for n in near)}" if near else \
        f"; known: {', '.join(cat.names())}"
    raise InvalidInput(f"unknown fixture element {_fmt(name)} (catalogue "
                       f"{cat.path}, {len(cat.elements)} elements){hint}")


def _spec_element(spec, where, catalogue):
    """The Element of a grasp file's ``{"element": name}`` (InvalidGrasp naming ``where``)."""
    if not isinstance(spec, dict) or "element" not in spec:
        raise InvalidGrasp(f"{where} must be an object {{\"element\": \"<name>\"}}, got "
                           f"{_fmt(spec)}")
    unknown = set(spec) - {"element"}
    if unknown:
        raise InvalidGrasp(f"{where}: a catalogue element takes no other field, got "
                           f"'{sorted(unknown)[0]}' (give the finger in full instead)")
    try:
        return element(spec["element"], catalogue)
    except InvalidInput as exc:
        raise InvalidGrasp(f"{where}: {exc}") from None


def resolve_finger(spec, where="finger", catalogue: Catalogue | None = None) -> dict:
    """The plain finger JSON of ``{"element": "<name>"}`` (docs/formats.md).

    Parameters
    ----------
    spec : dict
        ``{"element": name}``.
    where : str
        Names the field in errors (e.g. "contact 3: finger").
    catalogue : Catalogue, optional

    Returns
    -------
    dict
        :meth:`Element.finger_dict`.

    Raises
    ------
    InvalidGrasp
        Not an element reference, or an unknown name (with the nearest names).
    """
    return _spec_element(spec, where, catalogue).finger_dict()


def resolve_contact(contact, where="contact", catalogue: Catalogue | None = None) -> dict:
    """A grasp file's contact whose finger is a catalogue element, as plain contact JSON.

    The finger becomes :meth:`Element.finger_dict`; a contact's own ``role``,
    ``actuator_stiffness`` and ``locked`` win, else the element's: a rest button is a
    "locator", a clamp a "clamp" with its ``actuator_stiffness`` (N/m) and ``locked``. A
    contact without an element reference is returned unchanged.

    Parameters
    ----------
    contact : dict
    where : str
    catalogue : Catalogue, optional

    Returns
    -------
    dict
        A new dict (the input is not changed).

    Raises
    ------
    InvalidGrasp
        Unknown element (with the nearest names); a rest button given the role "clamp"; a
        clamp's ``force`` (N) above the element's maximum.
    """
    if not isinstance(contact, dict):
        return contact
    spec = contact.get("finger")
    if not (isinstance(spec, dict) and "element" in spec):
        return contact
    e = _spec_element(spec, f"{where}: finger", catalogue)
    out = dict(contact)
    out["finger"] = e.finger_dict()
    role = out.get("role", e.role)
    if e.kind == "rest_button" and role != "locator":
        raise InvalidGrasp(f"{where}: '{e.name}' is a rest button: its role is 'locator', got "
                           f"{_fmt(role)}")
    out["role"] = role
    if e.kind == "clamp" and role == "clamp":
        out.setdefault("actuator_stiffness", e.actuator_stiffness)
        out.setdefault("locked", e.locked)
        f = out.get("force")
        if isinstance(f, (int, float)) and not isinstance(f, bool) and e.max_force is not None \
                and f > e.max_force:
            raise InvalidGrasp(f"{where}: force {f:g} N is above the maximum of '{e.name}', "
                               f"{e.max_force:g} N")
    return out


def element_max_force(contact, catalogue: Catalogue | None = None) -> float:
    """The maximum force (N) of a contact's catalogue clamp, inf for any other contact.

    Parameters
    ----------
    contact : dict
        A grasp file's contact (before :func:`resolve_contact`).

    Returns
    -------
    float, N
    """
    spec = contact.get("finger") if isinstance(contact, dict) else None
    if not (isinstance(spec, dict) and "element" in spec):
        return math.inf
    e = _spec_element(spec, "finger", catalogue)
    return math.inf if e.max_force is None else float(e.max_force)
