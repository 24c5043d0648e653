"""Grasps and fixtures: the model (:mod:`.model`: contacts on a part, finger tips, materials,
preloads) and its analysis (:mod:`.analysis`: the Hertzian stiffness matrix, the mechanics of
every contact, stability). This package re-exports their public names."""

from hertzfix.mechanics.grasp.analysis import (
           Analysis,
           ContactReport,
           analyze,
           contact_type,
           hessians_at,
           tangent_directions,
)
from hertzfix.mechanics.grasp.model import Finger, Grasp, MassProperties
from hertzfix.mechanics.grasp.motions import Motion, free_motions, motions_to_dict

__all__ = ["Finger", "MassProperties", "Grasp", "ContactReport", "Analysis", "analyze",
           "contact_type", "hessians_at", "tangent_directions", "Motion", "free_motions",
           "motions_to_dict"]
