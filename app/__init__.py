"""The scenemotion application: the CLI, ModernGL rendering and the imgui-bundle studio."""
