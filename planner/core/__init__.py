"""The base layer: what every other layer uses.

Errors (:mod:`.errors`), bounded input and atomic output (:mod:`.io`), rotations and every
quaternion convention (:mod:`.lie`), ranges (:mod:`.ranges`), numerical differentiation and the
last-point cache (:mod:`.numdiff`), the shipped-data folders (:mod:`.data`), the package's
version (:mod:`.version`) and the settings of the compiled kernels with their twin convention
(:mod:`.compiled`).

Imports nothing from the rest of ``planner``; everything else may import it.
"""
