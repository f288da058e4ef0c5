"""Studio sessions: the scene reference, the whole request (actions, seeds, K, chosen alternatives, anchor
moves, painted masks) and the view, in one versioned JSON file written atomically.

The request is the session: the pipeline is deterministic per request, so reopening recomputes the
same anchors, paths and motion bit for bit. Floats are written with Python's round-tripping repr and
masks as packed bits, so nothing is rounded. Every way a file can be wrong is one UserError sentence.
"""

from __future__ import annotations

import base64
import binascii
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.body.model import Phenotype
from core.errors import UserError
from core.fileio import write_atomically
from core.pipeline import STAGES, AnchorEdit, Request, StageSettings
from core.planning.constraints import Constraint
from core.scene.builtin import BUILTINS
from core.scene.scene import Scene

FORMAT = "scenemotion-session"
VERSION = 2  # 2 added the body shape; a version-1 file is the default body
READS = (1, 2)
FLAGS = ("refine_anchors", "optimise_anchors", "refine_paths", "optimise_motion")


@dataclass(frozen=True)
class Session:
    scene: str  # a built-in name, procedural:TYPE:SEED or a mesh path (what resolve_scene takes)
    request: Request
    view: dict = field(default_factory=dict)  # camera and timeline, as the app wrote them


def scene_reference(scene: Scene) -> str:
    return scene.name if scene.name in BUILTINS else (scene.source or scene.name)


def autosave_path() -> Path:
    """The user config folder's autosave (XDG_CONFIG_HOME, else ~/.config)."""
    base = os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config"
    return Path(base) / "scenemotion" / "autosave.session.json"


def to_json(session: Session) -> str:
    r = session.request
    data = {
        "format": FORMAT, "version": VERSION, "scene": session.scene,
        "request": {
            "actions": list(r.actions),
            **{k: {"seed": s.seed, "samples": s.samples, "choice": list(s.choice)}
               for k in STAGES for s in [getattr(r, k)]},
            "edits": [{"index": e.index, "xy": list(e.xy), "yaw": e.yaw} for e in r.edits],
            "constraints": [{"mode": c.mode, "shape": list(np.shape(c.mask)),
                             "bits": base64.b64encode(np.packbits(np.asarray(c.mask, bool)).tobytes()).decode()}
                            for c in r.constraints],
            **{f: getattr(r, f) for f in FLAGS},
            "body": r.body.as_dict(),
        },
        "view": session.view,
    }
    return json.dumps(data, indent=1)


def save_session(path: str | Path, session: Session) -> Path:
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomically({path: to_json(session).encode()})
    except OSError as e:
        raise UserError(f"cannot save the session to {path} ({e.strerror or e}): choose a writable file.") from None
    return path


def _mask(c: dict) -> np.ndarray:
    shape = tuple(int(n) for n in c["shape"])
    bits = np.frombuffer(base64.b64decode(c["bits"], validate=True), np.uint8)
    count = int(np.prod(shape))
    if len(shape) != 2 or len(bits) != (count + 7) // 8:
        raise ValueError("mask size")
    return np.unpackbits(bits)[:count].astype(bool).reshape(shape)


def from_json(text: str, where: str = "the session") -> Session:
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise UserError(f"{where} is not a scenemotion session (not valid JSON); nothing was changed.") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise UserError(f"{where} is not a scenemotion session file; nothing was changed.")
    if data.get("version") not in READS:
        raise UserError(f"{where} is a version {data.get('version')!r} session and this studio reads versions "
                        f"{' and '.join(map(str, READS))}: open it with the scenemotion that wrote it; "
                        "nothing was changed.")
    try:
        r = data["request"]
        stages = [StageSettings(int(r[k]["seed"]), int(r[k]["samples"]), tuple(int(c) for c in r[k]["choice"]))
                  for k in STAGES]
        edits = tuple(AnchorEdit(int(e["index"]), (float(e["xy"][0]), float(e["xy"][1])), float(e["yaw"]))
                      for e in r["edits"])
        constraints = tuple(Constraint(_mask(c), str(c["mode"])) for c in r["constraints"])
        body = Phenotype(**{str(k): float(v) for k, v in r.get("body", {}).items()})
        request = Request(tuple(str(a) for a in r["actions"]), *stages, edits=edits, constraints=constraints,
                          **{f: bool(r[f]) for f in FLAGS}, body=body)
        scene, view = str(data["scene"]), dict(data.get("view") or {})
    except UserError as e:
        raise UserError(f"{where} is damaged ({e}); nothing was changed.") from None
    except (KeyError, TypeError, ValueError, IndexError, binascii.Error):
        raise UserError(f"{where} is damaged (a field is missing or malformed); nothing was changed.") from None
    return Session(scene, request, view)


def load_session(path: str | Path) -> Session:
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"cannot read the session {path} ({getattr(e, 'strerror', None) or e}).") from None
    return from_json(text, f"session {path}")
