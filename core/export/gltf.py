"""A motion as a skinned binary glTF 2.0 (GLB): Anny's display mesh, the SMPL-22 skeleton, the animation.

Layout: nodes 0-21 are the joints in core.body.skeleton.JOINTS order (node i is skin joint i, node 0
the pelvis and skeleton root), node 22 the skinned mesh; both roots sit in the scene. Y-up as glTF
requires (core.export.yup: SMPL's body axes are the world axes, so the T-pose's joint frames are the
identity and the animation's local rotations are SMPL's own). Node translations are the body's rest
offsets; their default rotations hold the bind pose (Anny's A-pose, see core.export.skin), which the
inverse bind matrices invert. One animation, linear keys at the motion's frame times: the pelvis
translation and every joint's rotation. Written with numpy + json + struct: the format is small.
"""

from __future__ import annotations

import json
import struct

import numpy as np
from scipy.spatial.transform import Rotation

from core.body.anny_body import anny_body
from core.body.model import Phenotype
from core.body.skeleton import JOINTS, NUM_JOINTS, PARENTS, Skeleton
from core.data.motion import Motion
from core.export.skin import SkinBinding, anny_skin_binding
from core.export.yup import YUP_FROM_ZUP, motion_to_yup

_COMPONENT = {np.dtype(np.float32): 5126, np.dtype(np.uint8): 5121, np.dtype(np.uint16): 5123,
              np.dtype(np.uint32): 5125}
_TYPE = {1: "SCALAR", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
MESH_NODE = NUM_JOINTS


class _Binary:
    """The BIN chunk, its buffer views and accessors, one view per accessor."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, data: np.ndarray, target: int | None = None, bounds: bool = False) -> int:
        """Append (count, n) or (count,) data; returns its accessor index."""
        flat = data.reshape(len(data), -1)
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": flat.nbytes}
        if target is not None:
            view["target"] = target
        self.blob += flat.tobytes()
        self.blob += b"\0" * (-len(self.blob) % 4)  # every view starts 4-byte aligned
        accessor = {"bufferView": len(self.views), "componentType": _COMPONENT[flat.dtype],
                    "count": len(flat), "type": _TYPE[flat.shape[1]]}
        if bounds:  # required for POSITION and animation inputs
            accessor |= {"min": flat.min(0).tolist(), "max": flat.max(0).tolist()}
        self.views.append(view)
        self.accessors.append(accessor)
        return len(self.accessors) - 1


def _yup_block() -> np.ndarray:
    y = np.eye(4)
    y[:3, :3] = YUP_FROM_ZUP
    return y


def _bind_locals(binding: SkinBinding) -> np.ndarray:
    """(22, 3, 3) local joint rotations of the bind pose, in the Y-up world's joint frames."""
    glob = YUP_FROM_ZUP @ binding.bind[:, :3, :3]
    return np.stack([glob[j] if j == 0 else glob[PARENTS[j]].T @ glob[j] for j in range(NUM_JOINTS)])


def _quaternions(rot: np.ndarray) -> np.ndarray:
    """(T, 22, 3, 3) -> (T, 22, 4) xyzw, each joint's keys on one hemisphere so interpolation never flips."""
    q = Rotation.from_matrix(rot.reshape(-1, 3, 3)).as_quat().reshape(*rot.shape[:2], 4)
    step = np.where(np.sum(q[1:] * q[:-1], axis=-1) < 0, -1.0, 1.0)
    sign = np.concatenate([np.ones((1, q.shape[1])), np.cumprod(step, axis=0)])
    return q * sign[..., None]


def _normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # area-weighted
    n = np.zeros_like(vertices)
    np.add.at(n, faces, face_n[:, None, :])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 1e-12, n / np.maximum(length, 1e-12), [0.0, 1.0, 0.0])


def _weights32(weights: np.ndarray) -> np.ndarray:
    """float32 weights whose sum is 1 to float32 precision (the validator checks it)."""
    w = weights.astype(np.float32)
    w[:, 0] = (1.0 - w[:, 1:].astype(np.float64).sum(1)).astype(np.float32)
    return w


def _mesh(bin_: _Binary, binding: SkinBinding) -> dict:
    verts = binding.vertices @ YUP_FROM_ZUP.T
    faces = binding.faces.astype(np.uint16 if len(verts) <= 65535 else np.uint32)
    attributes = {
        "POSITION": bin_.add(verts.astype(np.float32), _ARRAY_BUFFER, bounds=True),
        "NORMAL": bin_.add(_normals(verts, binding.faces).astype(np.float32), _ARRAY_BUFFER),
        "JOINTS_0": bin_.add(binding.joints.astype(np.uint8), _ARRAY_BUFFER),
        "WEIGHTS_0": bin_.add(_weights32(binding.weights), _ARRAY_BUFFER),
    }
    indices = bin_.add(faces.reshape(-1), _ELEMENT_ARRAY_BUFFER)
    return {"name": "anny", "primitives": [{"attributes": attributes, "indices": indices, "material": 0}]}


def _animation(bin_: _Binary, motion: Motion) -> dict:
    trans, rot = motion_to_yup(motion)
    times = bin_.add((np.arange(len(motion)) / motion.fps).astype(np.float32), bounds=True)
    outputs = [bin_.add(trans.astype(np.float32))]
    targets = [(0, "translation")]
    quats = _quaternions(rot).astype(np.float32)
    for j in range(NUM_JOINTS):
        outputs.append(bin_.add(np.ascontiguousarray(quats[:, j])))
        targets.append((j, "rotation"))
    samplers = [{"input": times, "output": out, "interpolation": "LINEAR"} for out in outputs]
    channels = [{"sampler": i, "target": {"node": node, "path": path}} for i, (node, path) in enumerate(targets)]
    return {"name": "motion", "samplers": samplers, "channels": channels}


def _nodes(binding: SkinBinding, skeleton: Skeleton) -> list[dict]:
    local = Rotation.from_matrix(_bind_locals(binding)).as_quat()
    offsets = skeleton.offsets.double().numpy()
    offsets[0] = YUP_FROM_ZUP @ binding.bind[0, :3, 3]
    nodes = [{"name": JOINTS[j], "translation": offsets[j].tolist(), "rotation": local[j].tolist()}
             for j in range(NUM_JOINTS)]
    for j in range(1, NUM_JOINTS):
        nodes[PARENTS[j]].setdefault("children", []).append(j)
    nodes.append({"name": "body", "mesh": 0, "skin": 0})
    return nodes


def gltf_document(motion: Motion, phenotype: Phenotype | None = None) -> tuple[dict, bytes]:
    """The glTF JSON and its binary buffer for a motion on an Anny body shape (the motion's own when None)."""
    phenotype = motion.phenotype if phenotype is None else phenotype
    binding = anny_skin_binding(phenotype)
    bin_ = _Binary()
    mesh = _mesh(bin_, binding)
    ibm = np.linalg.inv(_yup_block() @ binding.bind)
    ibm_accessor = bin_.add(ibm.transpose(0, 2, 1).reshape(NUM_JOINTS, 16).astype(np.float32))  # column-major
    animation = _animation(bin_, motion)
    doc = {
        "asset": {"version": "2.0", "generator": "scenemotion",
                  "extras": {"fps": motion.fps, "frames": len(motion), "body": phenotype.as_meta()}},
        "scene": 0,
        "scenes": [{"name": "scenemotion", "nodes": [0, MESH_NODE]}],
        "nodes": _nodes(binding, anny_body().skeleton(phenotype)),
        "meshes": [mesh],
        "materials": [{"name": "body", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.7, 0.62, 1.0],
                                                                  "metallicFactor": 0.0, "roughnessFactor": 0.8}}],
        "skins": [{"name": "smpl22", "joints": list(range(NUM_JOINTS)), "skeleton": 0,
                   "inverseBindMatrices": ibm_accessor}],
        "animations": [animation],
        "accessors": bin_.accessors,
        "bufferViews": bin_.views,
        "buffers": [{"byteLength": len(bin_.blob)}],
    }
    return doc, bytes(bin_.blob)


def glb_bytes(motion: Motion, phenotype: Phenotype | None = None) -> bytes:
    """The whole .glb file: 12-byte header, JSON chunk (space-padded), BIN chunk (zero-padded)."""
    doc, blob = gltf_document(motion, phenotype)
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<I4s", len(text), b"JSON") + text + struct.pack("<I4s", len(blob), b"BIN\0") + blob
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks
