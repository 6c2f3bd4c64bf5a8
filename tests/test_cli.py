"""The one command line, installed as a console script beside ``python -m synthesis``."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest


def test_the_synthesis_console_script_lists_every_command():
    script = Path(sys.executable).with_name("synthesis")
    if not script.exists():
        pytest.skip(f"{script} is not installed (pip install -e . puts it there)")
    out = subprocess.run([str(script), "--help"], capture_output=True, text=True, check=True).stdout
    assert out.startswith("usage: synthesis ")
    for command in ("corpus", "features", "train", "predict", "evaluate", "bundle", "demo"):
        assert f"    {command}" in out


def test_python_m_synthesis_is_the_same_command_line():
    out = subprocess.run([sys.executable, "-m", "synthesis", "train", "--help"], capture_output=True, text=True,
                         check=True).stdout
    assert "swdnn" in out and "hmmi" in out
