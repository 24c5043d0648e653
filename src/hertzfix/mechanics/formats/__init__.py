"""The JSON interchange formats (docs/formats.md): :mod:`.grasp` (``hertzfix.grasp/1``, a grasp
or fixture) and :mod:`.analysis` (``hertzfix.analysis/1``, its analysis). This package re-exports
their public names. Atomic file writes are in :mod:`hertzfix.files`."""

from hertzfix.mechanics.formats.analysis import ANALYSIS_FORMAT, analysis_to_dict
from hertzfix.mechanics.formats.grasp import (
           GRASP_FORMAT,
           grasp_from_dict,
           grasp_to_dict,
           load_grasp,
)

__all__ = ["GRASP_FORMAT", "ANALYSIS_FORMAT", "grasp_from_dict", "grasp_to_dict", "load_grasp",
           "analysis_to_dict"]
