"""Runs the installed ``swerve`` command (or ``python -m swerve.cli`` where it
is not on PATH) as a user would, for the tests that go through the CLI."""

import os
import shutil
import subprocess
import sys


def command() -> list[str]:
    exe = shutil.which("swerve", path=os.path.dirname(sys.executable)) or shutil.which("swerve")
    return [exe] if exe else [sys.executable, "-m", "swerve.cli"]


def swerve(*args, cwd=None, timeout=600):
    """The finished run: returncode, stdout, stderr (text)."""
    return subprocess.run(
        command() + list(args), capture_output=True, text=True, cwd=cwd, timeout=timeout
    )
