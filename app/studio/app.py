"""The studio's window: hello_imgui runner parameters, docking layout and callbacks.

`run_studio` opens the window and blocks until it closes. With `screenshot` it is scripted: it
renders `quit_after` frames (counted once the requested run has arrived), saves the whole window as
a PNG and exits. `test_function` hands the running app to the Dear ImGui Test Engine instead.
`session` reopens a saved session (its scene, request and view) exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from imgui_bundle import hello_imgui, imgui, immapp  # before anything that loads glfw

import moderngl  # noqa: E402
import numpy as np  # noqa: E402

from app.studio import outliner, panels  # noqa: E402
from app.studio.files import Files, apply_view  # noqa: E402
from app.studio.session import autosave_path, load_session  # noqa: E402
from app.studio.state import StudioState  # noqa: E402
from app.studio.viewport import Viewport  # noqa: E402
from app.studio.worker import Worker  # noqa: E402
from core.errors import UserError  # noqa: E402
from core.scene.scene import Scene  # noqa: E402

INI_NAME = "scenemotion_studio.ini"


@dataclass
class Script:
    """A scripted session: render `frames` frames after the run (if any) arrived, then exit."""

    frames: int
    wait_for_run: bool
    wait_for_heatmap: bool
    counted: int = 0

    def ready(self, state: StudioState) -> bool:
        if state.busy:
            return False
        if self.wait_for_run and state.run is None and not state.last_error:
            return False
        return not (self.wait_for_heatmap and state.heatmap is None and not state.last_error)


class Studio:
    """The running app: state, viewport (made once GL exists) and the hello_imgui callbacks."""

    def __init__(self, state: StudioState, script: Script | None = None) -> None:
        self.state, self.script = state, script
        self.viewport: Viewport | None = None
        self.files = Files(state)
        state.on_commit.append(self.files.do_autosave)
        self.always_active = script is not None  # scripts and tests must not wait on idling

    def post_init(self) -> None:
        ctx = moderngl.create_context(require=330)  # attaches to hello_imgui's current GL context
        self.viewport = self.files.viewport = Viewport(ctx, self.state)

    def before_exit(self) -> None:
        self.files.close()
        if self.viewport is not None:
            self.viewport.release()
        self.state.worker.close()

    def pre_new_frame(self) -> None:
        state = self.state
        state.frame_clock.tick(state.busy)
        had_run = state.run
        state.poll()
        if self.files.pending_view is not None and self.viewport is not None:
            apply_view(self.files.pending_view, self.viewport.orbit, state)
            self.files.pending_view = None
        if self.script is not None and state.run is not had_run and state.run is not None:
            # A still picture shows the body mid-motion, away from the first anchor it starts in.
            state.timeline.frame = float(len(state.run.result.motion) // 2)
        frames = len(state.run.result.motion) if state.run is not None else 0
        state.timeline.advance(imgui.get_io().delta_time, frames)
        # Idle at a low frame rate only when nothing moves; llvmpipe frames cost real CPU.
        params = hello_imgui.get_runner_params()
        params.fps_idling.enable_idling = not (self.always_active or state.timeline.playing or state.busy)
        if self.script is not None and self.script.ready(state):
            self.script.counted += 1
            if self.script.counted >= self.script.frames:
                params.app_shall_exit = True

    def viewport_window(self) -> None:
        if self.viewport is not None:
            self.viewport.show(self.state)

    def menus(self) -> None:
        self.files.menus()
        self.files.shortcuts()
        if imgui.begin_menu("Layout"):
            if imgui.menu_item("Reset layout", "", False)[0]:
                hello_imgui.get_runner_params().docking_params.layout_reset = True
            imgui.end_menu()

    def runner_params(self, size: tuple[int, int], save_layout: bool) -> hello_imgui.RunnerParams:
        p = hello_imgui.RunnerParams()
        p.app_window_params.window_title = f"scenemotion studio - {self.state.scene.name}"
        p.app_window_params.window_geometry.size = size
        p.app_window_params.restore_previous_geometry = False
        p.imgui_window_params.default_imgui_window_type = (
            hello_imgui.DefaultImGuiWindowType.provide_full_screen_dock_space)
        p.imgui_window_params.enable_viewports = False
        p.imgui_window_params.show_menu_bar = True
        p.imgui_window_params.show_status_bar = True
        p.imgui_window_params.show_status_fps = False  # the status bar shows its own, with stage timings
        p.renderer_backend_options.open_gl_options.anti_aliasing_samples = 0  # llvmpipe: 2.5x slower with MSAA
        p.callbacks.post_init = self.post_init
        p.callbacks.before_exit = self.before_exit
        p.callbacks.pre_new_frame = self.pre_new_frame
        p.callbacks.show_status = lambda: panels.status_bar(self.state)
        p.callbacks.show_menus = self.menus
        p.callbacks.show_gui = self.files.dialogs
        p.callbacks.before_swap = self.files.before_swap
        p.fps_idling.fps_idle = 10.0
        if save_layout:
            p.ini_filename = INI_NAME
            p.ini_folder_type = hello_imgui.IniFolderType.app_user_config_folder
        else:  # scripted runs must not depend on (or change) the user's saved layout
            p.ini_disable = True
        d = p.docking_params
        d.docking_splits = [
            hello_imgui.DockingSplit("MainDockSpace", "LeftSpace", imgui.Dir.left, 0.3),
            hello_imgui.DockingSplit("MainDockSpace", "BottomSpace", imgui.Dir.down, 0.16),
            hello_imgui.DockingSplit("LeftSpace", "LogSpace", imgui.Dir.down, 0.3),
            hello_imgui.DockingSplit("MainDockSpace", "RightSpace", imgui.Dir.right, 0.22),
            hello_imgui.DockingSplit("RightSpace", "InspectorSpace", imgui.Dir.down, 0.45),
        ]
        d.dockable_windows = [
            _window("Viewport", "MainDockSpace", self.viewport_window, no_padding=True),
            _window("Pipeline", "LeftSpace", lambda: panels.pipeline_panel(self.state)),
            _window("History", "LogSpace", lambda: panels.history_panel(self.state)),
            _window("Log", "LogSpace", lambda: panels.log_panel(self.state), focus=True),  # the tab in front
            _window("Outliner", "RightSpace", lambda: outliner.outliner_panel(self.state)),
            _window("Inspector", "InspectorSpace", lambda: outliner.inspector_panel(self.state)),
            _window("Timeline", "BottomSpace", lambda: panels.timeline_panel(self.state)),
        ]
        return p


def _window(label: str, space: str, gui: Callable[[], None], no_padding: bool = False,
            focus: bool = False) -> hello_imgui.DockableWindow:
    w = hello_imgui.DockableWindow(label, space, gui)
    w.focus_window_at_next_frame = focus
    if no_padding:
        w.imgui_window_flags = imgui.WindowFlags_.no_scrollbar | imgui.WindowFlags_.no_scroll_with_mouse
    return w


TEST_WATCHDOG_S = 600.0


def _patient_test_engine() -> None:
    """A driven session runs the pipeline several times: on a busy two-core machine that is more than the
    test engine's default 60 s before it aborts a test (the caller's own timeout still catches a hang)."""
    io = imgui.test_engine.get_io(hello_imgui.get_imgui_test_engine())
    io.config_watchdog_warning = io.config_watchdog_kill_test = TEST_WATCHDOG_S


def make_studio(scene: Scene, actions: str | None = None, seed: int = 0, samples: int = 3,
                heatmap: bool = False, script: Script | None = None, session: str | Path | None = None,
                autosave: Path | None = None) -> Studio:
    """The app object (a worker thread starts; a run and a heatmap are asked for when given)."""
    state = StudioState(scene, Worker(scene))
    state.seeds = {k: seed for k in state.seeds}
    state.samples = {k: samples for k in state.samples}
    studio = Studio(state, script)
    studio.files.autosave = autosave
    if session is not None:
        try:
            studio.files.adopt(load_session(session), session)
        except UserError:
            state.worker.close()
            raise
    elif actions:
        state.actions = actions
        if not state.submit("run"):
            state.worker.close()
            raise UserError(f"--actions {actions!r}: give a comma-separated list of sit, lie, stand, walk, squat.")
        state.heatmap_action = state.request().actions[0]
    if heatmap:
        state.show_heatmap = True
        state.ask_heatmap()
    return studio


def run_studio(scene: Scene | None, actions: str | None = None, seed: int = 0, samples: int = 3,
               size: tuple[int, int] = (1280, 720), screenshot: str | Path | None = None, quit_after: int = 3,
               heatmap: bool = False,
               test_function: Callable[[imgui.test_engine.TestContext, Studio], None] | None = None,
               session: str | Path | None = None) -> Studio:
    """Open the studio and block until it closes; returns the app (its state holds the last results).
    With `session` and no `scene`, the session's own scene opens; interactive runs autosave."""
    from app.render.png import check_png_path, save_png

    if screenshot is not None:
        check_png_path(screenshot)
        if quit_after < 1:
            raise UserError("--quit-after must be at least 1 frame.")
    if scene is None:
        from core.scene.builtin import DEFAULT_SCENE, resolve_scene

        scene = resolve_scene(load_session(session).scene if session is not None else DEFAULT_SCENE)
    interactive = screenshot is None and test_function is None
    script = Script(quit_after, bool(actions) or session is not None, heatmap) if screenshot is not None else None
    studio = make_studio(scene, actions, seed, samples, heatmap, script, session,
                         autosave_path() if interactive else None)
    params = studio.runner_params(size, save_layout=interactive)
    if test_function is not None:
        from imgui_bundle.immapp import testing

        studio.always_active = True
        params.callbacks.register_tests = _patient_test_engine
        testing.run(test_function=lambda ctx: test_function(ctx, studio), runner_params=params)
    else:
        immapp.run(params)
    if screenshot is not None:
        image = np.asarray(hello_imgui.final_app_window_screenshot())
        save_png(np.ascontiguousarray(image[..., :3]), screenshot)
        if actions and studio.state.run is None:
            raise UserError(f"the pipeline run failed (screenshot saved to {screenshot}): {studio.state.last_error}")
    return studio
