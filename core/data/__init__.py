"""Training data: procedural poses, motions and paths, and imported real mocap clips."""
