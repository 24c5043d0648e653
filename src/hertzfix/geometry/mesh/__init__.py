"""Mesh-level algorithms of the core: :mod:`.repair` (make a loaded mesh one closed body) and
:mod:`.distance` (closest points on a tessellation, cached libigl AABB trees)."""
