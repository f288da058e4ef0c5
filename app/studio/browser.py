"""A file browser drawn with ImGui: a path field, the folder's sub-folders and matching files, click to go.

Native dialogs (portable-file-dialogs) need zenity or kdialog on Linux and cannot be driven by the
test engine or seen in a screenshot; this one works the same on a desktop, under Xvfb and in tests.
`FileBrowser.show()` draws it inside the caller's window and returns a path once one is picked.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from imgui_bundle import imgui

MAX_ROWS = 200  # a huge folder lists its first entries; the path field reaches the rest


@dataclass
class FileBrowser:
    suffixes: tuple[str, ...]  # lower-case, with the dot: (".ply", ".glb")
    path: str = ""  # the field: a file to pick or a folder to list
    folder: Path = field(default_factory=Path.cwd)
    _listing: tuple[Path, list[Path], list[Path]] | None = None  # (folder, sub-folders, files), cached

    def entries(self) -> tuple[list[Path], list[Path]]:
        """(sub-folders, matching files) of the current folder, sorted, hidden ones left out."""
        if self._listing is None or self._listing[0] != self.folder:
            try:
                items = sorted((p for p in self.folder.iterdir() if not p.name.startswith(".")),
                               key=lambda p: p.name.lower())
            except OSError:
                items = []
            dirs = [p for p in items if p.is_dir()]
            files = [p for p in items if p.is_file() and p.suffix.lower() in self.suffixes]
            self._listing = (self.folder, dirs[:MAX_ROWS], files[:MAX_ROWS])
        return self._listing[1], self._listing[2]

    def go(self, folder: Path) -> None:
        self.folder, self._listing = folder.resolve(), None

    def show(self, label: str, rows: int = 10) -> Path | None:
        """Draw the browser; the picked file (a double-click, or Enter in the field) or None."""
        fs = imgui.get_font_size()
        imgui.set_next_item_width(fs * 28)
        entered, self.path = imgui.input_text(f"{label}##path", self.path, imgui.InputTextFlags_.enter_returns_true)
        if imgui.is_item_hovered():
            imgui.set_tooltip(f"a file ({', '.join(self.suffixes)}) or a folder to list; Enter opens it")
        if entered and self.path.strip():
            typed = Path(self.path.strip()).expanduser()
            if typed.is_dir():
                self.go(typed)
            else:
                return typed
        imgui.text_disabled(str(self.folder))
        picked = None
        if imgui.begin_child(f"{label}##list", imgui.ImVec2(fs * 28, fs * 1.45 * rows),
                             imgui.ChildFlags_.borders):
            dirs, files = self.entries()
            if self.folder.parent != self.folder and imgui.selectable("..", False)[0]:
                self.go(self.folder.parent)
            for d in dirs:
                if imgui.selectable(f"{d.name}/", False)[0]:
                    self.go(d)
                    break
            for f in files:
                clicked = imgui.selectable(f.name, self.path == str(f),
                                           imgui.SelectableFlags_.allow_double_click)[0]
                if clicked:
                    self.path = str(f)
                    if imgui.is_mouse_double_clicked(imgui.MouseButton_.left):
                        picked = f
        imgui.end_child()
        return picked
