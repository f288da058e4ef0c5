"""ModernGL renderables and offscreen (EGL) rendering, shared by the studio and the CLI.

Renderables take plain numpy arrays and own their GL objects; nothing here imports imgui.
"""
