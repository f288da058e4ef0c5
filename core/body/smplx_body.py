"""Optional body: SMPL-X through the `smplx` package, for users who own the (licence-walled) model files.

Nothing else in the project needs it. SMPL-22 maps onto SMPL-X's first 22 joints directly (same
names, same axes); SMPL-X's `transl` is an offset of the rest pelvis, so the pelvis position the
project uses is `transl + J_pelvis(betas)`.
"""

from __future__ import annotations

import functools
from pathlib import Path

import torch

from core.body.model import BodyOutput, Phenotype, Pose, Topology
from core.body.rotations import matrix_to_axis_angle
from core.body.skeleton import NUM_JOINTS, PARENTS, SMPL_TO_WORLD, Skeleton
from core.errors import UserError

GENDERS = ("neutral", "female", "male")


def _model_file(model_dir: Path, gender: str) -> Path:
    for ext in ("npz", "pkl"):
        candidate = model_dir / f"SMPLX_{gender.upper()}.{ext}"
        if candidate.exists():
            return candidate
    raise UserError(f"--body-model-dir {model_dir} has no SMPLX_{gender.upper()}.npz or .pkl; download the SMPL-X "
                    "model files from smpl-x.is.tue.mpg.de (licence required) and point at their folder.")


class SMPLXBody:
    """SMPL-22 poses on SMPL-X (display and scoring share its 10,475-vertex mesh)."""

    name = "smplx"

    def __init__(self, model_dir: str | Path, gender: str = "neutral") -> None:
        try:
            import smplx
        except ImportError:
            raise UserError("the SMPL-X body needs the optional `smplx` package: "
                            "pip install 'scenemotion[smplx]' (and the model files, which need a licence).") from None
        if gender not in GENDERS:
            raise UserError(f"SMPL-X gender {gender!r} is not one of {', '.join(GENDERS)}.")
        model_dir = Path(model_dir)
        if not model_dir.is_dir():
            raise UserError(f"--body-model-dir {model_dir} is not a folder; point it at the SMPL-X model files.")
        path = _model_file(model_dir, gender)
        try:
            self._model = smplx.create(str(path), model_type="smplx", gender=gender, ext=path.suffix[1:],
                                       use_pca=False, batch_size=1)
        except Exception as e:  # a corrupt or foreign file: the user's, not ours
            raise UserError(f"{path} could not be read as an SMPL-X model ({type(e).__name__}: {e}).") from None
        self._model.eval()

    def _rest_joints(self, betas: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return self._model(betas=betas).joints[0, :NUM_JOINTS]

    @functools.lru_cache(maxsize=4)
    def skeleton(self, phenotype: Phenotype = Phenotype()) -> Skeleton:
        j = self._rest_joints(torch.zeros(1, self._model.num_betas))
        offsets = torch.zeros(NUM_JOINTS, 3)
        offsets[1:] = j[1:] - j[list(PARENTS[1:])]  # SMPL-X's rest frame is SMPL's body frame
        return Skeleton(offsets)

    def faces(self, topology: Topology = "display") -> torch.Tensor:
        return torch.as_tensor(self._model.faces.astype("int64"))

    def forward(self, pose: Pose, phenotype: Phenotype = Phenotype(), topology: Topology = "display") -> BodyOutput:
        aa = matrix_to_axis_angle(pose.rotations.float())
        pelvis = self._rest_joints(torch.zeros(1, self._model.num_betas))[0]
        b, zeros = pose.batch, functools.partial(torch.zeros, pose.batch)
        # Every input is given at batch size B: the model's own defaults are batch 1.
        out = self._model(global_orient=aa[:, 0], body_pose=aa[:, 1:].reshape(b, -1),
                          transl=pose.trans.float() - pelvis, betas=zeros(self._model.num_betas),
                          expression=zeros(self._model.num_expression_coeffs), jaw_pose=zeros(3),
                          leye_pose=zeros(3), reye_pose=zeros(3), left_hand_pose=zeros(45),
                          right_hand_pose=zeros(45))
        return BodyOutput(out.vertices, out.joints[:, :NUM_JOINTS], self.faces())

    @functools.lru_cache(maxsize=4)
    def standing_pelvis_height(self, phenotype: Phenotype = Phenotype()) -> float:
        rot = torch.eye(3).repeat(1, NUM_JOINTS, 1, 1)
        rot[0, 0] = SMPL_TO_WORLD
        with torch.no_grad():
            v = self.forward(Pose(torch.zeros(1, 3), rot)).vertices
        return float(-v[0, :, 2].min())
