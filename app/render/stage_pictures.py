"""Pictures of each stage's results in a scene, as `scenemotion render --show heatmap|anchors|paths` and the
evaluation report draw them: they run the stage (through core) and hand an image back."""

from __future__ import annotations

from core.errors import UserError

HEATMAP_POSES = 8


def heatmap(scene, action: str, seed: int, size: tuple[int, int]):
    """The validity heatmap of stage 1 for `action`: the best over a few PoseCVAE samples."""
    import numpy as np

    from app.render.pictures import heatmap_picture
    from core.anchors.placement import PlacementScene
    from core.anchors.pose_cvae import load_pose_cvae
    from core.anchors.stage import parse_actions, unplaceable, validity_heatmap

    if len(parse_actions(action)) != 1:
        raise UserError(f"--actions {action!r}: a heatmap shows one action.")
    ps = PlacementScene.build(scene)
    values = validity_heatmap(ps, action, load_pose_cvae(), seed, HEATMAP_POSES)
    if not np.isfinite(values).any():
        raise UserError(unplaceable(ps, action))
    caption = (f"{scene.name}  |  best of {HEATMAP_POSES} '{action}' poses (seed {seed})  |  "
               f"{np.isfinite(values).sum()} of {values.size} cells valid")
    return heatmap_picture(scene, values, ps.grid, f"{action} validity", size, caption)


def anchors(scene, actions: str, seed: int, size: tuple[int, int], optimise: bool = False):
    """Stage 1 end to end: PoseCVAE samples, placement scoring, same-action penalty and sampling,
    PlaceRefiner (and the post-optimisation with --optimise); runner-up candidates as ghosts."""
    import numpy as np

    from app.render.pictures import anchors_picture
    from core.anchors.optimise import OptimiseConfig
    from core.anchors.placement import PlacementScene, placed_vertices
    from core.anchors.pose_cvae import load_pose_cvae
    from core.anchors.refiner import load_refiner
    from core.anchors.stage import parse_actions, place_anchors
    from core.body.anny_body import anny_body

    names = parse_actions(actions)
    placed = place_anchors(PlacementScene.build(scene), names, load_pose_cvae(), seed, refiner=load_refiner(),
                           optimise=OptimiseConfig() if optimise else None)
    faces = anny_body().faces("display").numpy()
    bodies = [(p.choice.action, placed_vertices(p.body, p.choice.xy, p.choice.yaw, p.choice.z), faces) for p in placed]
    ghosts = [(c.action, placed_vertices(p.body, c.xy, c.yaw, c.z), faces) for p in placed for c in p.candidates
              if np.linalg.norm(c.xy - p.choice.xy) > 0.25]
    caption = f"{scene.name}  |  anchors for {', '.join(names)} (seed {seed})  |  ghosts: runner-up candidates"
    return anchors_picture(scene, bodies, size, caption, ghosts)


def _point(text: str, what: str):
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"{what} {text!r} is not a point X,Y in metres, e.g. 1.5,2.0.") from None
    return x, y


def paths(scene, samples: int, seed: int, size: tuple[int, int], start: str | None, goal: str | None):
    """Stage 2: `samples` Neural Mapper paths between two points (given, or the two anchor spots
    in front of seats and doorways farthest apart), over the walkable grid, with standard A*."""
    import numpy as np
    import torch

    from app.render.path_pictures import paths_picture
    from core.data.paths import anchor_cells
    from core.planning.mapper import MapperScene, load_mapper, sample_maps
    from core.planning.planner import PlanningScene, plan_paths, snap

    if samples < 1:
        raise UserError(f"--samples {samples} must be at least 1.")
    if (start is None) != (goal is None):
        raise UserError("--from and --to go together: give both points or neither.")
    mapper = load_mapper()
    ps = PlanningScene.build(scene)
    if start is None:
        spots = ps.grid.center_of(anchor_cells(scene, ps.grid, ps.walkable))
        if len(spots) < 2:
            raise UserError(f"scene {scene.name} has fewer than two seats or doorways to walk between; "
                            "give --from X,Y --to X,Y.")
        d = np.linalg.norm(spots[:, None] - spots[None], axis=-1)
        a, b = np.unravel_index(int(d.argmax()), d.shape)
        start_xy, goal_xy = spots[a], spots[b]
    else:
        start_xy, goal_xy = np.array(_point(start, "--from")), np.array(_point(goal, "--to"))
    s_ij, g_ij = snap(ps, start_xy, what="--from"), snap(ps, goal_xy, what="--to")
    if s_ij == g_ij:
        raise UserError("--from and --to snap to the same floor cell; pick points farther apart.")
    maps = sample_maps(mapper, MapperScene.build(ps.walkable, ps.grid), s_ij, g_ij, samples,
                       torch.Generator().manual_seed(seed))
    planned = plan_paths(ps, start_xy, goal_xy, [None, *maps], mapper.config.weight)
    caption = (f"{scene.name}  |  {samples} Neural Mapper paths (seed {seed}, w={mapper.config.weight:g}) "
               f"from ({start_xy[0]:.1f}, {start_xy[1]:.1f}) to ({goal_xy[0]:.1f}, {goal_xy[1]:.1f}) m")
    return paths_picture(scene, ps.grid, ps.walkable, [p.points for p in planned[1:]], ps.grid.center_of(s_ij),
                         ps.grid.center_of(g_ij), size, caption, reference=planned[0].points)
