"""Versioned dataset files written by `scenemotion data poses|motions|paths`.

Each dataset is one npz (ragged data flattened with offsets) and a JSON card beside it: the
generator version, the seed, the split and its room seeds, counts, the action/label table and the
command that regenerates it. Same seed, count and split, same arrays.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from core.data.actions import ACTION_TABLE, ACTIONS
from core.data.motion import FPS, Motion
from core.errors import UserError
from core.fileio import write_atomically
from core.scene import labels as L

GENERATOR_VERSION = 1
KINDS = ("poses", "motions", "paths")
SPLITS = ("train", "test")
SNAP = 0.45  # m from a standing spot to the walkable floor a route may start from


def _rng(seed: int, split: str) -> np.random.Generator:
    # Train and test draw from separate streams of the same seed, so they never share a sample.
    return np.random.default_rng([seed, SPLITS.index(split)])


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def _card(kind: str, seed: int, split: str, count: int, summary: dict, extra: dict | None = None) -> dict:
    return {"kind": kind, "generator_version": GENERATOR_VERSION, "seed": seed, "split": split, "count": count,
            "regenerate": f"scenemotion data {kind} --seed {seed} --count {count} --split {split} --out DIR",
            "actions": list(ACTIONS), "action_table": ACTION_TABLE, "labels": list(L.MPCAT40),
            "world": "metres, Z up, floor at z=0; SMPL-22 axis-angle (AMASS root_orient + pose_body)",
            "summary": summary, **(extra or {})}


# --- poses ------------------------------------------------------------------------------------


def pose_dataset(seed: int, count: int, split: str = "train") -> tuple[dict[str, np.ndarray], dict]:
    from core.data.static_poses import sample_poses

    rng = _rng(seed, split)
    per = [count // len(ACTIONS) + (i < count % len(ACTIONS)) for i in range(len(ACTIONS))]
    poses = [p for action, n in zip(ACTIONS, per) if n for p in sample_poses(action, n, rng)]
    rot = np.stack([Rotation.from_matrix(p.rotations).as_rotvec() for p in poses]).astype(np.float32)
    arrays = {"action": np.array([p.action for p in poses]), "rotations": rot,
              "pelvis_height": np.array([p.pelvis_height for p in poses], np.float32),
              "support_height": np.array([p.support_height for p in poses], np.float32),
              "params": np.array([json.dumps(p.params, default=float) for p in poses])}
    summary = {"per_action": dict(Counter(arrays["action"].tolist()))}
    return arrays, _card("poses", seed, split, count, summary, {
        "frame": "canonical: upright poses face +x, lying poses lie along +x; pelvis over the origin",
        "fields": {"rotations": "(N, 22, 3) axis-angle, [0] root_orient", "pelvis_height": "above the support",
                   "support_height": "seat or mattress top, 0 for the floor"}})


# --- motions ----------------------------------------------------------------------------------


def _room_planner(scene):
    """A path planner for one room: human-like routes between two points on walkable floor."""
    from core.data.paths import sample_routes
    from core.scene.grid import FloorGrid, walkable
    from core.scene.queries import SceneQueries

    q = SceneQueries(scene)
    grid = FloorGrid.for_scene(scene)
    mask = walkable(q, grid)

    free = np.argwhere(mask)

    def snap(xy: np.ndarray) -> np.ndarray | None:
        # A person standing up from a seat is closer to it than walking clearance allows: the route
        # starts from the nearest walkable cell, at most SNAP metres away.
        ij = grid.cell_of(xy)
        if mask[tuple(ij)]:
            return ij
        d = np.linalg.norm(grid.center_of(free) - xy, axis=1)
        return free[d.argmin()] if d.min() <= SNAP else None

    def plan(rng: np.random.Generator) -> Callable:
        def route(a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
            ia, ib = snap(a), snap(b)
            if ia is None or ib is None or np.array_equal(ia, ib):
                return None
            try:
                routes = sample_routes(grid, mask, ia, ib, rng, k=1)
            except ValueError:  # unreachable
                return None
            if not routes:
                return None
            return np.concatenate([a[None], routes[0].points, b[None]])  # exact ends: the standing spots
        return route

    return grid, mask, plan


def _anchors(scene, grid, mask, rng: np.random.Generator, n: int):
    from core.data.segments import floor_anchor, seat_anchor

    free = grid.centers()[mask]
    seats = [o for o in scene.seats()]
    beds = [o for o in seats if o.label in (L.BED, L.SOFA)]
    out = []
    for _ in range(n):
        action = str(rng.choice(["sit", "lie", "stand", "squat"], p=[0.35, 0.2, 0.3, 0.15]))
        if action == "sit" and seats:
            out.append(seat_anchor(seats[rng.integers(len(seats))], "sit", rng))
        elif action == "lie" and beds:
            out.append(seat_anchor(beds[rng.integers(len(beds))], "lie", rng))
        else:  # no seat or bed in this room: stand instead
            floor_action = "stand" if action in ("sit", "lie") else action
            out.append(floor_anchor(free[rng.integers(len(free))], floor_action, rng))
    return out


def room_motions(scene, count: int, rng: np.random.Generator, max_tries: int = 6) -> list[Motion]:
    """`count` segments between random anchors of one room (anchors with no way between are redrawn)."""
    from core.data.segments import segment

    grid, mask, planner = _room_planner(scene)
    out: list[Motion] = []
    for _ in range(count * max_tries):
        if len(out) == count:
            break
        start, goal = _anchors(scene, grid, mask, rng, 2)
        m = segment(start, goal, planner(rng), rng)
        if m is not None and m.meta["path_length_m"] > 0.5:
            m.meta["scene"] = scene.source
            out.append(m)
    return out


def pack_motions(motions: list[Motion]) -> dict[str, np.ndarray]:
    lengths = np.array([len(m) for m in motions])
    return {"trans": np.concatenate([m.trans for m in motions]),
            "rotations": np.concatenate([m.rotations for m in motions]),
            "actions": np.concatenate([m.actions for m in motions]),
            "offsets": np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
            "meta": np.array([json.dumps(m.meta, default=float) for m in motions]),
            "mocap_frame_rate": np.float32(FPS)}


def unpack_motions(arrays: dict[str, np.ndarray]) -> list[Motion]:
    off = arrays["offsets"]
    fps = float(arrays["mocap_frame_rate"])
    return [Motion(arrays["trans"][a:b], arrays["rotations"][a:b], fps, arrays["actions"][a:b],
                   json.loads(str(meta))) for a, b, meta in zip(off[:-1], off[1:], arrays["meta"])]


def motion_dataset(seed: int, count: int, split: str = "train", per_room: int = 10,
                   progress: Callable[[int, int], None] | None = None) -> tuple[dict[str, np.ndarray], dict]:
    from core.scene.procedural import TEST_SEEDS, TRAIN_SEEDS, generate_room

    rng = _rng(seed, split)
    seeds = TRAIN_SEEDS if split == "train" else TEST_SEEDS
    rooms, motions = [], []
    while len(motions) < count:
        room_seed = int(seeds[rng.integers(len(seeds))])
        rooms.append(room_seed)
        motions += room_motions(generate_room(room_seed), min(per_room, count - len(motions)), rng)
        if progress:
            progress(len(motions), count)
    arrays = pack_motions(motions)
    frames = int(arrays["offsets"][-1])
    summary = {"frames": frames, "hours": frames / FPS / 3600, "rooms": len(rooms),
               "frames_per_action": dict(Counter(arrays["actions"].tolist()))}
    return arrays, _card("motions", seed, split, count, summary, {"room_seeds": rooms, "fps": FPS})


# --- paths ------------------------------------------------------------------------------------


def path_dataset(seed: int, count: int, split: str = "train") -> tuple[dict[str, np.ndarray], dict]:
    """`count` rooms, 3 start/goal pairs each, 5 routes per pair."""
    from core.data.paths import make_path_dataset, split_seeds

    seeds = split_seeds(split, count) if split == "test" else [
        int(s) for s in _rng(seed, split).choice(100_000, size=count, replace=False)]
    arrays, summary = make_path_dataset(seeds, rng_seed=seed)
    return arrays, _card("paths", seed, split, count, summary, {"room_seeds": seeds})


BUILDERS = {"poses": pose_dataset, "motions": motion_dataset, "paths": path_dataset}


def write_dataset(kind: str, out: str | Path, seed: int, count: int, split: str = "train", **kw) -> Path:
    """Build and write `<out>/<kind>_<split>.npz` + `.json`; returns the card's path."""
    if kind not in KINDS:
        raise UserError(f"dataset kind {kind!r} is not one of {', '.join(KINDS)}.")
    if split not in SPLITS:
        raise UserError(f"--split {split!r} is not one of {', '.join(SPLITS)}.")
    if count < 1:
        raise UserError(f"--count {count} must be at least 1.")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out} exists and is not a folder.")
    out.mkdir(parents=True, exist_ok=True)
    arrays, card = BUILDERS[kind](seed, count, split, **kw)
    stem = out / f"{kind}_{split}"
    card["files"] = {"data": stem.with_suffix(".npz").name}
    write_atomically({stem.with_suffix(".npz"): _npz_bytes(arrays),
                      stem.with_suffix(".json"): json.dumps(card, indent=2, default=float).encode()})
    return stem.with_suffix(".json")
