"""The base layer: what every other layer uses.

The base layer: errors, bounded input and atomic output, rotations, ranges, numerical
differentiation, the shipped-data folders and the settings of the compiled kernels.

Imports nothing from the rest of ``planner``; everything else may import it.
"""
