"""A look-at camera for the Z-up, metres world frame, with presets that frame a bounding box.

Matrices are numpy (4, 4) float32 in the usual math layout: a point p (column vector) maps to
`M @ p`, so the translation sits in the last column. GLSL `mat4` is column-major, so upload with
`gl.mat4_bytes(M)` (which is `M.T.tobytes()`). Projections follow OpenGL: a right-handed eye space
looking down -Z, clip depth in [-1, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Direction from the target to the eye for the perspective presets (Blender's views: front looks
# along +Y, side looks along -X; the three-quarter view comes from the front-left corner, 50 deg up).
_THREE_QUARTER_ELEVATION = math.radians(50.0)
_FRAME_MARGIN = 1.08  # a little air around the framed box


def _point(v: np.ndarray) -> tuple[float, float, float]:
    # Plain floats, so a camera serialises to JSON (sessions) and prints readably.
    return tuple(float(c) for c in v)


def _normalize(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _three_quarter_dir() -> np.ndarray:
    e = _THREE_QUARTER_ELEVATION
    horiz = math.cos(e) / math.sqrt(2.0)
    return np.array([-horiz, -horiz, math.sin(e)])


_VIEW_DIRS = {
    "three_quarter": _three_quarter_dir(),
    "front": np.array([0.0, -1.0, 0.0]),
    "side": np.array([1.0, 0.0, 0.0]),
    "top": np.array([0.0, 0.0, 1.0]),
}


@dataclass
class Camera:
    """Eye, target and up in world metres; `fov_deg` is the vertical field of view."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov_deg: float = 45.0
    ortho: bool = False
    ortho_height: float = 5.0  # metres visible vertically when orthographic
    near: float = 0.05
    far: float = 100.0

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World-space (right, up, forward) unit vectors of the view."""
        eye, target = np.asarray(self.eye, float), np.asarray(self.target, float)
        forward = _normalize(target - eye)
        right = np.cross(forward, np.asarray(self.up, float))
        if np.linalg.norm(right) < 1e-9:  # looking along `up`: any perpendicular will do
            right = np.cross(forward, [0.0, 1.0, 0.0] if abs(forward[1]) < 0.9 else [1.0, 0.0, 0.0])
        right = _normalize(right)
        return right, np.cross(right, forward), forward

    def view_matrix(self) -> np.ndarray:
        right, up, forward = self.basis()
        eye = np.asarray(self.eye, float)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = right, up, -forward
        m[:3, 3] = -m[:3, :3] @ eye
        return m.astype(np.float32)

    def projection_matrix(self, aspect: float) -> np.ndarray:
        """Projection for a viewport of width/height `aspect`."""
        n, f = self.near, self.far
        m = np.zeros((4, 4))
        if self.ortho:
            half_h = self.ortho_height / 2.0
            m[0, 0] = 1.0 / (half_h * aspect)
            m[1, 1] = 1.0 / half_h
            m[2, 2] = -2.0 / (f - n)
            m[2, 3] = -(f + n) / (f - n)
            m[3, 3] = 1.0
        else:
            t = 1.0 / math.tan(math.radians(self.fov_deg) / 2.0)
            m[0, 0] = t / aspect
            m[1, 1] = t
            m[2, 2] = (f + n) / (n - f)
            m[2, 3] = 2.0 * f * n / (n - f)
            m[3, 2] = -1.0
        return m.astype(np.float32)

    def project(self, points: np.ndarray, width: int, height: int) -> np.ndarray:
        """(N, 3) world points -> (N, 2) pixel (column, row) in a width x height image, top row 0."""
        p = np.asarray(points, float).reshape(-1, 3)
        clip = np.c_[p, np.ones(len(p))] @ (self.projection_matrix(width / height) @ self.view_matrix()).T
        ndc = clip[:, :2] / clip[:, 3:4]
        return np.stack([(ndc[:, 0] + 1) / 2 * width, (1 - ndc[:, 1]) / 2 * height], axis=1)

    @classmethod
    def framing(
        cls,
        bounds: np.ndarray,
        view: str = "three_quarter",
        aspect: float = 4 / 3,
        fov_deg: float = 45.0,
    ) -> Camera:
        """A camera that shows the whole (2, 3) min/max box.

        "three_quarter", "front" and "side" are perspective; "top" is orthographic straight down
        with +Y up and +X right on screen.
        """
        if view not in _VIEW_DIRS:
            raise ValueError(f"unknown view {view!r}; choose one of {', '.join(_VIEW_DIRS)}.")
        bounds = np.asarray(bounds, float).reshape(2, 3)
        center = bounds.mean(axis=0)
        corners = np.array([[bounds[i, 0], bounds[j, 1], bounds[k, 2]]
                            for i in (0, 1) for j in (0, 1) for k in (0, 1)]) - center
        radius = max(float(np.linalg.norm(corners, axis=1).max()), 1e-3)
        direction = _VIEW_DIRS[view]
        up = (0.0, 1.0, 0.0) if view == "top" else (0.0, 0.0, 1.0)
        probe = cls(eye=tuple(center + direction), target=tuple(center), up=up)
        right, cam_up, forward = probe.basis()
        x, y, z = corners @ right, corners @ cam_up, corners @ forward
        if view == "top":
            height = _FRAME_MARGIN * 2.0 * max(np.abs(y).max(), np.abs(x).max() / aspect)
            dist = radius + 1.0
            return cls(eye=_point(center + direction * dist), target=_point(center), up=up,
                       ortho=True, ortho_height=float(height), near=0.05, far=dist + radius + 1.0)
        target = center
        for _ in range(4):  # perspective makes the near half look bigger: re-centre, re-fit
            dist = _fit_distance(x, y, z, fov_deg, aspect)
            shift = _screen_center_offset(x, y, z, dist, fov_deg, aspect)
            target = target + right * shift[0] + cam_up * shift[1]
            x, y = x - shift[0], y - shift[1]
        dist = _fit_distance(x, y, z, fov_deg, aspect)
        near = max(0.01, (dist - radius) * 0.5)
        return cls(eye=_point(target + direction * dist), target=_point(target), up=up,
                   fov_deg=fov_deg, near=float(near), far=float(dist + 2.0 * radius))


def _fit_distance(x: np.ndarray, y: np.ndarray, z: np.ndarray, fov_deg: float, aspect: float) -> float:
    # A corner at camera-space offset (x, y) and depth offset z relative to the target stays inside
    # the frustum when |x| <= (d + z) tan(hfov/2) and |y| <= (d + z) tan(vfov/2); take the tightest d.
    ty = math.tan(math.radians(fov_deg) / 2.0) / _FRAME_MARGIN
    tx = ty * aspect
    return float(max((np.abs(x) / tx - z).max(), (np.abs(y) / ty - z).max()))


def _screen_center_offset(x: np.ndarray, y: np.ndarray, z: np.ndarray, dist: float, fov_deg: float,
                          aspect: float) -> np.ndarray:
    """Camera-plane shift (right, up) at the target's depth that centres the projected corners."""
    ty = math.tan(math.radians(fov_deg) / 2.0)
    depth = dist + z
    sx, sy = x / (depth * ty * aspect), y / (depth * ty)  # normalised device coordinates
    ndc_mid = np.array([(sx.max() + sx.min()) / 2, (sy.max() + sy.min()) / 2])
    return ndc_mid * dist * ty * np.array([aspect, 1.0])
