"""The studio's undo history: each step keeps the sentence that said what the edit was, and the History panel
can jump to any step, back or forward, in one go."""

from app.studio.history import History
from core.pipeline import Request


def _requests(n: int) -> list[Request]:
    return [Request.of("sit,stand", seed=k) for k in range(n)]


def test_steps_keep_their_sentences_through_undo_and_redo():
    h, rs = History(), _requests(3)
    for k, r in enumerate(rs):
        assert h.push(r, f"edit {k}")
    assert not h.push(rs[2], "again")  # nothing changed: no step
    assert h.labels() == ["edit 0", "edit 1", "edit 2"] and len(h.past) == 2
    assert h.undo() is rs[1] and h.label == "edit 1"
    assert h.labels() == ["edit 0", "edit 1", "edit 2"]  # the undone step is still listed, to redo
    assert h.redo() is rs[2] and h.label == "edit 2"


def test_going_to_a_step_jumps_back_and_forward():
    h, rs = History(), _requests(4)
    for k, r in enumerate(rs):
        h.push(r, f"edit {k}")
    assert h.go(0) is rs[0] and len(h.past) == 0 and len(h.future) == 3
    assert h.go(2) is rs[2] and h.label == "edit 2"
    assert h.go(2) is None and h.go(9) is None and h.current is rs[2]
    h.push(Request.of("lie", seed=7), "new edit")  # a new edit after going back drops what came later
    assert h.labels() == ["edit 0", "edit 1", "edit 2", "new edit"]


def test_the_clean_up_toggle_is_one_undo_step_that_post_optimises_every_stage():
    """The Pipeline panel's "clean up" asks for what `synth --optimise` does (anchors and motions post-optimised);
    undo puts the request and the checkbox back."""
    from types import SimpleNamespace

    from app.studio.state import StudioState
    from core.scene.builtin import resolve_scene

    sent = []
    state = StudioState(resolve_scene("studio"), SimpleNamespace(submit_run=sent.append))
    assert state.submit("run") and not sent[-1].optimise_motion and not sent[-1].optimise_anchors
    assert state.set_clean_up(True) and not state.set_clean_up(True)  # nothing changed: no step
    assert sent[-1].optimise_motion and sent[-1].optimise_anchors and state.history.label == "clean-up on"
    assert state.undo() and not state.clean_up and not sent[-1].optimise_motion
    assert state.redo() and state.clean_up and sent[-1].optimise_anchors
