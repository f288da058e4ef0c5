"""GL context creation and shader loading (sources live in `shaders/`, never in .py files)."""

from __future__ import annotations

import weakref

import moderngl
import numpy as np

from core.paths import SHADERS

_EGL_PACKAGES = "libegl1 libgl1-mesa-dri libegl-mesa0"


def create_offscreen_context() -> moderngl.Context:
    """A headless OpenGL 3.3+ core context through EGL (works without a screen or GPU, e.g. Mesa llvmpipe)."""
    try:
        return moderngl.create_standalone_context(backend="egl", require=330)
    except Exception as exc:  # moderngl/glcontext raise plain Exceptions with driver-specific text
        raise RuntimeError(
            f"Offscreen OpenGL (EGL) is unavailable ({exc}); install the Debian packages {_EGL_PACKAGES}."
        ) from exc


# Programs per context, shared by every renderable of one variant: linking (and llvmpipe's JIT on the
# first draw) costs milliseconds each, and a run in the studio makes dozens of meshes and lines at once.
_PROGRAMS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def load_program(ctx: moderngl.Context, name: str, defines: dict | None = None,
                 vertex: str | None = None) -> moderngl.Program:
    """The context's program of `shaders/{name}.vert` + `shaders/{name}.frag` with `#define KEY VALUE` lines
    after `#version`, compiled on first use and shared afterwards (it lives as long as the context, so a
    renderable never releases it and sets every uniform it uses before each draw).

    `vertex` names another vertex shader for the same fragment shader (`skinned` for `mesh`).
    """
    programs = _PROGRAMS.setdefault(ctx, {})
    key = (name, vertex, tuple(sorted((defines or {}).items())))
    if key not in programs:
        programs[key] = _compile(ctx, name, defines or {}, vertex)
    return programs[key]


def _compile(ctx: moderngl.Context, name: str, defines: dict, vertex: str | None) -> moderngl.Program:
    sources = []
    for stem, ext in ((vertex or name, "vert"), (name, "frag")):
        path = SHADERS / f"{stem}.{ext}"
        if not path.is_file():
            raise FileNotFoundError(f"shader source {path} is missing; the checkout is incomplete.")
        sources.append(_with_defines(path.read_text(), defines))
    return ctx.program(vertex_shader=sources[0], fragment_shader=sources[1])


def _with_defines(source: str, defines: dict) -> str:
    # GLSL requires #version to be the first statement, so the defines go right after it.
    lines = source.splitlines()
    at = next((i + 1 for i, line in enumerate(lines) if line.strip().startswith("#version")), 0)
    extra = [f"#define {key} {value}" for key, value in defines.items()]
    return "\n".join(lines[:at] + extra + lines[at:]) + "\n"


def mat4_bytes(m: np.ndarray) -> bytes:
    """A (4, 4) matrix in numpy's row-major math layout as the column-major bytes GLSL `mat4` expects."""
    return np.ascontiguousarray(np.asarray(m, dtype=np.float32).T).tobytes()
