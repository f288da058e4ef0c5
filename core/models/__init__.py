"""Shared machinery for the learned models: one seeded training loop and checkpoint files.

The models themselves live with their stage (`core.anchors.pose_cvae`, ...); their shipped
checkpoints and `manifest.json` live in `assets/models/`.
"""
