"""Pictures of a motion (contact sheet, ghost trail, GIF / MP4), rendered headless through EGL and looked at."""

from __future__ import annotations

import math
import os

import imageio
import imageio.v3 as iio
import numpy as np
import pytest
from PIL import Image

from app.render import motion_pictures as mp
from core.body.anny_body import anny_body
from core.body.poses import named_pose
from core.data.motion import Motion
from core.errors import UserError

WALK, SIT = 45, 15  # frames of each part of the test motion


def _walk_then_sit() -> Motion:
    """2 s at 30 fps: 45 frames walking (gliding) +x from x=-1.2 to 1.2 while turning, then 15 frames seated."""
    h = anny_body().standing_pelvis_height()
    trans, rots, actions = [], [], []
    for i in range(WALK):
        s = i / (WALK - 1)
        p = named_pose("stand", (-1.2 + 2.4 * s, 0.3 * math.sin(math.pi * s), h), heading=1.2 * s)
        trans.append(p.trans[0].numpy()), rots.append(p.rotations[0].numpy()), actions.append("walk")
    for _ in range(SIT):
        p = named_pose("sit", (1.2, 0.0, 0.55), heading=1.2)
        trans.append(p.trans[0].numpy()), rots.append(p.rotations[0].numpy()), actions.append("sit")
    return Motion.from_matrices(np.stack(trans), np.stack(rots), actions=np.array(actions))


@pytest.fixture(scope="module")
def motion() -> Motion:
    return _walk_then_sit()


def skin(image: np.ndarray) -> np.ndarray:
    """Body-coloured pixels: the warm skin tone, clearly redder than the grey floor, white or the blue path."""
    im = image.astype(int)
    return (im[..., 0] > 100) & (im[..., 0] - im[..., 2] > 40)


def warmth(image: np.ndarray, col: float, row: float, r: int = 2) -> float:
    patch = image[int(row) - r:int(row) + r + 1, int(col) - r:int(col) + r + 1].astype(int)
    return float((patch[..., 0] - patch[..., 2]).mean())


def only_file(folder, name: str) -> None:
    """The output and nothing else: no temporary file left behind."""
    assert sorted(os.listdir(folder)) == [name]


def test_contact_sheet_is_a_grid_whose_body_moves_with_the_motion(motion, tmp_path):
    cols, rows, (w, h) = 4, 2, (240, 180)
    sheet = mp.contact_sheet(motion, columns=cols, rows=rows, size_each=(w, h))
    Image.fromarray(sheet).save(tmp_path / "sheet.png")
    assert sheet.shape == (rows * h, cols * w, 3) and sheet.dtype == np.uint8

    frames = mp.sheet_frames(motion, cols * rows)
    assert frames[0] == 0 and frames[-1] == len(motion) - 1 and np.all(np.diff(frames) > 0)
    tiles = [sheet[r * h:(r + 1) * h - 1, c * w:(c + 1) * w - 1] for r in range(rows) for c in range(cols)]
    masks = [skin(t[:h - 30]) for t in tiles]  # above the caption
    assert all(m.sum() > 150 for m in masks)

    cam = mp.motion_camera(motion, size=(w, h))
    pelvis = cam.project(motion.trans[frames], w, h)
    walking = [k for k, f in enumerate(frames) if f < WALK]
    assert len(walking) >= 5
    centroid_x = [np.nonzero(masks[k])[1].mean() for k in walking]
    # +x runs to the right in the three-quarter view: the body moves right tile after tile, and sits
    # where the camera (the same for every tile) projects its pelvis.
    assert np.all(np.diff(centroid_x) > 3), centroid_x
    assert np.all(np.diff(pelvis[walking, 0]) > 3)
    for k in walking:
        rows_k, cols_k = np.nonzero(masks[k])
        assert cols_k.min() - 2 <= pelvis[k, 0] <= cols_k.max() + 2
        assert rows_k.min() - 2 <= pelvis[k, 1] <= rows_k.max() + 2
        assert abs(cols_k.mean() - pelvis[k, 0]) < 15
    # Tiles differ where the body moved, and only the caption differs where it did not (both seated).
    for a, b in zip(walking, walking[1:]):
        overlap = (masks[a] & masks[b]).sum() / (masks[a] | masks[b]).sum()
        assert overlap < 0.5
    sat = [k for k, f in enumerate(frames) if f >= WALK]
    assert len(sat) == 2 and np.array_equal(masks[sat[0]], masks[sat[1]])
    assert not np.array_equal(tiles[sat[0]], tiles[sat[1]])  # "frame 51" vs "frame 59"
    assert mp.frame_caption(motion, int(frames[sat[0]])) == f"frame {frames[sat[0]]}  |  1.70 s  |  sit"


def test_trail_shows_the_body_at_several_places_fading_with_age(motion, tmp_path):
    w, h = 480, 360
    image = mp.trail_picture(motion, every=15, size=(w, h))
    Image.fromarray(image).save(tmp_path / "trail.png")
    assert image.shape == (h, w, 3)
    idx, every = mp.trail_frames(motion, 15, 16)
    assert list(idx) == [0, 15, 30, 45, 59] and every == 15
    cam = mp.motion_camera(motion, size=(w, h))
    at = cam.project(motion.trans[[0, 15, 30, 59]], w, h)
    assert np.all(np.diff(at[:, 0]) > 20)  # four well-separated places (45 and 59 coincide)
    floor = warmth(image, *cam.project([[0.0, -1.0, 0.0]], w, h)[0], r=4)
    warm = [warmth(image, c, r) for c, r in at]
    assert min(warm) > floor + 8, (floor, warm)  # even the oldest, faintest ghost shows
    assert np.all(np.diff(warm) > 3), warm  # older = more transparent
    assert skin(image[int(at[-1, 1]) - 3:int(at[-1, 1]) + 4, int(at[-1, 0]) - 3:int(at[-1, 0]) + 4]).all()
    alphas = mp.trail_alphas(5)
    assert alphas[-1] == 1.0 and np.all(np.diff(alphas) > 0)


def test_trail_thins_long_motions_to_max_bodies(motion):
    idx, every = mp.trail_frames(motion, 1, 8)
    assert len(idx) <= 8 and idx[0] == 0 and idx[-1] == len(motion) - 1 and every > 1


def test_gif_has_every_frame_loops_and_is_deterministic(motion, tmp_path):
    out = tmp_path / "walk.gif"
    result = mp.save_animation(motion, out, size=(160, 120))
    assert result.frames == len(motion) and result.fps == motion.fps and not result.subsampled
    only_file(tmp_path, "walk.gif")
    frames = iio.imread(out, index=None)
    assert frames.shape[:3] == (len(motion), 120, 160)
    with Image.open(out) as im:
        assert im.info["loop"] == 0 and im.n_frames == len(motion)
    Image.fromarray(frames[30][..., :3]).save(tmp_path / "gif_frame30.png")
    assert skin(frames[30][..., :3]).sum() > 50
    again = mp.save_animation(motion, tmp_path / "again.gif", size=(160, 120))
    assert again.path.read_bytes() == out.read_bytes()


def test_mp4_is_h264_with_every_frame_and_even_size(motion, tmp_path):
    if not mp.ffmpeg_available():
        pytest.skip("imageio-ffmpeg's ffmpeg binary is absent")
    out = tmp_path / "walk.mp4"
    result = mp.save_animation(motion, out, size=(161, 121))  # odd sides are rounded up for yuv420p
    assert result.frames == len(motion) and "162x122" in result.note
    only_file(tmp_path, "walk.mp4")
    assert out.stat().st_size > 1000
    with imageio.get_reader(out, format="ffmpeg") as reader:
        meta = reader.get_meta_data()
        frames = [f for f in reader]
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p") and meta["fps"] == 30.0
    assert len(frames) == len(motion) and frames[0].shape == (122, 162, 3)
    first, last = skin(frames[0]), skin(frames[WALK - 1])
    assert np.nonzero(last)[1].mean() > np.nonzero(first)[1].mean() + 20  # it walked right
    again = mp.save_animation(motion, tmp_path / "again.mp4", size=(161, 121))
    assert again.path.read_bytes() == out.read_bytes()


def test_long_motion_is_subsampled_and_says_so(motion, tmp_path):
    idx, fps = mp.animation_frames(motion, fps=10)
    assert list(idx) == list(range(0, 60, 3)) and fps == 10
    idx, fps = mp.animation_frames(motion, max_frames=20)
    assert len(idx) == 20 and idx[0] == 0 and idx[-1] == 59 and fps == pytest.approx(30 * 19 / 59)
    result = mp.save_animation(motion, tmp_path / "short.gif", size=(96, 72), max_frames=20)
    assert result.frames == 20 and result.subsampled and "subsampled from 60 frames" in result.note
    assert iio.imread(tmp_path / "short.gif", index=None).shape[0] == 20


def test_follow_camera_keeps_the_body_near_the_middle(motion):
    w, h = 160, 120
    fixed = mp.motion_frames(motion, frames=[0, WALK - 1], size=(w, h))
    follow = mp.motion_frames(motion, frames=[0, WALK - 1], size=(w, h), follow=True)
    fixed_x = [np.nonzero(skin(f))[1].mean() for f in fixed]
    follow_x = [np.nonzero(skin(f))[1].mean() for f in follow]
    assert fixed_x[1] - fixed_x[0] > 40
    assert abs(follow_x[1] - follow_x[0]) < 20


def test_motion_in_a_scene(motion, tmp_path):
    from core.scene.builtin import resolve_scene

    scene = resolve_scene("studio")
    inside = Motion(motion.trans + np.array([2.8, 3.0, 0.0], np.float32), motion.rotations, motion.fps,
                    motion.actions)
    frames = mp.motion_frames(inside, scene, frames=[0, 59], size=(240, 180))
    Image.fromarray(np.concatenate(frames, axis=1)).save(tmp_path / "scene_frames.png")
    assert all(f.shape == (180, 240, 3) for f in frames)
    assert all(skin(f).sum() > 30 for f in frames)
    assert not np.array_equal(frames[0], frames[1])


def test_save_motion_picture_chooses_by_suffix(motion, tmp_path):
    sheet = mp.save_motion_picture(motion, tmp_path / "sheet.png", columns=3, rows=1, size=(120, 90))
    with Image.open(sheet.path) as im:
        assert im.size == (360, 90)
    trail = mp.save_motion_picture(motion, tmp_path / "trail.png", kind="trail", size=(200, 150), every=20)
    assert trail.kind == "trail" and trail.frames == 4
    with Image.open(trail.path) as im:
        assert im.size == (200, 150)
    gif = mp.save_motion_picture(motion, tmp_path / "anim.gif", size=(64, 48), max_frames=10)
    assert gif.kind == "gif" and gif.frames == 10
    assert sorted(os.listdir(tmp_path)) == ["anim.gif", "sheet.png", "trail.png"]


@pytest.mark.parametrize("name", ["walk.jpg", "walk.webm", "walk"])
def test_unsupported_suffix_is_a_user_error(motion, tmp_path, name):
    with pytest.raises(UserError) as err:
        mp.save_motion_picture(motion, tmp_path / name)
    message = str(err.value)
    assert ".png" in message and ".gif" in message and ".mp4" in message
    assert "\n" not in message and message.endswith(".")
    assert os.listdir(tmp_path) == []


def test_bad_kind_and_animation_suffix_are_user_errors(motion, tmp_path):
    with pytest.raises(UserError, match="kind"):
        mp.save_motion_picture(motion, tmp_path / "x.png", kind="movie")
    with pytest.raises(UserError, match=r"\.gif or \.mp4"):
        mp.save_animation(motion, tmp_path / "x.png")
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_a_failed_write_leaves_nothing_behind(motion, tmp_path, monkeypatch, suffix):
    if suffix == ".mp4" and not mp.ffmpeg_available():
        pytest.skip("imageio-ffmpeg's ffmpeg binary is absent")
    real = mp._iter_frames

    def broken(*args, **kwargs):
        for k, frame in enumerate(real(*args, **kwargs)):
            if k == 3:
                raise RuntimeError("disk full")
            yield frame

    monkeypatch.setattr(mp, "_iter_frames", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        mp.save_animation(motion, tmp_path / f"walk{suffix}", size=(64, 48))
    assert os.listdir(tmp_path) == []


def test_unknown_view_is_a_user_error(motion):
    with pytest.raises(UserError, match="view"):
        mp.motion_frames(motion, frames=[0], size=(64, 48), view="isometric")
