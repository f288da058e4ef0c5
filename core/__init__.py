"""scenemotion's method: scenes, bodies, the three stages, metrics and export.

Pure Python + numpy + torch. Nothing in this package imports app/, moderngl or imgui.
"""
