"""The data of a prepared part that the geometry modules share (and the radius of gyration of its
mass): candidate contact points
(:class:`Candidates`), the regions of its surface (:class:`RegionInfo`) and the default sharp
angle. Its own module so that part.py (loading, sampling) and regions.py (segmenting and
recognizing a mesh) both use them without importing each other.

Array convention: rows over the n candidates; SI units (m, 1/m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

__all__ = ["Candidates", "RegionInfo", "SHARP_ANGLE", "radius_of_gyration"]

#: Default sharp angle (rad): a normal jump above 20° between regions is an edge (the issue's
#: default; settable with ``--sharp-angle``).
SHARP_ANGLE: float = math.radians(20.0)


@dataclass(frozen=True, eq=False)
class Candidates:
    """Candidate contact points on a part, as row arrays of equal length n.

    Attributes
    ----------
    points : (n, 3) float, m         on the surface.
    normals : (n, 3) float, 1        unit, pointing INTO the part.
    k1, k2 : (n,) float, 1/m         principal curvatures of the part, k1 >= k2, + where convex.
    d1, d2 : (n, 3) float, 1         unit principal directions, ⟂ normal and to each other.
    face : (n,) int                  mesh face of each point.
    edge_distance : (n,) float, m    distance to the nearest sharp edge (inf if none).
    region : (n,) int                region (one recognized surface; see hertzfix.geometry.regions).
    flat : (n,) bool                 on a plane (k1 = k2 = 0 exactly).
    surface : (n,) str               "plane", "cylinder", "cone", "sphere", "torus" or
                                     "freeform" (default: "freeform").
    boundary_distance : (n,) float, m   distance to the nearest region boundary of any kind,
                                     sharp or tangent (default: ``edge_distance``).
    """

    points: np.ndarray
    normals: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    face: np.ndarray
    edge_distance: np.ndarray
    region: np.ndarray
    flat: np.ndarray
    surface: np.ndarray | None = None
    boundary_distance: np.ndarray | None = None

    def __post_init__(self):
        if self.surface is None:
            object.__setattr__(self, "surface",
                               np.full(len(self.points), "freeform", dtype=object))
        if self.boundary_distance is None:
            object.__setattr__(self, "boundary_distance",
                               np.array(self.edge_distance, dtype=float, copy=True))

    def __len__(self) -> int:
        return len(self.points)

    def select(self, mask) -> Candidates:
        """The candidates where ``mask`` (n,) bool is True (or at integer indices ``mask``)."""
        picked: dict[str, Any] = {f.name: None if getattr(self, f.name) is None
                                  else getattr(self, f.name)[mask] for f in fields(self)}
        return Candidates(**picked)


@dataclass(frozen=True)
class RegionInfo:
    """One smooth region of a part's surface (a B-rep face, or a recognized mesh region).

    index : int; surface : str (as ``Candidates.surface``); area : float, m²; radii : tuple of
    float, m (principal radii, inf where flat); normal : (3,) outward, planes only, else None;
    axis_point, axis_direction : (3,) or None (cylinders, cones, tori, surfaces of revolution;
    a sphere has its centre as axis_point and no direction).
    """

    index: int
    surface: str
    area: float
    radii: tuple
    normal: np.ndarray | None = None
    axis_point: np.ndarray | None = None
    axis_direction: np.ndarray | None = None


def radius_of_gyration(mass, inertia_com):
    """The radius of gyration sqrt(tr(I_c) / (2 m)): the RMS distance of the mass from its centre.

    Parameters
    ----------
    mass : float, kg
    inertia_com : (3, 3) float, kg·m²
        Inertia about the centre of mass.

    Returns
    -------
    float, m
    """
    return float(np.sqrt(np.trace(np.asarray(inertia_com, dtype=float)) / (2.0 * mass)))
