"""Build Anny's model cache once, inside the checkout, and keep only what loading needs.

The first `Anny()` derives its data from MakeHuman assets (~1 min, ~0.8 GB of intermediate files);
afterwards only the compact per-topology files are read, so the intermediates are deleted.
Run as `python -m core.body.anny_cache` (the Makefile does).
"""

from __future__ import annotations

import sys
from pathlib import Path

from core.body.anny_body import TOPOLOGIES, _anny_model, cache_dir

_INTERMEDIATE = ("load_data_*", "build_model_data_*")


def build_cache() -> list[Path]:
    root = cache_dir()
    for topology in TOPOLOGIES.values():
        _anny_model(topology)
    for pattern in _INTERMEDIATE:
        for f in root.rglob(pattern):
            f.unlink()
    return sorted(root.rglob("*.safetensors"))


if __name__ == "__main__":
    files = build_cache()
    total = sum(f.stat().st_size for f in files) / 1e6
    print(f"Anny cache ready in {cache_dir()} ({len(files)} files, {total:.0f} MB)", file=sys.stderr)
