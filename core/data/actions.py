"""The five actions of the paper and what each one touches."""

from __future__ import annotations

from core.scene import labels as L

ACTIONS = ("sit", "lie", "stand", "walk", "squat")

# action -> body parts in contact and the mpcat40 classes that may carry them.
ACTION_TABLE: dict[str, dict] = {
    "sit": {"contacts": ["buttocks", "back_of_thighs", "feet"],
            "support": [L.MPCAT40[c] for c in (L.CHAIR, L.SOFA, L.BED, L.STOOL)], "feet_on": "floor"},
    "lie": {"contacts": ["back_or_side", "buttocks", "legs"], "support": [L.MPCAT40[c] for c in (L.BED, L.SOFA)]},
    "stand": {"contacts": ["feet"], "support": ["floor"]},
    "walk": {"contacts": ["feet"], "support": ["floor"]},
    "squat": {"contacts": ["feet"], "support": ["floor"]},
}
