"""Where the project's shipped files live (the checkout is the install: `pip install -e .`)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ASSETS = ROOT / "assets"
SCENES = ASSETS / "scenes"
SHADERS = ROOT / "shaders"
CACHE = ROOT / ".cache"
