"""STEP files: read one solid with its file unit, tessellate it and return a :class:`Part`.

``load_step(path)`` gives a ``Part`` whose ``mesh`` is a watertight, outward tessellation in
metres (for reach and clearance checks and pictures) and whose ``geometry`` is the exact B-rep
model (:class:`hertzfix.geometry.brep.BrepGeometry`: candidates, curvatures, edges, mass
properties).

Units: Open CASCADE converts the file's declared length unit to its model unit (mm) while
reading, so the file's unit wins; ``units`` (what the user said) only raises a warning when it
disagrees, and ``file_units`` overrides the declaration for files that declare the wrong unit.

Requires the ``step`` extra: ``pip install 'hertzfix[step]'`` (``cadquery-ocp-novtk``).
"""

from __future__ import annotations

import hashlib
import math
import os
import warnings
from pathlib import Path

import numpy as np
import trimesh

from hertzfix.errors import InvalidInput, InvalidPart
from hertzfix.geometry.brep import BrepGeometry, tessellation_deflection
from hertzfix.geometry.part import UNITS, Part

__all__ = ["STEP_SUFFIXES", "is_step", "require_ocp", "read_step", "load_step",
           "PLAUSIBLE_SIZE", "unit_of_name"]

STEP_SUFFIXES = (".step", ".stp")
#: Largest bounding-box extent, m, of a part the user plausibly means: (1 mm, 5 m). Outside it a
#: declared unit is probably wrong (a millimetre drawing declared in metres is a 60 m bracket).
PLAUSIBLE_SIZE = (1e-3, 5.0)
#: STEP unit names as Open CASCADE reports them -> hertzfix unit keys.
_UNIT_NAMES = {"millimetre": "mm", "millimeter": "mm", "mm": "mm", "centimetre": "cm",
               "centimeter": "cm", "cm": "cm", "metre": "m", "meter": "m", "m": "m",
               "inch": "in", "in": "in"}
#: Metres per unit of names hertzfix has no --units key for (reported, converted by OCC anyway).
_OTHER_UNITS = {"foot": 0.3048, "ft": 0.3048, "micrometre": 1e-6, "micron": 1e-6,
                "kilometre": 1e3, "mil": 2.54e-5, "mile": 1609.344}
HINT = "reading STEP files needs Open CASCADE: pip install 'hertzfix[step]'"


def is_step(path) -> bool:
    """True if ``path`` ends in .step or .stp (any case)."""
    return Path(path).suffix.lower() in STEP_SUFFIXES


def require_ocp() -> None:
    """Raise InvalidInput with the install hint if Open CASCADE (``OCP``) is not installed."""
    try:
        import OCP.STEPControl  # noqa: F401
    except ImportError:
        raise InvalidInput(HINT) from None


def unit_of_name(name: str) -> tuple[str, float]:
    """(short name, metres per unit) of a STEP length-unit name, e.g. 'INCH' -> ('in', 0.0254)."""
    key = name.strip().lower()
    if key in _UNIT_NAMES:
        short = _UNIT_NAMES[key]
        return short, UNITS[short]
    if key in _OTHER_UNITS:
        return key, _OTHER_UNITS[key]
    raise InvalidPart(f"unknown length unit {name!r}")


def _quiet_occ() -> None:
    """Open CASCADE prints transfer statistics on stdout; keep only its failures."""
    from OCP.Message import Message, Message_Gravity

    for printer in list(Message.DefaultMessenger_s().Printers()):
        printer.SetTraceLevel(Message_Gravity.Message_Fail)


def read_step(path):
    """Read a STEP file -> (solids: list of TopoDS_Solid, unit names: list of str, mm per model
    unit: float). Raises InvalidPart naming the file when it is missing, not STEP, truncated or
    holds no solid."""
    require_ocp()
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_SHELL, TopAbs_SOLID

    from hertzfix.geometry.brep import _explore
    try:
        from OCP.collections import Sequence_TCollection_AsciiString as Seq
    except ImportError:                                        # OCP 7.7
        from OCP.TColStd import TColStd_SequenceOfAsciiString as Seq

    path = Path(path)
    try:
        size = os.stat(path).st_size
        with open(path, "rb") as fh:
            head = fh.read(4096)
            fh.seek(max(0, size - 4096))
            tail = fh.read()
    except OSError as exc:
        raise InvalidPart(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    if size == 0:
        raise InvalidPart(f"{path}: the file is empty")
    if not head.lstrip().startswith(b"ISO-10303-21"):
        raise InvalidPart(f"{path}: not a STEP file (a STEP file starts with 'ISO-10303-21;')")
    if b"END-ISO-10303-21" not in tail:
        raise InvalidPart(f"{path}: truncated STEP file (no 'END-ISO-10303-21;' at the end); "
                          "export or download it again")
    _quiet_occ()
    reader = STEPControl_Reader()
    status = reader.ReadFile(str(path))
    if status != IFSelect_RetDone:
        raise InvalidPart(f"{path}: Open CASCADE cannot parse this STEP file ({status.name})")
    lengths, angles, solid_angles = Seq(), Seq(), Seq()
    reader.FileUnits(lengths, angles, solid_angles)
    names = [lengths.Value(i + 1).ToCString() for i in range(lengths.Length())]
    if reader.TransferRoots() == 0:
        raise InvalidPart(f"{path}: the STEP file holds no shape Open CASCADE can transfer")
    shape = reader.OneShape()
    solids = list(_explore(shape, TopAbs_SOLID))
    if not solids:
        shells = sum(1 for _ in _explore(shape, TopAbs_SHELL))
        raise InvalidPart(f"{path}: the STEP file holds no solid ({shells} shells/surfaces "
                          "only); export the part as a solid body")
    return solids, names, float(reader.SystemLengthUnit())


def _tessellate(solid, path, deflection, angle):
    """Triangulate a solid -> (trimesh in model units, outward, triangle -> face index)."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.TopAbs import TopAbs_REVERSED
    from OCP.TopLoc import TopLoc_Location

    from hertzfix.geometry.brep import _faces

    BRepMesh_IncrementalMesh(solid, deflection, False, angle, True)
    verts, tris, owner = [], [], []
    offset = 0
    for i, face in enumerate(_faces(solid)):
        loc = TopLoc_Location()
        tri = BRep_Tool.Triangulation_s(face, loc)
        if tri is None:
            raise InvalidPart(f"{path}: B-rep face {i} could not be tessellated")
        trsf = loc.Transformation()
        v = np.array([tri.Node(j + 1).Transformed(trsf).Coord()
                      for j in range(tri.NbNodes())])
        t = np.array([tri.Triangle(j + 1).Get() for j in range(tri.NbTriangles())]) - 1
        if face.Orientation() == TopAbs_REVERSED:
            t = t[:, ::-1]
        verts.append(v)
        tris.append(t + offset)
        owner.append(np.full(len(t), i))
        offset += len(v)
    mesh = trimesh.Trimesh(np.vstack(verts), np.vstack(tris), process=False)
    # faces share their edges' nodes: merging coincident vertices closes the surface
    mesh.merge_vertices(digits_vertex=max(0, int(-math.log10(deflection * 1e-3)) + 1))
    owner = np.concatenate(owner)
    # a pole or apex (degenerate edge) leaves triangles with a repeated vertex: drop them
    f = mesh.faces
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    if not keep.all():
        mesh.update_faces(keep)
        owner = owner[keep]
        mesh.remove_unreferenced_vertices()
    return mesh, owner


def load_step(path, units: str | None = None, solid: int | None = None,
              file_units: str | None = None, tangent_angle: float | None = None) -> Part:
    """Load one solid of a STEP file as a :class:`Part` with exact B-rep geometry, in metres.

    Parameters
    ----------
    path : str or Path
    units : str, optional        the unit the user expects; a warning if the file disagrees
                                 (the file's unit wins).
    solid : int, optional        which solid (0-based) of a file with several; required then.
    file_units : str, optional   override the file's declared unit (mm, cm, m, in), for files
                                 that declare the wrong one.
    tangent_angle : float, rad, optional  edge classification threshold (default
                                 :data:`hertzfix.geometry.brep.TANGENT_ANGLE`).

    Raises
    ------
    InvalidInput    Open CASCADE is not installed (with the install hint), bad ``units``.
    InvalidPart     not a STEP file, truncated, no solid, several solids without ``solid``,
                    ``solid`` out of range, the tessellation is not closed.
    """
    path = Path(path)
    for name, val in (("units", units), ("file_units", file_units)):
        if val is not None and val not in UNITS:
            raise InvalidInput(f"{name} must be one of {', '.join(UNITS)}, got {val!r}")
    solids, names, mm_per_model = read_step(path)
    if len(solids) > 1 and solid is None:
        raise InvalidPart(f"{path}: the file holds {len(solids)} solids (an assembly); plan one "
                          f"of them with --solid N (0..{len(solids) - 1})")
    index = 0 if solid is None else int(solid)
    if not 0 <= index < len(solids):
        raise InvalidPart(f"{path}: --solid {solid} is out of range: the file holds "
                          f"{len(solids)} solid{'s' if len(solids) > 1 else ''} "
                          f"(0..{len(solids) - 1})")
    shape = solids[index]
    declared = [unit_of_name(n) for n in names] if names else [("mm", 1e-3)]
    file_unit, file_m = declared[0]
    scale = mm_per_model * 1e-3                      # m per model unit (OCC converted to mm)
    if file_units is not None:
        scale *= UNITS[file_units] / file_m
        file_unit_used = file_units
    else:
        file_unit_used = file_unit
        if units is not None and units != file_unit:
            warnings.warn(f"{path.name}: the file declares its lengths in {file_unit}; --units "
                          f"{units} is ignored for the part (it still applies to the lengths "
                          "given as options)", stacklevel=2)
    if len({d[0] for d in declared}) > 1:
        warnings.warn(f"{path.name}: the file declares several length units "
                      f"({', '.join(names)}); its geometry uses {file_unit}", stacklevel=2)
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box)
    lo, hi = np.array(box.CornerMin().Coord()), np.array(box.CornerMax().Coord())
    extent = (hi - lo) * scale
    diag_model = float(np.linalg.norm(hi - lo))
    if not PLAUSIBLE_SIZE[0] <= extent.max() <= PLAUSIBLE_SIZE[1]:
        dims = " x ".join(f"{x:.4g}" for x in extent)
        other = "mm" if extent.max() > PLAUSIBLE_SIZE[1] else "m"
        warnings.warn(f"{path.name}: the declared unit ({file_unit_used}) makes the part "
                      f"{dims} m; if it was drawn in other units, pass --file-units (e.g. "
                      f"--file-units {other}) or fix the unit in the CAD export", stacklevel=2)
    lin, ang = tessellation_deflection(diag_model)
    mesh, owner = _tessellate(shape, path, lin, ang)
    repairs = []
    if not mesh.is_watertight:
        # gaps between B-rep faces (within the file's tolerance) leave a few open edges; the mass
        # comes from the B-rep itself and the reach checks only need distances, so note it
        open_edges = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
        faces = np.unique(owner[mesh.edges_face[open_edges]])
        if len(open_edges) > 0.01 * len(mesh.edges_unique):
            raise InvalidPart(f"{path}: the tessellation of the solid has {len(open_edges)} open "
                              "edges; the B-rep has gaps between faces (heal it in the CAD tool)")
        repairs.append(f"tessellation left {len(open_edges)} open edges (B-rep gaps at faces "
                       f"{', '.join(map(str, faces.tolist()))}); mass properties from the B-rep")
    mesh.apply_scale(scale)
    geometry = BrepGeometry(shape, scale, mesh, owner, (lin * scale, ang),
                            **({} if tangent_angle is None else {"tangent_angle": tangent_angle}))
    if not geometry.mass_properties(1.0)[0] > 0:        # raises on an inside-out solid
        raise InvalidPart(f"{path}: the solid has no positive volume")
    geometry.file_unit = file_unit_used
    geometry.declared_units = tuple(names)
    geometry.solid_index = index
    geometry.solid_count = len(solids)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return Part(mesh=mesh, path=str(path), units=file_unit_used, sha256=digest,
                repairs=tuple(repairs), geometry=geometry)
