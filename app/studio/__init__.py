"""The imgui-bundle studio (DESIGN.md §8, STUDIO.md): viewport, pipeline, timeline and log panels."""
