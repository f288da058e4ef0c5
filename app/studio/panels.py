"""The studio's docked panels (Pipeline, Timeline, Log) and its status bar; each reads and edits the state."""

from __future__ import annotations

import numpy as np
from imgui_bundle import imgui

from app.studio.state import MAX_SAMPLES, StudioState
from core.anchors.stage import parse_actions
from core.body.model import Phenotype
from core.data.motion import FPS
from core.errors import UserError
from core.pipeline import STAGES

STAGE_HELP = {
    "anchors": "stage 1: where and how the body rests for each action",
    "paths": "stage 2: the walk between consecutive anchors (Neural Mapper + A*)",
    "motion": "stage 3: the body's movement along each chosen path",
}


def _tip(text: str) -> None:
    if imgui.is_item_hovered():
        imgui.set_tooltip(text)


def pipeline_panel(state: StudioState) -> None:
    imgui.text("Actions")
    imgui.set_next_item_width(-1)
    _, state.actions = imgui.input_text("##actions", state.actions)
    _tip("comma-separated, in order: sit, lie, stand, walk, squat (e.g. lie,sit,stand)")
    try:
        names = parse_actions(state.actions)
    except UserError:
        names = []
        imgui.text_colored(imgui.ImVec4(0.8, 0.2, 0.2, 1), "use sit, lie, stand, walk, squat")
    imgui.separator()
    if imgui.begin_table("stages", 4, imgui.TableFlags_.sizing_stretch_prop):
        for label in ("stage", "seed", "K", ""):
            imgui.table_setup_column(label)
        imgui.table_headers_row()
        for stage in STAGES:
            imgui.push_id(stage)
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text(stage)
            _tip(STAGE_HELP[stage])
            imgui.table_next_column()
            imgui.set_next_item_width(-1)
            _, state.seeds[stage] = imgui.input_int("##seed", state.seeds[stage])
            _tip(f"seed of the {stage} stage: the same seed gives the same result")
            imgui.table_next_column()
            imgui.set_next_item_width(-1)
            _, state.samples[stage] = imgui.slider_int("##k", state.samples[stage], 1, MAX_SAMPLES)
            _tip(f"K: how many {stage} alternatives are computed and shown")
            imgui.table_next_column()
            if imgui.button(f"Resample {stage}"):
                state.resample(stage)
            _tip(f"new {stage} seed; only {stage} and what follows are recomputed")
            imgui.pop_id()
        imgui.end_table()
    body_shape(state)
    changed, on = imgui.checkbox("clean up", state.clean_up)
    _tip("post-optimise, as synth --optimise does: anchors polished and their limbs bent out of the scene;\n"
         "motions pushed out, feet planted, limbs bent out, what floats settled (seconds per segment)")
    if changed:
        state.set_clean_up(on)
    imgui.separator()
    imgui.begin_disabled(not names)
    if imgui.button("Run"):
        state.submit("run")
    imgui.end_disabled()
    _tip("compute every stage that changed (the cache answers the rest)")
    imgui.same_line()
    p = state.worker.progress
    if state.busy:
        if imgui.button("Cancel"):
            state.worker.cancel()
            state.say("cancelled: the previous result stays on screen")
        _tip("stop the computation; the edit stays in the history, Run computes it again")
        imgui.same_line()
        fraction = p.done / p.total if p and p.total else 0.0
        imgui.progress_bar(fraction, imgui.ImVec2(-1, 0), f"{p.stage}: {p.note}" if p else "starting")
    else:
        imgui.text("idle" if state.run is None else f"{len(state.run.result.motion)} frames ready")
    imgui.separator()
    imgui.text("Show")
    _, state.show_anchors = imgui.checkbox("anchors", state.show_anchors)
    imgui.same_line()
    _, state.show_ghosts = imgui.checkbox("ghosts", state.show_ghosts)
    _tip("the other anchor alternatives and runner-up candidates, translucent")
    imgui.same_line()
    _, state.show_paths = imgui.checkbox("paths", state.show_paths)
    imgui.same_line()
    _, state.show_body = imgui.checkbox("body", state.show_body)
    changed, state.show_heatmap = imgui.checkbox("validity heatmap for", state.show_heatmap)
    _tip("stage 1's placement score per floor cell for one action (best of 8 poses)")
    imgui.same_line()
    choices = names or [state.heatmap_action]
    current = choices.index(state.heatmap_action) if state.heatmap_action in choices else 0
    imgui.set_next_item_width(imgui.get_font_size() * 6)
    picked, current = imgui.combo("##heat_action", current, list(dict.fromkeys(choices)))
    state.heatmap_action = list(dict.fromkeys(choices))[current]
    wanted = state.show_heatmap and (state.heatmap is None or state.heatmap.action != state.heatmap_action)
    if (changed or picked) and wanted:
        state.ask_heatmap()


BODY_HELP = {
    "gender": "0 female, 1 male", "age": "0 newborn, 0.5 young adult, 1 old", "muscle": "0 little, 1 much",
    "weight": "0 light, 1 heavy", "height": "0 short, 1 tall", "proportions": "0 small limbs, 1 long limbs",
}


def body_shape(state: StudioState) -> None:
    """Anny's phenotype sliders: a new shape is committed when a slider is let go (one undo step)."""
    if not imgui.collapsing_header("Body shape"):
        return
    values = (state.body_draft or state.body).as_dict()
    released = False
    for name, value in values.items():
        imgui.set_next_item_width(imgui.get_font_size() * 12)
        _, values[name] = imgui.slider_float(name, value, 0.0, 1.0, "%.2f")
        _tip(f"{BODY_HELP[name]}; every stage runs again on the new body when you let go")
        released |= imgui.is_item_deactivated_after_edit()
    if imgui.button("Default body"):
        values, released = Phenotype().as_dict(), True
    _tip("Anny's average young adult (every control 0.5)")
    draft = Phenotype(**values)
    state.body_draft = None if released or draft == state.body else draft  # shown while dragged
    if released:
        state.set_body(draft)


def timeline_panel(state: StudioState) -> None:
    frames = len(state.run.result.motion) if state.run is not None else 0
    t = state.timeline
    if imgui.button("Pause" if t.playing else "Play"):
        t.playing = not t.playing and frames > 1
    _tip("play or pause the motion")
    imgui.same_line()
    _, t.loop = imgui.checkbox("loop", t.loop)
    imgui.same_line()
    _, t.trail = imgui.checkbox("trail", t.trail)
    _tip("ghosts of the body's last second and a half, fading with age")
    imgui.same_line()
    imgui.set_next_item_width(imgui.get_font_size() * 8)
    _, t.speed = imgui.slider_float("speed", t.speed, 0.25, 2.0, "%.2fx")
    imgui.same_line()
    imgui.set_next_item_width(-1)
    last = max(frames - 1, 0)
    moved, f = imgui.slider_int("##frame", int(round(t.frame)), 0, last,
                                f"frame %d / {last}  ({t.frame / FPS:.2f} s)")
    _tip("scrub: drag to any frame")
    if moved:
        t.frame = float(f)
    if state.run is not None:
        frame_marks(state)
    if state.run is not None and state.run.result.motion.actions is not None:
        acts = state.run.result.motion.actions
        imgui.text(f"action at this frame: {acts[min(int(round(t.frame)), len(acts) - 1)]}")


MARK_ROWS = {  # Timeline strip rows: what, colour (RGBA), what the tooltip says of a marked frame
    "left foot": ((0.25, 0.65, 0.3, 1.0), "left foot planted"),
    "right foot": ((0.15, 0.45, 0.75, 1.0), "right foot planted"),
    "inside": ((0.85, 0.2, 0.15, 1.0), "inside the scene (non-collision < 0.95 or sunk > 3 cm)"),
    "floating": ((0.95, 0.6, 0.1, 1.0), "floating > 3 cm above its support"),
    "pop or spin": ((0.75, 0.2, 0.8, 1.0), "a pop, spin or teleport (a joint over 4.5 m/s, the root over 900 deg/s "
                    "or the pelvis over 3 m/s)"),
}
MARK_ROW_PX = 6


def frame_marks(state: StudioState) -> None:
    """A strip under the scrubber, a row per MARK_ROWS entry: which frames have a foot down, and which the
    scene fit misses (click or drag to scrub there)."""
    marks, t = state.run.marks, state.timeline
    frames = len(marks.inside)
    corner = imgui.get_cursor_screen_pos()
    x0, y0 = corner.x, corner.y
    width = imgui.get_content_region_avail().x
    height = MARK_ROW_PX * len(MARK_ROWS)
    imgui.invisible_button("##marks", imgui.ImVec2(max(width, 1.0), height))
    at = int(np.clip((imgui.get_mouse_pos().x - x0) / max(width, 1.0) * frames, 0, frames - 1))
    if imgui.is_item_active():
        t.frame = float(at)
    draw = imgui.get_window_draw_list()
    draw.add_rect_filled(imgui.ImVec2(x0, y0), imgui.ImVec2(x0 + width, y0 + height),
                         imgui.get_color_u32(imgui.Col_.frame_bg))

    def x(frame: float) -> float:
        return x0 + width * frame / frames

    for row, (name, (rgba, _)) in enumerate(MARK_ROWS.items()):
        top = y0 + row * MARK_ROW_PX
        for a, b in marks.spans[name]:
            draw.add_rect_filled(imgui.ImVec2(x(a), top + 1), imgui.ImVec2(max(x(b), x(a) + 1), top + MARK_ROW_PX - 1),
                                 imgui.get_color_u32(imgui.ImVec4(*rgba)))
    playhead = x(t.frame + 0.5)
    draw.add_line(imgui.ImVec2(playhead, y0), imgui.ImVec2(playhead, y0 + height),
                  imgui.get_color_u32(imgui.Col_.text), 1.5)
    if imgui.is_item_hovered():
        said = [MARK_ROWS[k][1] for k, flags in marks.rows.items() if flags[at]]
        imgui.set_tooltip(f"frame {at} ({at / FPS:.2f} s): " + ("; ".join(said) or "no foot planted")
                          + f"\nrows: {', '.join(MARK_ROWS)}; {int(marks.inside.sum())} frames inside, "
                          f"{int(marks.floating.sum())} floating, {int(marks.jolts.sum())} pops or spins")


def log_panel(state: StudioState) -> None:
    if imgui.small_button("Clear"):
        state.log.clear()
    imgui.begin_child("log_lines")
    for line in state.log:
        imgui.text_wrapped(line)
    if imgui.get_scroll_y() >= imgui.get_scroll_max_y() - 1:
        imgui.set_scroll_here_y(1.0)  # follow new lines unless the user scrolled up
    imgui.end_child()


def history_panel(state: StudioState) -> None:
    """Every edit, oldest first: click one to go back (or forward) to it; later ones stay until a new edit."""
    labels = state.history.labels()
    if not labels:
        imgui.text_disabled("no edits yet")
        return
    here = len(state.history.past)
    for i, label in enumerate(labels):
        if i > here:
            imgui.push_style_color(imgui.Col_.text, imgui.get_style().color_(imgui.Col_.text_disabled))
        clicked = imgui.selectable(f"{i + 1:3d}  {label}###step{i}", i == here)[0]  # the id: its place only
        if i > here:
            imgui.pop_style_color()
        if clicked and i != here:
            state.go_to(i)


def status_bar(state: StudioState) -> None:
    imgui.text(f"{imgui.get_io().framerate:5.1f} FPS")
    imgui.same_line()
    if state.run is not None:
        r = state.run.result
        imgui.text("|  " + "  ".join(f"{k} {r.seconds.get(k, 0.0) * 1000:.0f} ms" for k in STAGES)
                   + f"  (recomputed: {', '.join(r.recomputed) or 'none'})")
        imgui.same_line()
    p = state.worker.progress
    if state.busy:
        imgui.text(f"|  computing {p.stage} {p.done}/{p.total}" if p else "|  computing")
