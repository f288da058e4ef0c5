"""The named scenes that ship in assets/scenes/ (GLB + sidecar), and resolving a user's scene argument.

They are procedural rooms from SHOWCASE_SEEDS (neither train nor test), written as ordinary GLB files
so they open in Blender and load through the same path as a user's mesh. `python -m core.scene.builtin`
rewrites them from the generator.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from core.errors import UserError
from core.paths import SCENES
from core.scene.io import load_scene, save_glb
from core.scene.procedural import ROOM_TYPES, SHOWCASE_SEEDS, generate_room, generate_room_parts
from core.scene.scene import Scene


@dataclass(frozen=True)
class Builtin:
    name: str
    room_type: str
    seed: int
    description: str


BUILTINS: dict[str, Builtin] = {b.name: b for b in (
    Builtin("studio", "studio", SHOWCASE_SEEDS[0] + 1, "studio flat: bed, sofa, dining table with four chairs"),
    Builtin("bedroom", "bedroom", SHOWCASE_SEEDS[0] + 2, "bedroom: bed with nightstands, wardrobe, desk"),
    Builtin("living_room", "living_room", SHOWCASE_SEEDS[0] + 3, "living room: sofa, coffee table, armchairs"),
    Builtin("office", "office", SHOWCASE_SEEDS[0] + 4, "office: desks with chairs, shelves, cabinets"),
    Builtin("apartment", "apartment", SHOWCASE_SEEDS[0] + 5, "L-shaped apartment: living, sleeping, dining"),
)}
DEFAULT_SCENE = "studio"


def builtin_path(name: str) -> Path:
    return SCENES / f"{name}.glb"


def write_builtins() -> list[Path]:
    """Regenerate every built-in scene file from the generator."""
    SCENES.mkdir(parents=True, exist_ok=True)
    paths = []
    for b in BUILTINS.values():
        scene, parts = generate_room_parts(b.seed, b.room_type, b.name)
        save_glb(parts, builtin_path(b.name), scene.objects, scene.doors, b.name)
        paths.append(builtin_path(b.name))
    return paths


def resolve_scene(spec: str, up: str | None = None, units: str | None = None) -> Scene:
    """A built-in scene name or a mesh path -> Scene; anything else is the user's mistake."""
    if spec in BUILTINS:
        return load_scene(builtin_path(spec), name=spec)
    if spec.startswith("procedural:"):  # the provenance string of a generated room: procedural:TYPE:SEED
        parts = spec.split(":")
        if len(parts) != 3 or parts[1] not in ROOM_TYPES or not parts[2].isdigit():
            raise UserError(f"scene {spec!r} is not procedural:TYPE:SEED with TYPE one of {', '.join(ROOM_TYPES)}.")
        return generate_room(int(parts[2]), parts[1])
    if Path(spec).suffix or Path(spec).exists():
        return load_scene(spec, up=up, units=units)
    raise UserError(f"unknown scene {spec!r}: give a mesh path or one of {', '.join(BUILTINS)} "
                    "(see `scenemotion scenes`).")


if __name__ == "__main__":
    for p in write_builtins():
        print(p)
