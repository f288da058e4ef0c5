"""The Scene type every stage reads: a labelled triangle mesh in the world frame (metres, Z up, floor at z = 0)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from core.scene import labels as L


@dataclass(frozen=True)
class Normalisation:
    """What a loader did to bring a mesh into the world frame, so it can be reported and undone."""

    up_axis: str = "z"  # the source's up axis: "y" or "z" (with sign, e.g. "-y")
    unit_scale: float = 1.0  # source units -> metres
    floor_offset: float = 0.0  # metres subtracted from z so the floor lies at z = 0
    notes: tuple[str, ...] = ()  # one human sentence per decision, for the log / CLI

    def describe(self) -> str:
        return " ".join(self.notes) if self.notes else "already Z-up metres with the floor at z = 0."


@dataclass(frozen=True)
class SceneObject:
    """One piece of furniture (or a door) with the facts the stages need without re-deriving them."""

    name: str  # unique in the scene, e.g. "chair_02"
    label: int  # mpcat40 id
    bounds: np.ndarray  # (2, 3) axis-aligned min/max corner, metres
    yaw: float = 0.0  # radians; the object's front faces (cos yaw, sin yaw)
    seat_height: float | None = None  # top of the surface a person sits or lies on

    @property
    def footprint(self) -> np.ndarray:
        """(2, 2) min/max in x, y."""
        return self.bounds[:, :2]

    @property
    def center(self) -> np.ndarray:
        return self.bounds.mean(axis=0)


@dataclass(frozen=True)
class Door:
    """A doorway in a wall: its centre on the floor, the inward normal and the clear width."""

    center: np.ndarray  # (2,) x, y
    normal: np.ndarray  # (2,) unit, pointing into the room
    width: float


@dataclass(frozen=True)
class Scene:
    """A scene mesh with per-vertex semantics.

    `solid` is an optional watertight union of the same geometry (procedural rooms have one) that
    signed-distance queries use instead of the display mesh; loaded scans have none.
    """

    name: str
    vertices: np.ndarray  # (V, 3) float32, metres, Z up
    faces: np.ndarray  # (F, 3) int32
    labels: np.ndarray  # (V,) uint8 mpcat40 ids
    normalisation: Normalisation = field(default_factory=Normalisation)
    objects: tuple[SceneObject, ...] = ()
    doors: tuple[Door, ...] = ()
    solid: tuple[np.ndarray, np.ndarray] | None = None
    source: str = ""  # file path or generator spec, for provenance

    def __post_init__(self) -> None:
        v, f, lab = self.vertices, self.faces, self.labels
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
            raise ValueError(f"scene {self.name!r}: vertices must be (V, 3) and faces (F, 3)")
        if lab.shape != (len(v),):
            raise ValueError(f"scene {self.name!r}: {len(lab)} labels for {len(v)} vertices")

    @classmethod
    def from_parts(cls, name: str, parts: list[tuple[int, np.ndarray, np.ndarray]], **kwargs) -> "Scene":
        """One labelled mesh from (label, vertices, faces) parts; `kwargs` go to the constructor."""
        sizes = np.cumsum([0] + [len(v) for _, v, _ in parts])
        return cls(name, np.concatenate([v for _, v, _ in parts]).astype(np.float32),
                   np.concatenate([f + o for (_, _, f), o in zip(parts, sizes)]).astype(np.int32),
                   np.concatenate([np.full(len(v), lab, np.uint8) for lab, v, _ in parts]), **kwargs)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) min/max corner of the whole mesh."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def face_labels(self) -> np.ndarray:
        """(F,) class per triangle: its first vertex's (procedural parts never mix classes in a face)."""
        return self.labels[self.faces[:, 0]]

    def seats(self) -> tuple[SceneObject, ...]:
        """Objects a person can sit or lie on."""
        return tuple(o for o in self.objects if o.seat_height is not None)

    def summary(self) -> dict:
        size = self.bounds[1] - self.bounds[0]
        counts: dict[str, int] = {}
        for o in self.objects:
            counts[L.MPCAT40[o.label]] = counts.get(L.MPCAT40[o.label], 0) + 1
        return {
            "name": self.name,
            "size_m": [round(float(s), 2) for s in size],
            "vertices": int(len(self.vertices)),
            "faces": int(len(self.faces)),
            "objects": counts,
            "doors": len(self.doors),
        }
