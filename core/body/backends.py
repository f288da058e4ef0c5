"""Choosing a body backend by name (`--body anny|smplx`)."""

from __future__ import annotations

from core.body.model import BodyModel
from core.errors import UserError

BACKENDS = ("anny", "smplx")


def load_body(name: str = "anny", model_dir: str | None = None) -> BodyModel:
    if name == "anny":
        from core.body.anny_body import anny_body

        return anny_body()
    if name == "smplx":
        if model_dir is None:
            raise UserError("--body smplx needs --body-model-dir DIR, the folder with your SMPLX_*.npz files.")
        from core.body.smplx_body import SMPLXBody

        return SMPLXBody(model_dir)
    raise UserError(f"--body {name!r} is not one of {', '.join(BACKENDS)}.")
