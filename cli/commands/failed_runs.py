"""Where a failed run leaves what it made: its traces (or a bench's rows) in a
new, uniquely named file of results/failed, never over another's.

Every command that runs keeps its failed runs through these, so that
FAILED_DIR is the one setting of the folder.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

FAILED_DIR = Path("results", "failed")
"""Where a failed run's traces go when no --traces file was given. The
commands keep what a failed run leaves through save_failed_traces (and
save_bench_rows) here, so that this is the one setting of the folder."""


def _failed_dir() -> Path:
    """results/failed under the current folder or, when the current one takes
    no files, a folder of the system's temporary folder only this user can
    enter (swerve.analysis.output.private_folder: never one a link planted
    there by someone else points elsewhere). Raises OSError when neither can
    be made."""
    from swerve.analysis.output import (
        OutputRefused,
        WriteFailed,
        check_writable_folder,
        private_folder,
    )

    try:
        FAILED_DIR.mkdir(parents=True, exist_ok=True)
        check_writable_folder(FAILED_DIR, str(FAILED_DIR))
        return FAILED_DIR
    except (OSError, OutputRefused, WriteFailed):
        return private_folder(tempfile.gettempdir(), "swerve-failed")


def save_failed_traces(result, label: str, command: str) -> Path | None:
    """Keeps a failed run's traces: a new, uniquely named CSV in results/failed
    (see _failed_dir), its name made of the time, ``label`` (reduced to
    letters, digits, ``.``, ``_`` and ``-``) and the pid."""
    import re

    from swerve.analysis.output import OutputRefused, WriteFailed, unique_file
    from swerve.analysis.run_files import write_traces_csv

    stamp = time.strftime("%Y%m%d-%H%M%S")
    label = re.sub(r"[^A-Za-z0-9._-]+", "_", str(label)).strip("._-")[:80] or "run"
    try:
        path = unique_file(
            _failed_dir(),
            f"{stamp}-{label}-{os.getpid()}",
            ".csv",
            lambda tmp: write_traces_csv(tmp, result),
        )
    except (OSError, OutputRefused, WriteFailed) as err:
        print(f"swerve {command}: the failed run's traces were not kept: {err}", file=sys.stderr)
        return None
    print(f"swerve {command}: traces written to {path}", file=sys.stderr)
    return path


def save_bench_rows(rows) -> Path:
    """The bench's rows as CSV in a new, uniquely named file of results/failed
    (_failed_dir), as a failed run's traces are kept."""
    from swerve.analysis.bench import write_csv
    from swerve.analysis.output import unique_file

    stamp = time.strftime("%Y%m%d-%H%M%S")
    return unique_file(
        _failed_dir(), f"{stamp}-bench-{os.getpid()}", ".csv", lambda tmp: write_csv(tmp, rows)
    )
