"""Body model, pose parameterisations and rotation utilities."""
