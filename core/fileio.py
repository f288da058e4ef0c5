"""Writing output files so that a crash or a full disk never leaves a half-written file behind."""

from __future__ import annotations

import os
import secrets
from pathlib import Path


def write_atomically(files: dict[Path, bytes]) -> None:
    """Write every file under a temporary name in its folder first, then rename them all into place."""
    temps: list[Path] = []
    try:
        for target, data in files.items():
            temps.append(target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"))
            # open(..., "xb") rather than mkstemp: the file gets the user's umask, not mode 0600.
            with open(temps[-1], "xb") as handle:
                handle.write(data)
        for temp, target in zip(temps, files):
            os.replace(temp, target)
    finally:
        for temp in temps:
            temp.unlink(missing_ok=True)
