"""The paper's metrics and physical plausibility measures."""
