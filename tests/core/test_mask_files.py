"""Painted masks as .npy files: what the studio exports it imports, and `synth --avoid` reads the avoid one."""

import numpy as np
import pytest

from core.errors import UserError
from core.planning.constraints import Constraint
from core.planning.mask_files import load_mask, save_masks

SHAPE = (6, 8)


def _mask(cells) -> np.ndarray:
    m = np.zeros(SHAPE, bool)
    for i, j in cells:
        m[i, j] = True
    return m


def test_each_painted_mode_round_trips(tmp_path):
    avoid, block = _mask([(1, 1), (1, 2)]), _mask([(4, 5)])
    extra = _mask([(2, 2)])
    written = save_masks((Constraint(avoid, "avoid"), Constraint(block, "block"), Constraint(extra, "avoid")),
                         SHAPE, tmp_path / "out" / "room")
    assert sorted(p.name for p in written) == ["room.avoid.npy", "room.block.npy"]
    back = {c.mode: c.mask for c in (load_mask(p, SHAPE) for p in written)}
    assert np.array_equal(back["avoid"], avoid | extra) and np.array_equal(back["block"], block)
    assert load_mask(tmp_path / "out" / "room.block.npy", SHAPE, "avoid").mode == "avoid"  # --avoid says so
    assert not list((tmp_path / "out").glob(".*"))  # no temporary files left


def test_nothing_painted_writes_nothing(tmp_path):
    with pytest.raises(UserError, match="no painted mask"):
        save_masks((Constraint(np.zeros(SHAPE, bool), "avoid"),), SHAPE, tmp_path / "room")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("content, says", [
    (np.ones((3, 3), bool), r"floor grid is \(6, 8\)"),
    (np.array(["a", "b"]), "floor grid"),
    (b"not an npy file", "cannot read the mask"),
])
def test_a_bad_mask_file_is_one_sentence(tmp_path, content, says):
    path = tmp_path / "m.avoid.npy"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        np.save(path, content)
    with pytest.raises(UserError, match=says) as e:
        load_mask(path, SHAPE)
    assert str(e.value).count(". ") == 0
