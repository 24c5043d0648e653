"""The mechanics of the held part: the grasp and its analysis (grasp/), the stiffness
matrix and its terms, quality measures, frames, preloads (preload/), the part under load
(loads/), locating error, the vectorized fast K (batch), the file formats (formats/) and the
paper's examples.

Imports the foundation, contact/ and geometry/; never planners/ or app/ (docs/architecture.md).
"""
