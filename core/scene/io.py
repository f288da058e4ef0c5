"""Scene files: load a user's mesh into the world frame (metres, Z up, floor at z = 0), save GLB/PLY.

Every decision the loader takes (up axis, units, floor height, where labels came from) is written as
one sentence into `Normalisation.notes`, so the CLI and the studio can tell the user what happened.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import trimesh
from scipy import sparse
from scipy.sparse import csgraph

from core.errors import UserError
from core.fileio import write_atomically
from core.scene import labels as L
from core.scene.scene import Door, Normalisation, Scene, SceneObject
from core.scene.solid import make_solid

FORMATS = {".ply": "PLY", ".obj": "OBJ", ".glb": "GLB", ".gltf": "GLTF", ".stl": "STL"}
NAME_KIND = {"OBJ": "object", "GLB": "node", "GLTF": "node"}  # what a format calls its named parts
CONVENTION_UP = {"PLY": "z", "STL": "z", "OBJ": "y", "GLB": "y", "GLTF": "y"}  # OBJ: as Blender exports
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
UNIT_NAMES = {1.0: "metres", 0.01: "centimetres", 0.001: "millimetres"}

# Proper rotations (det +1) taking each signed source up axis to +Z; rows map old coordinates to new.
TO_Z_UP: dict[str, np.ndarray] = {
    "z": np.eye(3),
    "-z": np.diag([1.0, -1.0, -1.0]),
    "y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),  # glTF -> Blender: (x, y, z) -> (x, -z, y)
    "-y": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),
    "x": np.array([[0.0, 0, -1], [0, 1, 0], [1, 0, 0]]),
    "-x": np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]),
}

FACING_COS = 0.9  # a face "faces" an axis when its unit normal is within ~25 degrees of it
UP_DOMINANCE = 2.0  # the up axis's net facing area must beat every other axis by this factor...
UP_MIN_SHARE = 0.1  # ...and be at least this share of all surface area
RESTING_MIN_PARTS = 4  # the resting-parts rule needs at least this many separate parts...
RESTING_DOMINANCE = 1.5  # ...and its axis must beat every other by this factor
RESTING_TOLERANCE = 0.002  # parts "share a level" within this share of the largest extent
THIN_RATIO = 0.5  # the bbox is "obviously" thinnest along an axis below this share of the next one
TYPICAL_EXTENT_M = 5.0  # unit detection picks the scale that makes the scene about room-sized
FLOOR_BIN_M = 0.02
FLOOR_BAND_SHARE, FLOOR_BAND_MIN_M = 0.25, 0.3  # the floor lies in the bottom quarter (>= 0.3 m) of the scene
FLOOR_MIN_AREA_M2, FLOOR_MIN_SHARE = 0.5, 0.1  # ...and covers this much area (of the XY bbox area)
FLOOR_EXACT_M = 1e-4  # a floor this close to z = 0 is left alone, so saved scenes reload bit-exact
FLOOR_LABEL_M = 0.03  # upward faces this close to z = 0 are labelled floor by default

Part = tuple[tuple[str, ...], np.ndarray, np.ndarray]  # (candidate names, vertices, faces)


def load_scene(path: str | os.PathLike, up: str | None = None, units: str | None = None,
               name: str | None = None) -> Scene:
    """Load a PLY/OBJ/GLB/GLTF/STL mesh (+ optional label and scene sidecars) as a normalised Scene.

    `up` ("x", "y", "z", "-x", "-y", "-z") and `units` ("m", "cm", "mm") override the detection.
    Raises UserError for any file or parameter the user has to fix.
    """
    path = Path(path)
    fmt = _check_file(path)
    up = _parse_up(up)
    scale = _parse_units(units)
    label_file = _label_file(path)
    # A per-vertex label file counts the vertices in file order, so the mesh must not be split then.
    parts = _read_parts(path, fmt, split=label_file is None)
    vertices, faces = _concatenate(path, parts)
    normals, areas = _normals_areas(vertices, faces)
    if areas.sum() == 0:
        raise UserError(f"{path} has only degenerate triangles (no surface area); export the mesh again.")

    up, up_note = (up, _given_up_note(up)) if up else _detect_up(vertices, faces, normals, areas, fmt)
    vertices = vertices @ TO_Z_UP[up].T
    normals = normals @ TO_Z_UP[up].T
    scale, unit_note = (scale, _given_units_note(scale)) if scale else _detect_units(vertices)
    vertices *= scale
    floor_z = _find_floor(path, vertices, faces, normals, areas * scale**2)
    if abs(floor_z) > FLOOR_EXACT_M:
        vertices[:, 2] -= floor_z
        floor_note = f"Moved the floor from z={floor_z:.2f} m to z=0."
    else:
        floor_z, floor_note = 0.0, "The floor is already at z=0."
    labels, label_note = _labels(label_file, NAME_KIND.get(fmt, "part"), parts, vertices, faces, normals)

    sidecar = _read_sidecar(path)
    vertices, faces = vertices.astype(np.float32), faces.astype(np.int32)
    return Scene(
        name=name or sidecar.get("name") or path.stem,
        vertices=vertices,
        faces=faces,
        labels=labels,
        normalisation=Normalisation(up_axis=up, unit_scale=scale, floor_offset=float(floor_z),
                                    notes=(up_note, unit_note, floor_note, label_note)),
        objects=sidecar.get("objects", ()),
        doors=sidecar.get("doors", ()),
        solid=make_solid(vertices, faces),
        source=str(path),
    )


def save_glb(parts: list[tuple[str, np.ndarray, np.ndarray]], path: str | os.PathLike,
             objects: Iterable[SceneObject] = (), doors: Iterable[Door] = (),
             name: str | None = None) -> None:
    """Write Z-up metre parts as a Y-up GLB (the glTF convention), one named node per part.

    A `<stem>.scene.json` sidecar keeps the objects, doors and name, which GLB has no place for.
    """
    names = [n for n, _, _ in parts]
    if not parts or len(set(names)) != len(names) or not all(names):
        raise ValueError(f"save_glb: parts need unique, non-empty node names, got {names}")
    glb = trimesh.Scene()
    for node, vertices, faces in parts:
        # v @ R undoes v @ R.T, the Y-up -> Z-up rotation the loader applies.
        mesh = trimesh.Trimesh(np.asarray(vertices, np.float64) @ TO_Z_UP["y"],
                               np.asarray(faces, np.int64), process=False)
        glb.add_geometry(mesh, node_name=node, geom_name=node)
    path = Path(path)
    write_atomically({path: glb.export(file_type="glb"),
                _sidecar_path(path): _sidecar_bytes(objects, doors, name)})


def save_ply(scene: Scene, path: str | os.PathLike) -> None:
    """Write the scene mesh as PLY with `<stem>.labels.npy` and the `<stem>.scene.json` sidecar."""
    path = Path(path)
    mesh = trimesh.Trimesh(scene.vertices, scene.faces, process=False)
    labels = io.BytesIO()
    np.save(labels, scene.labels.astype(np.uint8))
    # The sidecar is always rewritten so a stale one never attaches old objects to this mesh.
    write_atomically({path: mesh.export(file_type="ply"),
                _stem_path(path, ".labels.npy"): labels.getvalue(),
                _sidecar_path(path): _sidecar_bytes(scene.objects, scene.doors, scene.name)})


# ---- reading and validating ----------------------------------------------------------------------

def _check_file(path: Path) -> str:
    if not path.is_file():
        raise UserError(f"{path} does not exist (or is not a file); check the path.")
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise UserError(f"{path} has an unsupported format {path.suffix!r}; convert it to PLY, OBJ, GLB, GLTF or STL.")
    if path.stat().st_size == 0:
        raise UserError(f"{path} is empty; export the mesh again.")
    return fmt


def _reason(exc: Exception) -> str:
    """An exception as a short clause for a one-sentence message."""
    lines = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {lines[0]}" if lines else type(exc).__name__


def _parse_up(up: str | None) -> str | None:
    if up is None:
        return None
    key = up.strip().lower().removeprefix("+")
    if key not in TO_Z_UP:
        raise UserError(f"up={up!r} is not an axis; use one of x, y, z, -x, -y, -z.")
    return key


def _parse_units(units: str | None) -> float | None:
    if units is None:
        return None
    if units.strip().lower() not in UNITS:
        raise UserError(f"units={units!r} is not supported; use m, cm or mm.")
    return UNITS[units.strip().lower()]


def _read_parts(path: Path, fmt: str, split: bool) -> list[Part]:
    options = {"split_objects": split, "split_groups": split, "maintain_order": not split} if fmt == "OBJ" else {}
    try:
        # process=False keeps vertices in file order, which per-vertex label files rely on.
        loaded = trimesh.load(path, force=None, process=False, **options)
    except Exception as exc:  # trimesh raises anything from ValueError to IndexError on a bad file
        raise UserError(f"{path} could not be read as a {fmt} mesh ({_reason(exc)}); "
                        f"check that it is a valid {fmt} file.") from exc
    if isinstance(loaded, trimesh.Trimesh):
        return [((), np.asarray(loaded.vertices, np.float64), np.asarray(loaded.faces, np.int64))]
    if not isinstance(loaded, trimesh.Scene):
        return []  # a point cloud or line drawing: no triangles
    return _flatten(loaded)


def _flatten(scene: trimesh.Scene) -> list[Part]:
    """Each mesh node in the scene frame, keeping its node and mesh names for labelling."""
    order = {key: i for i, key in enumerate(scene.geometry)}  # file order; graph order is not stable
    nodes = sorted(scene.graph.nodes_geometry, key=lambda n: (order[scene.graph[n][1]], n))
    parts = []
    for node in nodes:
        transform, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        if not isinstance(geom, trimesh.Trimesh):
            continue
        faces = np.asarray(geom.faces, np.int64)
        if np.linalg.det(transform[:3, :3]) < 0:
            faces = faces[:, ::-1]  # a mirroring node would otherwise turn every normal inside out
        vertices = trimesh.transform_points(np.asarray(geom.vertices, np.float64), transform)
        parts.append(((node, geom_name), vertices, faces))
    return parts


def _concatenate(path: Path, parts: list[Part]) -> tuple[np.ndarray, np.ndarray]:
    if not parts or sum(len(f) for _, _, f in parts) == 0:
        raise UserError(f"{path} contains no triangles (it may be a point cloud, lines or not a mesh); "
                        "export it as a triangle mesh.")
    offsets = np.cumsum([0] + [len(v) for _, v, _ in parts[:-1]])
    vertices = np.concatenate([v for _, v, _ in parts])
    faces = np.concatenate([f + o for (_, _, f), o in zip(parts, offsets)])
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise UserError(f"{path} has {int(bad.sum())} vertices with NaN or infinite coordinates; "
                        "repair the mesh or export it again.")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise UserError(f"{path} has faces that refer to missing vertices; repair the mesh or export it again.")
    return vertices, faces


def _normals_areas(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    double_area = np.linalg.norm(cross, axis=1)
    # Degenerate faces get a zero normal, so they never count as facing anywhere.
    normals = np.divide(cross, double_area[:, None], out=np.zeros_like(cross), where=double_area[:, None] > 0)
    return normals, double_area / 2


# ---- normalisation -------------------------------------------------------------------------------

def _rotation_clause(up: str) -> str:
    return "no rotation needed" if up == "z" else "rotated to Z-up"


def _given_up_note(up: str) -> str:
    return f"Up axis given as {up.upper()}; {_rotation_clause(up)}."


def _resting_up(vertices: np.ndarray, faces: np.ndarray) -> tuple[str, int] | None:
    """The signed axis along which the most separate parts share their lowest level (legs, walls and
    furniture all stand on the floor); None when the mesh has too few parts or no clear winner."""
    n = len(vertices)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    graph = sparse.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    count, part = csgraph.connected_components(graph, directed=False)
    used = np.zeros(n, bool)
    used[faces.ravel()] = True
    if len(np.unique(part[used])) < RESTING_MIN_PARTS:
        return None
    tol = RESTING_TOLERANCE * float(np.ptp(vertices[used], axis=0).max())
    scores = {}
    for axis in range(3):
        for sign in (1.0, -1.0):
            low = np.full(count, np.inf)
            np.minimum.at(low, part[used], sign * vertices[used, axis])
            low = low[np.isfinite(low)]
            scores[("" if sign > 0 else "-") + "xyz"[axis]] = int(np.bincount(((low - low.min()) / tol).astype(int)).max())
    ranked = sorted(scores.items(), key=lambda kv: -kv[1])
    (up, best), (_, second) = ranked[0], ranked[1]
    return (up, best) if best >= RESTING_MIN_PARTS - 1 and best >= RESTING_DOMINANCE * second else None


def _detect_up(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray, areas: np.ndarray,
               fmt: str) -> tuple[str, str]:
    convention = CONVENTION_UP[fmt]
    if fmt in ("GLB", "GLTF"):
        return convention, f"Detected Y-up (glTF convention); {_rotation_clause(convention)}."
    # Net area facing each axis: scans' floors and seat tops face up while opposite walls cancel;
    # closed solids cancel on every axis and fall through to the next rule.
    weighted = areas[:, None]
    net = ((normals > FACING_COS) * weighted).sum(axis=0) - ((normals < -FACING_COS) * weighted).sum(axis=0)
    best = int(np.argmax(np.abs(net)))
    runner_up = np.abs(np.delete(net, best)).max()
    if abs(net[best]) > UP_DOMINANCE * runner_up and abs(net[best]) >= UP_MIN_SHARE * areas.sum():
        up = ("-" if net[best] < 0 else "") + "xyz"[best]
        share = abs(net[best]) / areas.sum()
        return up, (f"Detected {up.upper()}-up (net {share:.0%} of the surface area faces that way, "
                    f"as floors and seats do); {_rotation_clause(up)}.")
    resting = _resting_up(vertices, faces)
    if resting is not None:
        up, count = resting
        return up, (f"Detected {up.upper()}-up ({count} separate parts rest on one level along it, as "
                    f"furniture stands on a floor); {_rotation_clause(up)}.")
    extent = np.ptp(vertices, axis=0)
    thin, middle = np.argsort(extent)[:2]
    if extent[thin] < THIN_RATIO * extent[middle]:
        up = "xyz"[thin]
        return up, (f"Detected {up.upper()}-up (the bounding box is thinnest along {up.upper()}); "
                    f"{_rotation_clause(up)}.")
    return convention, (f"Up axis unclear from the geometry; assumed {convention.upper()}-up "
                        f"(the {fmt} convention), {_rotation_clause(convention)}.")


def _given_units_note(scale: float) -> str:
    return f"Units given as {UNIT_NAMES[scale]}; " + ("kept as is." if scale == 1.0 else f"scaled by {scale:g}.")


def _detect_units(vertices: np.ndarray) -> tuple[float, str]:
    largest = float(np.ptp(vertices, axis=0).max())
    scales = np.array(list(UNIT_NAMES))
    scale = float(scales[np.argmin(np.abs(np.log(largest * scales / TYPICAL_EXTENT_M)))])
    if scale == 1.0:
        return scale, f"Units look like metres (largest extent {largest:.3g} m); kept as is."
    return scale, f"Detected {UNIT_NAMES[scale]} (largest extent {largest:.0f} units); scaled by {scale:g}."


def _find_floor(path: Path, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray,
                areas: np.ndarray) -> float:
    """Height of the largest upward-facing surface in the bottom of the scene."""
    low, high = vertices[:, 2].min(), vertices[:, 2].max()
    band = low + max(FLOOR_BAND_SHARE * (high - low), FLOOR_BAND_MIN_M)
    heights = vertices[faces, 2].mean(axis=1)
    keep = (normals[:, 2] > FACING_COS) & (heights <= band)
    heights, areas = heights[keep], areas[keep]
    bins = ((heights - low) // FLOOR_BIN_M).astype(np.int64)
    # Summing each bin with its neighbours keeps a slightly tilted or noisy scan floor in one peak.
    padded = np.pad(np.bincount(bins, weights=areas, minlength=1), 1)
    window = padded[:-2] + padded[1:-1] + padded[2:]
    peak = int(np.argmax(window))
    extent = np.ptp(vertices[:, :2], axis=0)
    needed = max(FLOOR_MIN_AREA_M2, FLOOR_MIN_SHARE * extent[0] * extent[1])
    if window[peak] < needed:
        raise UserError(f"{path} has no floor: no large upward-facing surface near its bottom; add a floor, "
                        "or pass its up axis and units if they were detected wrongly.")
    near = np.abs(bins - peak) <= 1
    # The area-weighted median, not the mean: a small raised top in the window (a stool's base plate)
    # must not lift a flat floor off its true height.
    h, a = heights[near], areas[near]
    order = np.argsort(h)
    cum = np.cumsum(a[order])
    return float(h[order][np.searchsorted(cum, cum[-1] / 2)])


# ---- labels and sidecars -------------------------------------------------------------------------

def _stem_path(path: Path, suffix: str) -> Path:
    return path.with_name(path.stem + suffix)


def _label_file(path: Path) -> Path | None:
    return next((p for p in (_stem_path(path, ".labels.npy"), _stem_path(path, ".labels.txt")) if p.is_file()), None)


def _labels(label_file: Path | None, kind: str, parts: list[Part], vertices: np.ndarray,
            faces: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, str]:
    if label_file is not None:
        return _read_label_file(label_file, len(vertices)), f"Labels from {label_file.name} beside the mesh."
    per_part = [next((lab for n in names if (lab := L.label_from_name(n)) is not None), -1) for names, _, _ in parts]
    labels = np.repeat(np.array(per_part, np.int64), [len(v) for _, v, _ in parts])
    unnamed = labels < 0
    floor = np.zeros(len(vertices), bool)
    floor[faces[normals[:, 2] > FACING_COS].ravel()] = True
    labels[unnamed] = np.where(floor & (np.abs(vertices[:, 2]) <= FLOOR_LABEL_M), L.FLOOR, L.MISC)[unnamed]
    named = sum(lab >= 0 for lab in per_part)
    if named == len(parts):
        note = f"Labels from {kind} names ({named} {kind}s)."
    elif named:
        note = (f"Labels from {kind} names for {named} of {len(parts)} {kind}s; the rest from geometry "
                "(upward faces at z=0 are floor, everything else misc).")
    else:
        note = (f"No label file or {kind} names of known classes; labelled upward faces at z=0 as floor "
                "and everything else as misc.")
    return labels.astype(np.uint8), note


def _read_label_file(label_file: Path, n_vertices: int) -> np.ndarray:
    try:
        if label_file.suffix == ".npy":
            labels = np.load(label_file, allow_pickle=False)
        else:
            labels = np.loadtxt(label_file, dtype=np.int64, ndmin=1)
    except (OSError, ValueError) as exc:
        raise UserError(f"{label_file} could not be read ({_reason(exc)}); "
                        "write one integer class id per vertex.") from exc
    labels = np.asarray(labels).ravel()
    if not np.issubdtype(labels.dtype, np.integer):
        raise UserError(f"{label_file} holds {labels.dtype} values; write one integer class id per vertex.")
    if len(labels) != n_vertices:
        raise UserError(f"{label_file} has {len(labels)} labels but the mesh has {n_vertices} vertices; "
                        "write one label per vertex, in the mesh's vertex order.")
    if len(labels) and (labels.min() < 0 or labels.max() >= len(L.MPCAT40)):
        raise UserError(f"{label_file} holds ids outside 0-{len(L.MPCAT40) - 1}; use mpcat40 class ids.")
    return labels.astype(np.uint8)


def _sidecar_path(path: Path) -> Path:
    return _stem_path(path, ".scene.json")


def _sidecar_bytes(objects: Iterable[SceneObject], doors: Iterable[Door], name: str | None) -> bytes:
    data = {
        "name": name,
        "objects": [{"name": o.name, "label": int(o.label), "bounds": np.asarray(o.bounds, float).tolist(),
                     "yaw": float(o.yaw), "seat_height": None if o.seat_height is None else float(o.seat_height)}
                    for o in objects],
        "doors": [{"center": np.asarray(d.center, float).tolist(), "normal": np.asarray(d.normal, float).tolist(),
                   "width": float(d.width)} for d in doors],
    }
    return json.dumps(data, indent=1).encode()


def _read_sidecar(path: Path) -> dict:
    """The sidecar's name, objects and doors (an absent sidecar gives {})."""
    sidecar = _sidecar_path(path)
    if not sidecar.is_file():
        return {}
    try:
        data = json.loads(sidecar.read_text())
        objects = tuple(SceneObject(name=str(o["name"]), label=int(o["label"]),
                                    bounds=np.asarray(o["bounds"], float).reshape(2, 3),
                                    yaw=float(o.get("yaw", 0.0)),
                                    seat_height=None if o.get("seat_height") is None else float(o["seat_height"]))
                        for o in data.get("objects", ()))
        doors = tuple(Door(center=np.asarray(d["center"], float).reshape(2),
                           normal=np.asarray(d["normal"], float).reshape(2), width=float(d["width"]))
                      for d in data.get("doors", ()))
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise UserError(f"{sidecar} is malformed ({_reason(exc)}); fix it or delete it.") from exc
    return {"name": data.get("name"), "objects": objects, "doors": doors}
