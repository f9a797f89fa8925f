"""The ``swerve`` command's entry point: signals are handled from the first
moment, before the command's modules (numpy, pydrake) are imported.

Until ``swerve.cli.main`` installs its own handlers, Ctrl-C, SIGTERM or a closed
terminal (SIGHUP) end the command with its one line and exit code, nothing
having been written yet; Python's default would print a KeyboardInterrupt
traceback, or end it without a word.
"""

import os
import signal
import sys

_EXIT = {"SIGINT": (130, "interrupted"), "SIGTERM": (143, "terminated"), "SIGHUP": (129, "hung up")}


def _early(signum, frame):
    # Nothing has been written yet, and an exception raised here could come
    # out of a C extension's initialisation as an ImportError: end at once.
    code, what = _EXIT[signal.Signals(signum).name]
    command = next((a for a in sys.argv[1:] if not a.startswith("-")), None)
    name = f"swerve {command}" if command else "swerve"
    print(f"{name}: {what}, nothing written", file=sys.stderr, flush=True)
    os._exit(code)


def main(argv=None) -> int:
    signals = [getattr(signal, name) for name in _EXIT if hasattr(signal, name)]
    for number in signals:
        signal.signal(number, _early)
    try:
        from swerve.cli import main as run

        return run(argv)  # which handles the signals itself while it runs
    finally:
        for number in signals:
            signal.signal(number, signal.SIG_DFL)


if __name__ == "__main__":
    sys.exit(main())
