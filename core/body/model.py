"""What every body backend offers the stages: a posed mesh and SMPL-22 joints for an SMPL-22 pose."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Literal, Protocol

import torch

from core.body.skeleton import Skeleton
from core.errors import UserError

Topology = Literal["display", "scoring"]


@dataclass(frozen=True)
class Phenotype:
    """Anny's body-shape controls, each in [0, 1]; age 0 is a newborn, 0.5 a young adult, 1 old."""

    gender: float = 0.5
    age: float = 0.5
    muscle: float = 0.5
    weight: float = 0.5
    height: float = 0.5
    proportions: float = 0.5

    def __post_init__(self) -> None:
        for name, value in self.as_dict().items():
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"phenotype {name}={value} is outside [0, 1]")

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    def as_meta(self) -> dict:
        """How a motion or export names the body it was made for."""
        return {"model": "anny", "phenotype": self.as_dict()}

    @classmethod
    def parse(cls, text: str) -> "Phenotype":
        """`--body-shape 'height=0.8,weight=0.3'`: the named controls, the others at their defaults."""
        names = [f.name for f in fields(cls)]
        values: dict[str, float] = {}
        for part in (p for p in text.split(",") if p.strip()):
            name, _, value = (x.strip() for x in part.partition("="))
            try:
                number = float(value)
            except ValueError:
                number = float("nan")
            if name not in names or not 0.0 <= number <= 1.0:
                raise UserError(f"--body-shape {text!r}: give name=value pairs with values in [0, 1], the names "
                                f"among {', '.join(names)} (e.g. 'height=0.8,weight=0.3').")
            values[name] = number
        return cls(**values)


@dataclass(frozen=True)
class Pose:
    """A batch of SMPL-22 poses (see core.body.skeleton for the convention)."""

    trans: torch.Tensor  # (B, 3) pelvis position, world metres
    rotations: torch.Tensor  # (B, 22, 3, 3): [0] root_orient, [1:] local body-joint rotations

    def __post_init__(self) -> None:
        if self.trans.shape[:-1] != self.rotations.shape[:-3] or self.rotations.shape[-3:] != (22, 3, 3):
            raise ValueError(f"pose shapes disagree: trans {tuple(self.trans.shape)}, "
                             f"rotations {tuple(self.rotations.shape)} (want (B,3) and (B,22,3,3))")

    @property
    def batch(self) -> int:
        return self.trans.shape[0]


@dataclass(frozen=True)
class BodyOutput:
    vertices: torch.Tensor  # (B, V, 3) world metres
    joints: torch.Tensor  # (B, 22, 3) SMPL-22 joint positions
    faces: torch.Tensor = field(repr=False)  # (F, 3) int64


class BodyModel(Protocol):
    """A body backend. Anny is the default; SMPL-X is optional for users who own its files."""

    name: str

    def skeleton(self, phenotype: Phenotype = Phenotype()) -> Skeleton:
        """SMPL-22 rest offsets of this body shape."""
        ...

    def faces(self, topology: Topology = "display") -> torch.Tensor:
        """(F, 3) triangles of a topology's mesh."""
        ...

    def forward(self, pose: Pose, phenotype: Phenotype = Phenotype(), topology: Topology = "display") -> BodyOutput:
        """Posed vertices and joints. 'scoring' is a low-resolution mesh on the same rig for collision."""
        ...

    def standing_pelvis_height(self, phenotype: Phenotype = Phenotype()) -> float:
        """Pelvis height that puts the soles of an upright T-pose body on z = 0."""
        ...
