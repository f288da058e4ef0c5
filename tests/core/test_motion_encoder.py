"""The FD motion encoder: windows, a quick training run, features, and the Frechet distance."""

import numpy as np
import torch

from core.data.motion import Motion
from core.models.train import load_checkpoint
from core.motion.encoder import WINDOW, MotionEncoder, encode, train_encoder, windows
from core.motion.evaluate import frechet_distance


def _walk(heading: float, shift: np.ndarray) -> Motion:
    from core.data.walk import WalkStyle, walk_motion

    d = np.array([np.cos(heading), np.sin(heading)])
    return walk_motion(np.stack([shift, shift + 3 * d]), WalkStyle())


def test_windows_do_not_depend_on_where_or_which_way():
    a = windows(_walk(0.0, np.zeros(2)), 15)[0]
    b = windows(_walk(2.0, np.array([3.0, -1.0])), 15)[0]
    assert a.shape[1:] == (WINDOW, 66) and len(a) == len(b) > 0
    assert np.abs(a - b).max() < 1e-3


def test_encoder_quick_trains_and_encodes(tmp_path):
    out = tmp_path / "motion_encoder.pt"
    result = train_encoder(out, quick=True, seed=0)
    assert result.history[-1]["loss"] < result.history[0]["loss"]
    model = load_checkpoint(out, MotionEncoder).model
    f = encode(model, [_walk(0.0, np.zeros(2))])
    assert f.shape[1] == model.config.feature and np.isfinite(f).all()
    with torch.no_grad():
        assert model.features(torch.zeros(2, WINDOW, 66)).shape == (2, model.config.feature)


def test_frechet_distance():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(400, 4)), rng.normal(size=(400, 4))
    assert frechet_distance(a, a) < 1e-6
    assert frechet_distance(a, b) < 0.2 < frechet_distance(a, b + 1.0)
    assert np.isfinite(frechet_distance(a[:3], b[:3]))  # rank-deficient covariances still give a number
