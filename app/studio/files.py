"""The File and Edit menus and their dialogs: scenes (open any mesh file), sessions (save, open,
autosave), export of the chosen motion, painted masks out to and in from files (core.planning.mask_files,
what `synth --avoid` reads), screenshots, undo and redo with their shortcuts.

Exports encode on a background thread (GLB skinning takes a while) and report to the Log; a
screenshot is read from the window's framebuffer after the UI was drawn and before it is swapped,
so it shows exactly the frame on screen, UI included.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from imgui_bundle import imgui

from app.exports import ALL, DESCRIPTIONS, PICTURES, export_files
from app.render.motion_pictures import ffmpeg_available
from app.studio import session as sessions
from app.studio.browser import FileBrowser
from app.studio.editing import constraints_of, masks_of
from app.studio.history import with_constraints
from app.studio.state import StudioState
from app.studio.viewport import OrbitCamera, Viewport
from core.errors import UserError
from core.export.writer import FORMATS
from core.planning.mask_files import load_mask, save_masks
from core.scene.scene import Scene

CAMERA_FIELDS = ("yaw", "pitch", "distance", "ortho", "ortho_height")
MESH_SUFFIXES = (".ply", ".obj", ".glb", ".gltf", ".stl")
UP_CHOICES = ("auto", "z", "y", "x", "-z", "-y", "-x")  # as `scenemotion --up`; auto: detected
UNIT_CHOICES = ("auto", "m", "cm", "mm")


def view_of(viewport: Viewport | None, state: StudioState) -> dict:
    view: dict = {"frame": state.timeline.frame}
    if viewport is not None:
        o = viewport.orbit
        view["camera"] = {"target": [float(v) for v in o.target], **{f: getattr(o, f) for f in CAMERA_FIELDS}}
    return view


def apply_view(view: dict, orbit: OrbitCamera, state: StudioState) -> None:
    cam = view.get("camera")
    if isinstance(cam, dict):
        try:
            orbit.target = np.asarray(cam["target"], float).reshape(3)
            for f in CAMERA_FIELDS:
                setattr(orbit, f, type(getattr(orbit, f))(cam[f]))
        except (KeyError, TypeError, ValueError):
            state.say("the session's camera is malformed: the view stays as it is")
    state.timeline.frame = float(view.get("frame", 0.0))


@dataclass
class Files:
    state: StudioState
    viewport: Viewport | None = None
    dialog: str | None = None  # "scene" | "save" | "open" | "export" | "masks_out" | "masks_in" while open
    session_path: str = "session.json"
    export_folder: str = "exports"
    export_stem: str = ""
    formats: dict[str, bool] = field(default_factory=lambda: {f: f not in PICTURES for f in ALL})
    autosave: Path | None = None  # None: scripted runs and tests that did not ask for one
    pending_screenshot: Path | None = None
    pending_view: dict | None = None  # a loaded session's camera, applied once the viewport exists
    mask_stem: str = "exports/masks"
    scenes: FileBrowser = field(default_factory=lambda: FileBrowser(MESH_SUFFIXES))
    masks: FileBrowser = field(default_factory=lambda: FileBrowser((".npy",)))
    scene_up: str = "auto"
    scene_units: str = "auto"
    _pool: ThreadPoolExecutor = field(default_factory=lambda: ThreadPoolExecutor(1, "scenemotion-export"))

    # --- actions (the menus, shortcuts and tests call these) --------------------------------------

    def session(self) -> sessions.Session | None:
        r = self.state.committed
        if r is None:
            return None
        return sessions.Session(sessions.scene_reference(self.state.scene), r, view_of(self.viewport, self.state))

    def save(self, path: str | Path) -> bool:
        s = self.session()
        if s is None:
            self.state.say("nothing to save yet: run the pipeline first")
            return False
        try:
            written = sessions.save_session(path, s)
        except UserError as e:
            self.state.say(str(e))
            return False
        self.state.say(f"session saved to {written}")
        return True

    def do_autosave(self) -> None:
        s = self.session()
        if self.autosave is None or s is None:
            return
        try:
            sessions.save_session(self.autosave, s)
        except UserError as e:
            self.state.say(f"autosave failed (the session in the window is intact): {e}")

    def open_scene(self, path: str | Path, up: str = "auto", units: str = "auto") -> None:
        """Load a scene mesh in the background; once it is in, the window shows it and runs the Pipeline
        panel's actions there. A file that is not a usable scene is one Log line and nothing changes."""
        def load() -> Scene:
            from core.scene.builtin import resolve_scene

            return resolve_scene(str(path), None if up == "auto" else up, None if units == "auto" else units)

        def done(scene: Scene) -> str:
            self.state.replace_scene(scene)
            if self.viewport is not None:
                self.viewport.show_scene(scene, self.state.plain_scene)
            self.state.submit("run")
            return f"opened scene {scene.name} ({path}): {scene.normalisation.describe()}"

        self.state.later(self._pool.submit(load), done, f"opening scene {path}")
        self.state.say(f"loading scene {path} ...")

    def open(self, path: str | Path) -> bool:
        """Open a session of this window's scene; any problem is one Log line and nothing changes."""
        try:
            self.adopt(sessions.load_session(path), path)
        except UserError as e:
            self.state.say(str(e))
            return False
        return True

    def adopt(self, s: sessions.Session, path: str | Path) -> None:
        """Make a loaded session the current request (one undo step) and its view the camera's."""
        here = sessions.scene_reference(self.state.scene)
        if s.scene != here:
            raise UserError(f"session {path} is for scene {s.scene!r} and this window shows {here!r}: "
                            f"open it with `scenemotion studio --session {path}`; nothing was changed.")
        self.state.show_request(s.request)
        self.state.commit(s.request, f"opened session {path}")
        self.pending_view = s.view

    def export(self, folder: str | Path, stem: str, formats: tuple[str, ...] = FORMATS) -> bool:
        """Write the chosen motion in the background (pictures rendered offline with the scene); the Log
        says which files (or why not)."""
        run = self.state.run
        if run is None:
            self.state.say("nothing to export yet: run the pipeline first")
            return False
        motion = run.result.motion

        def done(files: list[Path]) -> str:
            return "exported " + ", ".join(str(p) for p in files)

        self.state.later(self._pool.submit(export_files, motion, folder, stem, formats, self.state.scene), done,
                         "export")
        self.state.say(f"exporting {len(motion)} frames as {', '.join(formats)} to {folder}")
        return True

    def export_masks(self, stem: str | Path) -> bool:
        """The committed painted masks as stem.avoid.npy / stem.block.npy; the Log says which (or why not)."""
        r = self.state.committed
        try:
            if r is None:
                raise UserError("nothing to export yet: run the pipeline first.")
            written = save_masks(r.constraints, self._grid_shape(), stem)
        except UserError as e:
            self.state.say(str(e))
            return False
        self.state.say("masks saved to " + ", ".join(str(p) for p in written))
        return True

    def import_mask(self, path: str | Path) -> bool:
        """Add a mask file's cells to the painted ones (its mode from its name, *.block.npy, else avoid):
        one undo step, and the paths re-plan."""
        r = self.state.committed
        try:
            if r is None:
                raise UserError("run the pipeline first: a mask is added to the current request.")
            shape = self._grid_shape()
            added = load_mask(path, shape)
        except UserError as e:
            self.state.say(str(e))
            return False
        merged = constraints_of(masks_of((*r.constraints, added), shape))
        self.state.commit(with_constraints(r, merged), f"imported {int(added.mask.sum())} {added.mode} cells from "
                                                       f"{path}; re-planning paths")
        return True

    def _grid_shape(self) -> tuple[int, int]:
        return self.state.worker.pipeline.planning.grid.shape

    def screenshot(self, path: str | Path | None = None) -> Path:
        """Save the next frame of the whole window (UI included) as a PNG."""
        self.pending_screenshot = Path(path or Path(self.export_folder) / time.strftime("screenshot-%Y%m%d-%H%M%S.png"))
        return self.pending_screenshot

    def before_swap(self) -> None:
        """Read the finished frame back (hello_imgui's before_swap: the UI is drawn, not yet shown)."""
        if self.pending_screenshot is None or self.viewport is None:
            return
        from app.render.png import save_png

        path, self.pending_screenshot = self.pending_screenshot, None
        io = imgui.get_io()
        w = int(io.display_size.x * io.display_framebuffer_scale.x)
        h = int(io.display_size.y * io.display_framebuffer_scale.y)
        raw = self.viewport.screen.read(viewport=(0, 0, w, h), components=3)
        image = np.frombuffer(raw, np.uint8).reshape(h, w, 3)[::-1]  # GL rows are bottom-up
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            save_png(np.ascontiguousarray(image), path)
            self.state.say(f"screenshot saved to {path}")
        except (OSError, UserError) as e:
            self.state.say(f"screenshot not saved to {path}: {e}")

    def close(self) -> None:
        self._pool.shutdown(wait=True)  # an export in progress finishes; its files are never half-written

    # --- menus, shortcuts, dialogs -----------------------------------------------------------------

    def menus(self) -> None:
        st = self.state
        if imgui.begin_menu("File"):
            for label, dialog, tip in (("Open scene...", "scene", "any room mesh: PLY, OBJ, GLB, glTF or STL"),
                                       ("Open session...", "open", "reopen a saved session of this scene"),
                                       ("Save session...", "save", "actions, seeds, choices, moves, masks, view"),
                                       ("Export motion...", "export", "the chosen motion as npz / bvh / glb"),
                                       ("Export masks...", "masks_out",
                                        "the painted regions as .npy grids (`synth --avoid` reads the avoid one)"),
                                       ("Import mask...", "masks_in", "add a .npy grid's cells to the painted ones")):
                if imgui.menu_item(label, "", False)[0]:
                    self.dialog = dialog
                _tip(tip)
            if imgui.menu_item("Open autosave", "", False, self.autosave is not None)[0]:
                self.open(self.autosave)
            _tip(f"the session as it was after the last edit ({self.autosave})")
            if imgui.menu_item("Screenshot", "", False)[0]:
                self.screenshot()
            _tip(f"save the window as a PNG in {self.export_folder}")
            imgui.end_menu()
        if imgui.begin_menu("Edit"):
            if imgui.menu_item("Undo", "Ctrl+Z", False, bool(st.history.past))[0]:
                st.undo()
            if imgui.menu_item("Redo", "Ctrl+Shift+Z / Ctrl+Y", False, bool(st.history.future))[0]:
                st.redo()
            imgui.end_menu()

    def shortcuts(self) -> None:
        if imgui.get_io().want_text_input:  # a text field has its own undo
            return
        ctrl, shift = imgui.Key.mod_ctrl, imgui.Key.mod_shift
        if imgui.is_key_chord_pressed(ctrl | imgui.Key.z):
            self.state.undo()
        elif imgui.is_key_chord_pressed(ctrl | shift | imgui.Key.z) or imgui.is_key_chord_pressed(ctrl | imgui.Key.y):
            self.state.redo()

    def dialogs(self) -> None:
        if self.dialog is None:
            return
        titles = {"scene": "Open scene", "save": "Save session", "open": "Open session", "export": "Export motion",
                  "masks_out": "Export masks", "masks_in": "Import mask"}
        vp = imgui.get_main_viewport()
        imgui.set_next_window_pos(vp.get_center(), imgui.Cond_.appearing, imgui.ImVec2(0.5, 0.5))
        opened, keep = imgui.begin(titles[self.dialog], True, imgui.WindowFlags_.always_auto_resize
                                   | imgui.WindowFlags_.no_collapse | imgui.WindowFlags_.no_docking)
        if opened:
            imgui.set_next_item_width(imgui.get_font_size() * 24)
            if self.dialog == "export":
                self._export_fields()
            elif self.dialog == "scene":
                keep = keep and not self._scene_fields()
            elif self.dialog == "masks_in":
                chosen = _confirmed(self.masks, self.masks.show("mask"), "Import",
                                    "add its cells to the painted ones (*.block.npy blocks, any other avoids)")
                if chosen is not None and self.import_mask(chosen):
                    keep = False
            elif self.dialog == "masks_out":
                _, self.mask_stem = imgui.input_text("name", self.mask_stem)
                _tip("writes name.avoid.npy and / or name.block.npy")
                if imgui.button("Export") and self.export_masks(self.mask_stem):
                    keep = False
            else:
                _, self.session_path = imgui.input_text("file", self.session_path)
                _tip("a .json session file")
                if imgui.button("Save" if self.dialog == "save" else "Open"):
                    done = self.save(self.session_path) if self.dialog == "save" else self.open(self.session_path)
                    keep = keep and not done
            imgui.same_line()
            if imgui.button("Cancel"):
                keep = False
        imgui.end()
        if not keep:
            self.dialog = None

    def _scene_fields(self) -> bool:
        """The Open scene dialog's browser and options; True once a scene is being opened."""
        picked = self.scenes.show("mesh")
        fs = imgui.get_font_size()
        for label, attr, choices, tip in (("up", "scene_up", UP_CHOICES, "the mesh's up axis (auto: detected)"),
                                          ("units", "scene_units", UNIT_CHOICES, "the mesh's units (auto: detected)")):
            imgui.set_next_item_width(fs * 5)
            current = choices.index(getattr(self, attr))
            changed, k = imgui.combo(label, current, list(choices))
            if changed:
                setattr(self, attr, choices[k])
            _tip(tip)
            imgui.same_line()
        imgui.new_line()
        chosen = _confirmed(self.scenes, picked, "Open",
                            "load the mesh and run the pipeline's actions in it (the current scene's edits and "
                            "history go)")
        if chosen is not None:
            self.open_scene(chosen, self.scene_up, self.scene_units)
            return True
        return False

    def _export_fields(self) -> None:
        _, self.export_folder = imgui.input_text("folder", self.export_folder)
        _tip("created if it does not exist")
        if not self.export_stem and self.state.run is not None:
            self.export_stem = f"{self.state.scene.name}_{'-'.join(self.state.run.request.actions)}"
        imgui.set_next_item_width(imgui.get_font_size() * 24)
        _, self.export_stem = imgui.input_text("name", self.export_stem)
        _tip("files are folder/name.npz, .bvh, .glb, .png, .gif, .mp4")
        for f in ALL:
            usable = f != "mp4" or ffmpeg_available()
            imgui.begin_disabled(not usable)
            _, on = imgui.checkbox(f, self.formats[f] and usable)
            imgui.end_disabled()
            self.formats[f] = on and usable
            _tip(DESCRIPTIONS[f] if usable else "writing .mp4 needs the imageio-ffmpeg package")
            imgui.same_line()
        imgui.new_line()
        chosen = tuple(f for f, on in self.formats.items() if on)
        imgui.begin_disabled(not chosen or self.state.run is None)
        if imgui.button("Export"):
            if self.export(self.export_folder, self.export_stem, chosen):
                self.dialog = None
        imgui.end_disabled()
        _tip("pictures and videos are rendered frame by frame with the scene, not captured from the screen")


def _confirmed(browser: FileBrowser, picked: Path | None, button: str, tip: str) -> Path | None:
    """A browser's confirm button (enabled once its field names a file): the file picked in the browser
    or confirmed with the button, else None."""
    chosen = picked or (Path(browser.path) if Path(browser.path).is_file() else None)
    imgui.begin_disabled(chosen is None)
    clicked = imgui.button(button)
    imgui.end_disabled()
    _tip(tip)
    imgui.same_line()
    return chosen if clicked or picked is not None else None


def _tip(text: str) -> None:
    if imgui.is_item_hovered():
        imgui.set_tooltip(text)
