"""The imgui-bundle studio: viewport, pipeline, timeline and log panels."""
