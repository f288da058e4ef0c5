"""The default body: Anny (Apache-2.0 code, CC0 MakeHuman data), driven by SMPL-22 poses.

Retargeting. Anny's `local-ref` pose input is, per bone, a rotation relative to its parent in
world-aligned axes, relative to Anny's rest A-pose. With G the world rotation of a bone relative to
its rest (Anny) or to the T-pose (SMPL), G_anny = G_smpl @ C^T @ O, where C maps SMPL's body axes to
the world and O turns Anny's rest segment onto SMPL's T-pose direction (identity except the arms,
which hang in an A-pose). Hence the delta of an Anny bone c with mapped parent p is
    D_c = O_p^T @ C @ R_c @ C^T @ O_c,
and bones between two mapped bones (spine05, upperarm02, neck02, ...) keep identity deltas.
"""

from __future__ import annotations

import functools
import logging
import os
from dataclasses import astuple
from pathlib import Path

import numpy as np
import torch

from core.body.model import BodyOutput, Phenotype, Pose, Topology
from core.body.skeleton import INDEX, JOINTS, NUM_JOINTS, SMPL_TO_WORLD, Skeleton
from core.body.skinning import JointBlendRig, joint_blend_rig, owning_joints
from core.paths import CACHE

log = logging.getLogger(__name__)

ANNY_CACHE = CACHE / "anny"
TOPOLOGIES: dict[str, str] = {"display": "anny", "scoring": "notoes_collapse10pc"}

_TOES = tuple(f"toe{k}-1" for k in range(1, 6))
# SMPL-22 joint -> Anny bones driven by its rotation (the feet drive all five toe roots).
BONE_MAP: dict[str, tuple[str, ...]] = {
    "pelvis": ("root",), "spine1": ("spine04",), "spine2": ("spine03",), "spine3": ("spine01",),
    "neck": ("neck01",), "head": ("head",),
    **{f"{side}_{j}": (f"{b}.{s}",) for side, s in (("left", "L"), ("right", "R")) for j, b in (
        ("hip", "upperleg01"), ("knee", "lowerleg01"), ("ankle", "foot"), ("collar", "clavicle"),
        ("shoulder", "upperarm01"), ("elbow", "lowerarm01"), ("wrist", "wrist"))},
    "left_foot": tuple(f"{t}.L" for t in _TOES), "right_foot": tuple(f"{t}.R" for t in _TOES),
}
ARM_BONES = ("upperarm", "lowerarm", "wrist", "metacarpal", "finger")
FOOT_BONES = ("foot", "toe")
# Segments whose rest direction differs between Anny's A-pose and SMPL's T-pose: (bone, child, T-pose dir).
_ARM_SEGMENTS = tuple(
    (f"{b}.{s}", f"{c}.{s}", sign)
    for s, sign in (("L", 1.0), ("R", -1.0))
    for b, c in (("upperarm01", "lowerarm01"), ("lowerarm01", "wrist"), ("wrist", "finger3-1"))
)


def _quiet_warp() -> None:
    """Anny pulls in warp-lang, which prints its banner to stdout (and would break `--json`)."""
    try:
        import warp

        warp.config.log_level = warp.LOG_ERROR
    except ImportError:  # plain torch skinning is Anny's fallback
        pass


def cache_dir() -> Path:
    """Where Anny's model cache lives: $ANNY_CACHE_DIR, else .cache/anny inside the checkout."""
    return Path(os.environ.get("ANNY_CACHE_DIR", str(ANNY_CACHE)))


@functools.cache
def _anny_model(topology: str):
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    _quiet_warp()
    import anny

    anny.paths.set_anny_cache_path(cache_dir())
    model = anny.Anny(topology=topology).to(torch.float32)
    model.eval()
    return model


def _upright_tpose(pelvis_height: float = 0.0) -> Pose:
    """One frame of the T-pose standing upright in the world (Z up), its pelvis at `pelvis_height`."""
    tpose = Pose(torch.zeros(1, 3), torch.eye(3).repeat(1, NUM_JOINTS, 1, 1))
    tpose.rotations[0, 0] = SMPL_TO_WORLD
    tpose.trans[0, 2] = pelvis_height
    return tpose


def _minimal_rotation(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Smallest rotation taking unit vector a onto unit vector b (both (3,), not opposite)."""
    v, c = torch.linalg.cross(a, b), torch.dot(a, b)
    k = torch.tensor([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return torch.eye(3) + k + k @ k / (1.0 + c)


class AnnyBody:
    """SMPL-22 poses on Anny; `display` is the 13.7k-vertex mesh, `scoring` the 1.2k one on the same rig."""

    name = "anny"

    def __init__(self) -> None:
        self._bones = list(_anny_model("anny").bone_labels)
        parents = _anny_model("anny").bone_parents
        self._bone_index = {b: i for i, b in enumerate(self._bones)}
        # The nearest mapped ancestor of each mapped bone, whose offset O_p enters D_c.
        owner = {b: j for j, bones in BONE_MAP.items() for b in bones}
        self._targets = [(self._bone_index[b], INDEX[j]) for j, bones in BONE_MAP.items() for b in bones]
        self._parent_joint = []
        for bone_i, _ in self._targets:
            p = parents[bone_i]
            while p > 0 and self._bones[p] not in owner:
                p = parents[p]
            self._parent_joint.append(INDEX[owner[self._bones[p]]] if bone_i > 0 else None)
        self._bone_joint = owning_joints(self._bones, list(parents), {b: INDEX[j] for b, j in owner.items()})

    # --- rest state per body shape ---------------------------------------------------------------

    @functools.lru_cache(maxsize=16)
    def _rest(self, phenotype: Phenotype) -> dict[str, torch.Tensor]:
        with torch.no_grad():
            out = _anny_model("anny")(None, phenotype_kwargs=phenotype.as_dict())
        return {"heads": out["rest_bone_poses"][0, :, :3, 3], "vertices": out["rest_vertices"][0]}

    @functools.lru_cache(maxsize=16)
    def _offsets(self, phenotype: Phenotype) -> dict[str, torch.Tensor]:
        """O per Anny bone name (identity where absent)."""
        heads = self._rest(phenotype)["heads"]
        out = {}
        for bone, child, sign in _ARM_SEGMENTS:
            d = heads[self._bone_index[child]] - heads[self._bone_index[bone]]
            out[bone] = _minimal_rotation(d / d.norm(), torch.tensor([sign, 0.0, 0.0]))
        return out

    def _joint_offset(self, phenotype: Phenotype) -> torch.Tensor:
        """(22, 3, 3) O of the Anny bone each SMPL joint drives (the arms only differ from identity)."""
        o = self._offsets(phenotype)
        return torch.stack([o.get(BONE_MAP[j][0], torch.eye(3)) for j in JOINTS])

    @functools.lru_cache(maxsize=16)
    def _rig(self, phenotype: Phenotype, topology: Topology) -> JointBlendRig:
        """The fast path's linear map for one body shape and topology (see core.body.skinning)."""
        model = _anny_model(TOPOLOGIES[topology])
        with torch.no_grad():
            rest = model(None, phenotype_kwargs=phenotype.as_dict())
        frames = SMPL_TO_WORLD.T @ self._joint_offset(phenotype)  # C^T O_j, see core.body.skinning
        return joint_blend_rig(rest["rest_vertices"][0], rest["rest_bone_poses"][0], model.reference_bone_orientations,
                               list(model.bone_parents), self._bone_joint, frames,
                               model.vertex_bone_weights, model.vertex_bone_indices)

    # --- public API -------------------------------------------------------------------------------

    def anny_pose(self, pose: Pose, phenotype: Phenotype = Phenotype()) -> torch.Tensor:
        """(B, 104, 4, 4) Anny local-ref bone deltas for SMPL-22 poses."""
        rot = pose.rotations.to(torch.float32)
        c = SMPL_TO_WORLD
        o = self._joint_offset(phenotype)
        world = c @ rot @ c.T  # each local rotation in world-aligned axes
        world[:, 0] = rot[:, 0] @ c.T  # the root maps Anny's rest frame (= C of SMPL's) into the world
        deltas = torch.eye(4).repeat(pose.batch, len(self._bones), 1, 1)
        for (bone_i, joint_i), parent_j in zip(self._targets, self._parent_joint):
            left = o[parent_j].T if parent_j is not None else torch.eye(3)
            deltas[:, bone_i, :3, :3] = left @ world[:, joint_i] @ o[joint_i]
        deltas[:, 0, :3, 3] = pose.trans.to(torch.float32)
        return deltas

    @functools.lru_cache(maxsize=8)
    def _vertices_of(self, bones: tuple[str, ...], topology: Topology) -> np.ndarray:
        model = _anny_model(TOPOLOGIES[topology])
        main = model.vertex_bone_indices.gather(1, model.vertex_bone_weights.argmax(1, keepdim=True))[:, 0]
        labels = list(model.bone_labels)
        return np.array([labels[b].startswith(bones) for b in main.tolist()])

    def arm_vertices(self, topology: Topology = "scoring") -> np.ndarray:
        """(V,) True where a vertex moves mostly with an arm's bones (upper arm to fingertips)."""
        return self._vertices_of(ARM_BONES, topology)

    def foot_vertices(self, topology: Topology = "scoring") -> np.ndarray:
        """(V,) True where a vertex moves mostly with a foot's bones (ankle to toes)."""
        return self._vertices_of(FOOT_BONES, topology)

    def faces(self, topology: Topology = "display") -> torch.Tensor:
        """(F, 3) triangles of a topology's mesh."""
        return _anny_model(TOPOLOGIES[topology]).faces

    def forward(self, pose: Pose, phenotype: Phenotype = Phenotype(), topology: Topology = "display") -> BodyOutput:
        """Posed mesh and joints; equals forward_anny, at a fraction of its cost (differentiable in the pose)."""
        trans, rot = pose.trans.float(), pose.rotations.float()
        joints, world = self.skeleton(phenotype).forward_kinematics(trans, rot)
        vertices = self._rig(phenotype, topology).pose(world, trans)
        return BodyOutput(vertices, joints, self.faces(topology))

    def forward_anny(self, pose: Pose, phenotype: Phenotype = Phenotype(),
                     topology: Topology = "display") -> BodyOutput:
        """The same through Anny's own model (blend shapes, 104-bone chain, skinning on every call): the
        reference the fast forward is tested and benchmarked against."""
        model = _anny_model(TOPOLOGIES[topology])
        out = model(self.anny_pose(pose, phenotype), phenotype_kwargs=phenotype.as_dict())
        joints, _ = self.skeleton(phenotype).forward_kinematics(pose.trans.float(), pose.rotations.float())
        return BodyOutput(out["vertices"], joints, model.faces)

    @functools.lru_cache(maxsize=16)
    def skeleton(self, phenotype: Phenotype = Phenotype()) -> Skeleton:
        """Rest offsets from Anny's own bone heads in the T-pose (so FK matches the mesh)."""
        from core.body.skeleton import PARENTS

        tpose = _upright_tpose()  # so T-pose offsets come out in SMPL axes via C^T
        with torch.no_grad():
            out = _anny_model("anny")(self.anny_pose(tpose, phenotype), phenotype_kwargs=phenotype.as_dict())
        heads = out["bone_poses"][0, :, :3, 3]
        joints = torch.stack([heads[[self._bone_index[b] for b in BONE_MAP[j]]].mean(0) for j in JOINTS])
        offsets = torch.zeros(NUM_JOINTS, 3)
        for j in range(1, NUM_JOINTS):
            offsets[j] = SMPL_TO_WORLD.T @ (joints[j] - joints[PARENTS[j]])
        return Skeleton(offsets)

    @functools.lru_cache(maxsize=16)
    def toe_tip(self, side: str, phenotype: Phenotype = Phenotype()) -> tuple[np.ndarray, float]:
        """The tip of one foot's toes (its foremost vertex): (3,) its offset from the ball (`side`_foot)
        joint in SMPL axes, the frame that joint turns, and its height over the floor standing flat."""
        tpose = _upright_tpose(self.standing_pelvis_height(phenotype))
        with torch.no_grad():
            out = self.forward(tpose, phenotype, topology="scoring")
        v, j = out.vertices[0].double().numpy(), out.joints[0].double().numpy()
        ball, other = j[INDEX[f"{side}_foot"]], j[INDEX[f"{'right' if side == 'left' else 'left'}_foot"]]
        feet = v[self.foot_vertices("scoring")]
        mine = feet[np.linalg.norm(feet - ball, axis=1) < np.linalg.norm(feet - other, axis=1)]
        tip = mine[np.argmin(mine[:, 1])]  # SMPL's forward is the world's -y, upright
        return SMPL_TO_WORLD.double().numpy().T @ (tip - ball), float(tip[2])

    @functools.lru_cache(maxsize=16)
    def standing_pelvis_height(self, phenotype: Phenotype = Phenotype()) -> float:
        tpose = _upright_tpose()
        with torch.no_grad():
            lowest = self.forward(tpose, phenotype).vertices[0, :, 2].min().item()
        log.info("Anny %s: pelvis at %.3f m puts the soles on the floor", astuple(phenotype), -lowest)
        return -lowest


@functools.cache
def anny_body() -> AnnyBody:
    """The process-wide Anny backend (model data loads once)."""
    return AnnyBody()
