"""Bending a posed body's limbs out of the scene it is inside of.

Moving the whole body (the post-optimisation's pelvis offset, an anchor's placement) cannot take out
an arm flung into a wall or a shin through a bed's side without pushing the rest of the body off what
it rests on. Here each joint gets a small rotation residual instead, found by gradient descent through
the skinned scoring mesh: vertices deeper in the scene than the trigger are pulled out to a margin
along the scene's distance gradient and the others may go no deeper than they were, while the
residual is kept small, smooth from frame to frame, and a foot that stands on something keeps its
place. The bend kept is the one that left the deepest vertex least deep of those that make no limb joint
move faster than a person moves one (where it did not already), unless that leaves a foot in.

Only frames with a vertex deeper than `trigger` change, with a few frames either side so the bend
eases in and out; frames marked fixed (a motion's anchor ends) never change.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch
from scipy.ndimage import binary_dilation, label

from core.body.anny_body import anny_body
from core.body.model import Phenotype, Pose
from core.body.rotations import axis_angle_to_matrix
from core.body.skeleton import INDEX

SDF = Callable[[torch.Tensor], torch.Tensor]
# The joints that bend: the limbs and the head. Bending the spine instead would lift half the body off
# what it rests on.
LIMBS = ("neck", "head") + tuple(f"{side}_{j}" for side in ("left", "right")
                                 for j in ("hip", "knee", "ankle", "foot", "collar", "shoulder", "elbow", "wrist"))
FEET = ("left_ankle", "right_ankle", "left_foot", "right_foot")
# The joints whose speed the bend pays for: the arms and the head. A leg the network swings into something
# must be bent out as fast as it went in, or its foot stays in (paid for, feet were left more than 2 cm under
# their support on 0.7 % of Table 3's frames, not 0.46 %).
UPPER = [INDEX[j] for j in LIMBS if not j.endswith(("hip", "knee", "ankle", "foot"))]
ARMS = [k for k, j in enumerate(LIMBS) if INDEX[j] in UPPER]  # their places among LIMBS


@dataclass(frozen=True)
class ClearanceConfig:
    trigger: float = 0.025  # m: a frame with a vertex this deep inside the scene is bent out
    margin: float = 0.012  # m: a vertex deeper than `trigger` is pulled out until no deeper than this (see _bend)
    spread: int = 8  # frames either side of a triggering frame that bend with it
    steps: int = 40  # Adam steps at least while a frame is still deeper than `trigger`...
    max_steps: int = 160  # ... and more while it comes out
    patience: int = 10  # steps the deepest vertex may come out less than a millimetre before stopping
    lr: float = 0.02  # rad per step
    depth: float = 1e4  # per m^2 of a vertex's depth beyond what it may have
    rest: float = 1.0  # per rad^2 of a joint's residual
    smooth: float = 200.0  # per rad^2 of the residual's second difference between frames
    # A bend may make an arm's joint or the head move this much faster (m/s) freely, and pays `speed` per m^2
    # per frame beyond: an arm in a wall walked past for a few frames would otherwise swing out and back in at
    # pop speed.
    free_speed: float = 1.5
    # ...and no faster than this (m/s) where it was slower, at the same cost (a walker's wrist bent out of a bed's
    # side, already swinging at 3 m/s, went 16-17 cm a frame, a pop); no limb joint goes faster in the bend kept.
    top_speed: float = 4.0
    calm_depth: float = 0.03  # m: a bend under top_speed is kept if it leaves no foot deeper (see _bend)
    speed: float = 0.0
    # frames between the knots the residual runs straight between (1: each frame its own). Adam's first steps
    # turn every joint by its full rate, so a bend kept from them wobbled a lying body's foot 4-6 cm from one
    # frame to the next, and held the body off its sofa.
    knots: int = 1
    pin: float = 1e3  # per m^2 a standing foot joint moves
    pin_reach: float = 0.06  # m: a foot joint this close to the scene, and no deeper in it than `trigger`, stands on it
    spacing: float = 0.06  # m: half-width of the SDF's central differences (a voxel and a half)


def sdf_gradient(sdf: SDF, points: torch.Tensor, h: float) -> torch.Tensor:
    """(..., 3) central-difference gradient of the SDF at (..., 3) points, `h` either side.

    Wider than the volume's own trilinear gradient, which is flat inside thin furniture."""
    steps = torch.eye(3, dtype=points.dtype) * h
    with torch.no_grad():
        s = sdf(torch.stack([points[..., None, :] + steps, points[..., None, :] - steps]))  # (2, ..., 3)
    return (s[0] - s[1]) / (2 * h)


def back_towards_body(gradient: torch.Tensor, to_pelvis: torch.Tensor, standing: torch.Tensor) -> torch.Tensor:
    """(..., 3) SDF gradients at vertices, their horizontal part turned back towards the pelvis
    (`to_pelvis`, (..., 2)) where it points away and the body stands on the floor (`standing`, (...)).

    A hand past the middle of a thin wall finds the wall's far face nearer, and its gradient points out
    of the room; but a limb of a body on the floor went in from the body's side, so out is back towards
    it. Not so over a bed: a sitter's dangling feet are outside its pelvis, and their gradient is right."""
    away = ((gradient[..., :2] * to_pelvis).sum(-1) < 0) & standing
    return torch.cat([torch.where(away[..., None], -gradient[..., :2], gradient[..., :2]), gradient[..., 2:]], -1)


def _vertices(trans: torch.Tensor, rot: torch.Tensor, phenotype: Phenotype) -> tuple[torch.Tensor, torch.Tensor]:
    out = anny_body().forward(Pose(trans, rot), phenotype, topology="scoring")
    return out.vertices, out.joints


def clear_limbs(trans: np.ndarray, rotations: np.ndarray, phenotype: Phenotype, sdf: SDF,
                standing: np.ndarray, fixed: np.ndarray | None = None,
                cfg: ClearanceConfig = ClearanceConfig(), fps: float = 30.0) -> np.ndarray:
    """(F, 22, 3, 3) rotations with the limbs bent out of the scene.

    trans (F, 3) and rotations (F, 22, 3, 3) pose the body (the root is never changed); `standing`
    (F,) marks frames whose body stands on the floor (see back_towards_body); `fixed` (F,) frames keep
    their pose exactly; `fps` is the frame rate the bend's added speed is judged at."""
    fixed = np.zeros(len(trans), bool) if fixed is None else fixed
    t = torch.from_numpy(np.asarray(trans, np.float32))
    base = torch.from_numpy(np.asarray(rotations, np.float32))
    with torch.no_grad():
        vertices, joints = _vertices(t, base, phenotype)
        depth = -sdf(vertices).amin(1)
    bad = (depth.numpy() > cfg.trigger) & ~fixed
    out = np.asarray(rotations).copy()
    # Each stretch of frames bends on its own: they do not touch, and each keeps its own best bend.
    runs, count = label(binary_dilation(bad, iterations=cfg.spread) & ~fixed)
    for run in range(1, count + 1):
        frames = np.flatnonzero(runs == run)
        # The unbent frames either side, which the window's first and last frames move on from.
        sides = joints[[f for f in (frames[0] - 1, frames[-1] + 1) if 0 <= f < len(trans)]]
        out[frames] = _bend(t[frames], base[frames], frames, len(trans), phenotype, sdf,
                            torch.from_numpy(standing[frames])[:, None], cfg, fps, sides).numpy()
    return out


def _bend(trans: torch.Tensor, base: torch.Tensor, frames: np.ndarray, total: int, phenotype: Phenotype,
          sdf: SDF, on_floor: torch.Tensor, cfg: ClearanceConfig, fps: float, sides: torch.Tensor) -> torch.Tensor:
    """(W, 22, 3, 3) the W `frames` (of `total`) posed by trans, base with their LIMBS bent out; `sides`
    (0-2, 22, 3) the joints of the unbent frames before and after the window, where there are any."""
    limbs, feet = torch.tensor([INDEX[j] for j in LIMBS]), [INDEX[j] for j in FEET]
    before, after = int(frames[0] > 0), int(frames[-1] < total - 1)

    def steps(joints: torch.Tensor) -> torch.Tensor:  # (W - 1 + sides, L) how far each limb joint moves a frame
        seq = torch.cat([sides[:1]] * before + [joints] + [sides[-1:]] * after)[:, limbs]
        return seq.diff(dim=0).norm(dim=-1)

    with torch.no_grad():
        v0, joints0 = _vertices(trans, base, phenotype)
        feet0, upper0 = joints0[:, feet], joints0[:, UPPER]
        top_step = steps(joints0).clamp(min=cfg.top_speed / fps)
        # A foot deep inside something stands on nothing: held there, feet swung through a mattress stayed in it.
        clear = sdf(feet0)
        pinned = ((clear < cfg.pin_reach) & (clear > -cfg.trigger)).float()[..., None]
        # A vertex no deeper than the trigger pulls once deeper than it was (a resting contact stays as it
        # rests, one that was outside may not go in at all, so a limb bent out of one thing cannot swing into
        # another unopposed: a shin out of a bed's side, its foot 7 cm into the frame); a deeper one pulls
        # until it is no deeper than the margin.
        d0 = -sdf(v0)
        allowed = torch.where(d0 > cfg.trigger, cfg.margin, d0.clamp(min=0.0))
    basis = _blend(len(frames), cfg.knots, bool(before), bool(after))
    knots = torch.zeros(basis.shape[1], len(LIMBS), 3, requires_grad=True)
    opt = torch.optim.Adam([knots], lr=cfg.lr)
    # The bend kept is the first whose deepest vertex was least deep (no deeper than the margin is as good as
    # out: lifting a body off what it rests on is no better): a limb pulled out of one thing can swing into
    # another later in the descent. Of those that make no limb joint faster than top_speed where it was
    # slower, unless that leaves a foot deeper than calm_depth where the other does not: the speed's cost alone
    # still let a wrist out of a wall swing 16-18 cm a frame, a pop, and an arm a few frames in a wall is the
    # lesser fault; a foot left 23 cm in a bed for 50 frames is not.
    deepest, best = np.inf, torch.zeros(len(frames), len(LIMBS), 3)
    calm_deepest, calm = np.inf, best
    foot = torch.from_numpy(anny_body().foot_vertices())
    best_foot = calm_foot = np.inf  # how deep the two leave a foot
    mark, since = np.inf, 0  # the depth when it last came out a millimetre, and that step
    for step in range(cfg.max_steps):
        residual = (basis @ knots.flatten(1)).view(len(frames), len(LIMBS), 3)
        v, joints = _vertices(trans, _bent(base, limbs, residual), phenotype)
        with torch.no_grad():
            s = sdf(v)
            depth = -float(s.min())
            if max(depth, cfg.margin) < calm_deepest and not bool((steps(joints) > top_step + 1e-3).any()):
                calm_deepest, calm = max(depth, cfg.margin), residual.detach().clone()
                calm_foot = -float(s[:, foot].min())
            if max(depth, cfg.margin) < deepest:
                deepest, best = max(depth, cfg.margin), residual.detach().clone()
                best_foot = -float(s[:, foot].min())
            if calm_deepest <= cfg.margin:
                break  # no later bend can be kept: only a strictly less deep one replaces the best
            if depth < mark - 1e-3:
                mark, since = depth, step
            if step - since > cfg.patience and (depth < cfg.trigger or step >= cfg.steps):
                break
            f, i = torch.nonzero(s < -allowed, as_tuple=True)  # only these pull (a hinge loss)
            g = back_towards_body(sdf_gradient(sdf, v[f, i], cfg.spacing), trans[f, :2] - v[f, i, :2], on_floor[f, 0])
        # The SDF linearised at this step's vertices, so its gradient is the wide one above.
        inside = torch.relu(-(s[f, i] + ((v[f, i] - v[f, i].detach()) * g).sum(-1)) - allowed[f, i])
        # Frames outside the window have no residual: the bend eases in from and out to them.
        full = torch.zeros(total, len(LIMBS), 3).index_put((torch.from_numpy(frames),), residual)
        accel = full[2:] - 2 * full[1:-1] + full[:-2]
        # The frames either side of the window are not bent: what the bend adds eases in from nothing there (an
        # arm bent out of a mattress on the frame after a fixed anchor's swung its wrist 20 cm from it).
        moved = joints[:, UPPER] - upper0
        rest = torch.zeros_like(moved[:1])
        moved = torch.cat([rest] * before + [moved] + [rest] * after)
        added = torch.relu(moved.diff(dim=0).norm(dim=-1) - cfg.free_speed / fps).square().sum()
        added = added + torch.relu(steps(joints) - top_step)[:, ARMS].square().sum()
        loss = (cfg.depth * inside.square().sum() + cfg.rest * residual.square().sum()
                + cfg.smooth * accel.square().sum() + cfg.speed * added
                + cfg.pin * (pinned * (joints[:, feet] - feet0).square()).sum())
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        return _bent(base, limbs, calm if calm_foot <= max(best_foot, cfg.calm_depth) + 1e-3 else best)


def _blend(frames: int, spacing: int, before: bool, after: bool) -> torch.Tensor:
    """(frames, K) weights interpolating K knots about `spacing` frames apart linearly into each frame; an end
    with an unbent frame next to it (`before`, `after`) has a knot held at zero on that frame, so the bend
    eases in from it."""
    if spacing <= 1 or frames <= 2:
        return torch.eye(frames)
    lo, hi = -1.0 * before, frames - 1.0 + after
    at = torch.linspace(lo, hi, max(2, int(np.ceil((hi - lo) / spacing)) + 1))
    w = torch.relu(1 - (torch.arange(frames, dtype=torch.float32)[:, None] - at[None]).abs() / (at[1] - at[0]))
    return w[:, int(before):w.shape[1] - int(after)]


def _bent(base: torch.Tensor, joints: torch.Tensor, residual: torch.Tensor) -> torch.Tensor:
    """(F, 22, 3, 3) `base` with each of `joints` turned by its (F, J, 3) axis-angle residual."""
    rot = base.clone()
    rot[:, joints] = axis_angle_to_matrix(residual) @ base[:, joints]
    return rot
