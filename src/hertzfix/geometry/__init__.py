"""From a mesh or a B-rep to contact geometry: loading and repair (mesh/), the data classes
of a prepared part (types), regions and recognized surfaces, curvature, the surface patch at a
contact, reach and clearance, unresisted motions (spin), STEP and exact B-rep geometry.

Imports only the foundation modules (errors, tol, materials, files, processes) and contact/
(never mechanics/, planners/ or app/); docs/architecture.md gives the map.
"""
