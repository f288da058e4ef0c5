"""When and where each foot stands (core.motion.stances): one place per stance, moved where the leg would not
reach it, and a walker always on one foot."""

from __future__ import annotations

import numpy as np

from core.motion.stances import SIDES, Reach, Stances, hand_over, one_foot_down

LEG = 0.77  # m hip to ankle, at most (the default body's leg at the clean-up's reach)
FOOT = 0.14  # m ankle to ball
FLOORS = (0.07, 0.025)  # the ankle's and the ball's height standing flat


def _walking_hip(frames: int, speed: float = 0.9, height: float = 0.8) -> np.ndarray:
    return np.column_stack([np.arange(frames) * speed / 30, np.zeros(frames), np.full(frames, height)])


def _flat_foot(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ankle = np.column_stack([xy, np.full(len(xy), FLOORS[0])])
    return ankle, ankle + [FOOT, 0.0, FLOORS[1] - FLOORS[0]]


def _out_of_reach(st: Stances, frames: range) -> list[int]:
    return [t for t in frames if not st.reaches(t, t, heel=False)]


def test_a_stance_has_one_place_for_its_heel_and_its_ball():
    """Pinned apart (each at its own median), the heel's place and the ball's were up to 15 cm out of line for
    a foot the network glides, and the foot slid from one to the other as the heel came up. Here a foot
    glides 1 cm a frame, heel down for frames 5-14, ball for 10-24: both pins are where the foot lay flat."""
    n = 30
    ankle = np.column_stack([np.arange(n) * 0.01, np.zeros(n), np.full(n, 0.08)])
    toe = ankle + [0.14, 0.0, -0.05]
    heel, ball = np.zeros(n, bool), np.zeros(n, bool)
    heel[5:15], ball[10:25] = True, True
    reach = Reach(_walking_hip(n, 0.3), FLOORS, LEG, FOOT)
    a_pin, a_w, t_pin, t_w = Stances.of(ankle, toe, heel, ball, reach, np.zeros(n, bool), 0.3).pins(4)
    assert np.allclose(a_pin[5:15], ankle[10:15, :2].mean(0)) and np.allclose(t_pin[10:25], toe[10:15, :2].mean(0))
    assert np.all(a_w[5:15] == 1) and np.all(t_w[10:25] == 1)


def test_a_walking_stance_the_leg_cannot_reach_moves_along_the_hips_travel():
    """The network lets a standing foot glide with the body, and the middle of its glide (the stance's place)
    was as much as 0.45 m ahead of the hip where it landed (the 5th percentile over the quality sweep; a
    leg reaches 0.25 m ahead at a walk's height): the landing foot hung in the air, or slid after the hip.
    Here a hip walks 0.6 m over a stance placed 0.45 m ahead of where it starts: the place moves back until
    the leg reaches it at every frame, no further; a stance already in reach stays; standing, none moves."""
    n = 24
    hip = _walking_hip(n)
    reach = Reach(hip, FLOORS, LEG, FOOT)
    down = np.zeros(n, bool)
    down[2:22] = True  # 0.6 m of the hip's travel (a stance holding an end frame keeps the anchor's place)
    stance = range(2, 22)
    ahead = _flat_foot(np.tile([hip[2, 0] + 0.45, 0.1], (n, 1)))
    walking = np.ones(n, bool)
    assert _out_of_reach(Stances.of(*ahead, down, down, reach, walking, shift=0.0), stance), "should be out of reach"
    moved = Stances.of(*ahead, down, down, reach, walking, shift=0.3)
    assert not _out_of_reach(moved, stance)
    back = ahead[0][2, 0] - moved.a_at[2, 0]
    assert 0.0 < back < 0.3 and np.allclose(moved.a_at[2:22, 1], 0.1)  # back along the travel only
    assert _out_of_reach(Stances.of(*ahead, down, down, reach, walking, shift=back - 0.02), stance)  # no further
    under = _flat_foot(np.tile([hip[12, 0], 0.1], (n, 1)))
    assert np.allclose(Stances.of(*under, down, down, reach, walking, 0.3).a_at, under[0][:, :2])
    assert np.allclose(Stances.of(*ahead, down, down, reach, ~walking, 0.3).a_at, ahead[0][:, :2])


def test_a_walker_always_has_a_foot_on_the_floor():
    """The network lifts one foot a few frames before it sets the other down (1-5 frames, 7 % of the walking
    frames over the quality sweep had no foot planted): the coming foot lands earlier where the leg reaches
    it; where it does not, the going foot stays on its ball. Frames where the body does not walk are left."""
    n = 40
    hip = _walking_hip(n)
    left, right = np.zeros(n, bool), np.zeros(n, bool)
    left[:18], right[22:] = True, True  # frames 18-21: both feet up
    feet = []
    for down, x in ((left, hip[9, 0]), (right, hip[25, 0])):
        reach = Reach(hip + [0.0, 0.1, 0.0], FLOORS, LEG, FOOT)
        feet.append(Stances.of(*_flat_foot(np.tile([x, 0.1], (n, 1))), down, down, reach, np.ones(n, bool), 0.0))
    hand_over(feet, np.ones(n, bool))
    both = feet[0].down | feet[1].down
    assert both.all(), f"no foot down at frames {np.flatnonzero(~both)}"
    assert feet[1].down[18:22].any(), "the coming foot should land earlier where its leg reaches it"
    assert np.allclose(feet[1].a_at[18:22][feet[1].down[18:22]], feet[1].a_at[30])  # at its own place
    idle = [Stances.of(*_flat_foot(np.tile([x, 0.1], (n, 1))), d.copy(), d.copy(),
                       Reach(hip, FLOORS, LEG, FOOT), np.zeros(n, bool), 0.0) for d, x in ((left, 0.3), (right, 0.9))]
    hand_over(idle, np.zeros(n, bool))
    assert not (idle[0].down | idle[1].down)[18:22].any()


def test_a_walk_the_network_lifts_both_feet_in_keeps_the_last_foot_down_until_the_other_lands():
    # Left foot down for frames 0-9, both up for 10-14 (the network's third of a second of flight),
    # right foot down from 15 on (apartment seed 1 frames 441-452).
    c = np.zeros((25, 4))
    c[:10, SIDES["left"]] = [0.9, 0.8]
    c[15:, SIDES["right"]] = 0.9
    out = one_foot_down(c)
    down = np.maximum(out[:, SIDES["left"]].max(1), out[:, SIDES["right"]].max(1)) > 0.5
    assert down.all(), f"no foot down at frames {np.flatnonzero(~down)}"
    assert np.array_equal(out[10:15, SIDES["left"]], np.tile([0.9, 0.8], (5, 1)))  # the left foot stood on
    assert np.array_equal(out[15:], c[15:]) and np.array_equal(out[:10], c[:10])
    assert np.array_equal(one_foot_down(np.zeros((5, 4))), np.zeros((5, 4)))  # a body on a bed stays up


def _swept(scene: str, seed: int):
    """The quality sweep's run of `scene` and `seed`, read by the motion-quality report: the report, the walking
    frames and the share of them with a foot planted."""
    from app.quality_sweep import ACTIONS
    from core.metrics.motion_quality import motion_quality
    from core.pipeline import Pipeline, Request
    from core.scene.builtin import resolve_scene

    pipeline = Pipeline(resolve_scene(scene))
    motion = pipeline.run(Request.of(ACTIONS, seed=seed, samples=1, optimise_anchors=True, optimise_motion=True)).motion
    q = motion_quality(motion, pipeline.motion_scene.support)
    walking = sum(s.stop - s.start for s in q.stretches)
    planted = sum(int(q.planted[s.start:s.stop].any(1).sum()) for s in q.stretches)
    return q, walking, planted / max(walking, 1)


def test_living_room_seed_4s_walks_stand_on_a_foot():
    """living room seed 4 (lie,sit,stand,walk,squat), read by the motion-quality report: its walks had no foot
    planted in 18 % of their frames (the network set a standing foot down 30-45 cm ahead of the hip, out of the
    leg's reach, and lifted one foot a few frames before it set the other down); now 9 %."""
    _, walking, share = _swept("living_room", 4)
    assert walking > 200
    assert share >= 0.88, f"a foot planted in {100 * share:.0f} % of walking frames"


def test_apartment_seed_7s_feet_land_where_they_stand():
    """apartment seed 7: a swing held to three times the pelvis's speed was still short of its place as it landed
    (a quarter of the sweep's landing feet 2-10 cm short), and the foot slid onto it: a foot planted in 86 % of
    the walking frames. Let it swing as fast as landing on time needs (at most 3.8 m/s): 90 %."""
    q, walking, share = _swept("apartment", 7)
    assert walking > 200 and not q.pops.any()
    assert share >= 0.89, f"a foot planted in {100 * share:.1f} % of walking frames"
