"""mpcat40 semantic classes, the table POSA and PROX use, stored per scene vertex."""

from __future__ import annotations

import re

MPCAT40: tuple[str, ...] = (
    "void", "wall", "floor", "chair", "door", "table", "picture", "cabinet", "cushion", "window",
    "sofa", "bed", "curtain", "chest_of_drawers", "plant", "sink", "stairs", "ceiling", "toilet",
    "stool", "towel", "mirror", "tv_monitor", "shower", "column", "bathtub", "counter", "fireplace",
    "lighting", "beam", "railing", "shelving", "blinds", "gym_equipment", "seating", "board_panel",
    "furniture", "appliances", "clothes", "objects", "misc",
)
ID: dict[str, int] = {name: i for i, name in enumerate(MPCAT40)}

VOID, WALL, FLOOR, CHAIR, DOOR, TABLE = 0, 1, 2, 3, 4, 5
CABINET, SOFA, BED, CEILING, STOOL, SHELVING, MISC = 7, 10, 11, 17, 19, 31, 40

# Everyday object names that are not mpcat40 class names themselves (as ScanNet/Matterport map them).
ALIASES: dict[str, str] = {
    "armchair": "chair", "office_chair": "chair", "couch": "sofa", "desk": "table",
    "coffee_table": "table", "dining_table": "table", "nightstand": "cabinet", "wardrobe": "cabinet",
    "dresser": "chest_of_drawers", "shelf": "shelving", "bookshelf": "shelving",
    "bookcase": "shelving", "tv": "tv_monitor", "monitor": "tv_monitor", "lamp": "lighting",
    "rug": "floor", "carpet": "floor", "mattress": "bed", "bench": "seating", "ottoman": "stool",
}


def label_from_name(name: str) -> int | None:
    """Class id for an object/node name such as ``chair_02``, ``Sofa.001`` or ``coffee-table``.

    Returns None when no class matches, so a caller can fall back to geometry.
    """
    key = re.sub(r"[^a-z]+", "_", name.lower()).strip("_")
    key = re.sub(r"(_?\d+)+$", "", key)  # the numbering DCC tools append
    candidates = [key] + key.split("_")  # whole name first, then each word ("big_sofa" -> sofa)
    for cand in candidates:
        cand = ALIASES.get(cand, cand)
        if cand in ID and cand != "void":
            return ID[cand]
    return None
