"""The package as a user installs it: built, checked, installed from its wheel outside the repository."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_the_wheel_installs_and_its_console_scripts_run() -> None:
    done = subprocess.run(
        [str(ROOT / "scripts" / "wheel_check.sh"), sys.executable],
        cwd=ROOT, capture_output=True, text=True, timeout=3600,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert "wheel check passed" in done.stdout
