"""Fixtures shared by the tests that open real windows."""

import os
import shutil
import subprocess

import pytest


@pytest.fixture(scope="session")
def display():
    """An Xvfb display (":N") for the whole test session; skips when there is none to be had."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb): the studio needs a display to test.")
    read, write = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(write), "-screen", "0", "1600x1000x24", "-nolisten", "tcp"],
                            pass_fds=(write,), stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as f:
        number = f.readline().strip()
    if not number:
        proc.kill()
        pytest.skip("Xvfb did not start: the studio needs a display to test.")
    yield f":{number}"
    proc.terminate()
    proc.wait(timeout=10)
