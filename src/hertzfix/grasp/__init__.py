"""Grasps and fixtures: the model (:mod:`.model`: contacts on a part, finger tips, materials,
preloads) and its analysis (:mod:`.analysis`: the Hertzian stiffness matrix, the mechanics of
every contact, stability). This package re-exports their public names."""

from .analysis import Analysis, ContactReport, analyze, contact_type, hessians_at
from .model import Finger, Grasp, MassProperties
from .motions import Motion, free_motions, motions_to_dict

__all__ = ["Finger", "MassProperties", "Grasp", "ContactReport", "Analysis", "analyze",
           "contact_type", "hessians_at", "Motion", "free_motions", "motions_to_dict"]
