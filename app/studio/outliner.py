"""The Outliner (anchors, paths, motion segments: select, hide, choose an alternative) and the Inspector
(the selected item's values). A choice sets `StageSettings.choice` in a new committed request, so only
the stages downstream of it recompute, and it is one undo step like every edit.
"""

from __future__ import annotations

import math

from imgui_bundle import imgui

from app.studio.history import with_choice
from app.studio.state import StudioState
from core.data.motion import FPS

KINDS = (("anchor", "anchors", "Anchors"), ("path", "paths", "Paths"), ("motion", "motion", "Motions"))
HIDEABLE = ("anchor", "path")  # the body is one for all segments: the Pipeline panel's "body" hides it


def _tip(text: str) -> None:
    if imgui.is_item_hovered():
        imgui.set_tooltip(text)


def _items(state: StudioState, kind: str) -> list[str]:
    r = state.run.result
    if kind == "anchor":
        return [f"{i + 1}: {a.choice.action}" for i, a in enumerate(r.chosen_anchors)]
    acts = state.run.request.actions
    names = [f"{i + 1}: {acts[i]} -> {acts[i + 1]}" for i in range(len(acts) - 1)]
    return names if kind == "path" else names[:len(r.segments)]


def outliner_panel(state: StudioState) -> None:
    if state.run is None:
        imgui.text_disabled("run the pipeline to list anchors, paths and motions")
        return
    editable = state.committed is not None and state.committed.actions == state.run.request.actions
    for kind, stage, title in KINDS:
        names = _items(state, kind)
        if not names or not imgui.collapsing_header(title, imgui.TreeNodeFlags_.default_open):
            continue
        settings = getattr(state.committed if editable else state.run.request, stage)
        for i, name in enumerate(names):
            imgui.push_id(f"{kind}{i}")
            if kind in HIDEABLE:
                shown = (kind, i) not in state.hidden
                changed, shown = imgui.checkbox("##shown", shown)
                _tip(f"show or hide {kind} {i + 1} in the viewport")
                if changed:
                    (state.hidden.discard if shown else state.hidden.add)((kind, i))
                imgui.same_line()
            if imgui.selectable(name, state.selected == (kind, i), imgui.SelectableFlags_.allow_overlap,
                                imgui.ImVec2(imgui.get_font_size() * 7, 0))[0]:
                state.selected = (kind, i)
            _tip("select: its values show in the Inspector")
            if settings.samples > 1:
                imgui.same_line()
                imgui.set_next_item_width(-1)
                imgui.begin_disabled(not editable)
                k = settings.chosen(i)
                picked, k = imgui.combo("##choice", k, [f"alt {j + 1}/{settings.samples}"
                                                        for j in range(settings.samples)])
                imgui.end_disabled()
                _tip(f"which of the K {stage} alternatives goes downstream (only what follows recomputes)")
                if picked:
                    choose(state, stage, i, k)
            imgui.pop_id()


def choose(state: StudioState, stage: str, item: int, k: int) -> None:
    state.commit(with_choice(state.committed, stage, item, k),
                 f"chose {stage} alternative {k + 1} for item {item + 1}")


def inspector_panel(state: StudioState) -> None:
    if state.run is None or state.selected is None:
        imgui.text_disabled("select an anchor, path or motion in the Outliner (or click an anchor)")
        return
    kind, i = state.selected
    r, req = state.run.result, state.run.request
    rows: list[tuple[str, str]] = []
    if kind == "anchor" and i < len(r.chosen_anchors):
        c = r.chosen_anchors[i].choice
        moved = any(e.index == i for e in req.edits)
        rows = [("anchor", f"{i + 1} of {len(r.chosen_anchors)}"), ("action", c.action),
                ("alternative", f"{req.anchors.chosen(i) + 1} of {req.anchors.samples}"),
                ("xy", f"({c.xy[0]:.2f}, {c.xy[1]:.2f}) m"), ("yaw", f"{math.degrees(c.yaw) % 360:.0f} deg"),
                ("rest height", f"{c.z:+.3f} m"), ("score", f"{c.score:.3f}"),
                ("fits", "yes" if r.anchor_valid[i] else "no (moved where the pose does not fit)"),
                ("moved by hand", "yes" if moved else "no")]
    elif kind == "path" and i < len(r.chosen_paths):
        p = r.chosen_paths[i]
        rows = [("path", f"{i + 1}: anchor {i + 1} -> {i + 2}"),
                ("alternative", f"{req.paths.chosen(i) + 1} of {req.paths.samples}"),
                ("length", f"{p.length:.2f} m"), ("cost", f"{p.cost:.1f} (cell units)"),
                ("points", str(len(p.points))),
                ("alternatives' lengths", ", ".join(f"{q.length:.2f}" for q in r.paths[i]) + " m")]
    elif kind == "motion" and i < len(r.segments):
        m = r.segments[i][req.motion.chosen(i)]
        rows = [("segment", f"{i + 1}: {req.actions[i]} -> {req.actions[i + 1]}"),
                ("alternative", f"{req.motion.chosen(i) + 1} of {req.motion.samples}"),
                ("frames", f"{len(m)} ({len(m) / FPS:.2f} s at {FPS} fps)"),
                ("whole motion", f"{len(r.motion)} frames")]
    if not rows:
        imgui.text_disabled("the selected item is gone (the run has fewer items now)")
        return
    if imgui.begin_table("inspector", 2, imgui.TableFlags_.row_bg | imgui.TableFlags_.borders_inner_v):
        for key, value in rows:
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text_disabled(key)
            imgui.table_next_column()
            imgui.text(value)
        imgui.end_table()
