"""Stage 1 of the method: human-scene interaction anchors (action-conditioned poses placed in a scene)."""
