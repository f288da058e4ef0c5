"""Exports of a motion: AMASS-style npz, BVH of the SMPL-22 skeleton, skinned binary glTF (GLB).

`core.export.writer.export_motion` writes any of them atomically. Each format has a reader (npz, BVH)
or a documented layout (GLB) so the round trips can be tested. Z-up metres inside the project;
BVH and glTF are written Y-up, where SMPL's body axes (x left, y up, z forward) are the world axes.
"""
