"""The ``swerve`` command line for the tests, two ways.

``swerve(*args, cwd=...)`` runs the command in this process, through
``swerve.cli.main`` (what the installed ``swerve`` entry point calls, after
its early signal handlers), as a fresh process would see it: every line that
Python or C++ prints on stdout and stderr is captured (file descriptors 1 and
2 included), Python's warnings filters are a fresh interpreter's, logging has
no handler (Drake's warnings reach stderr as in a process), and whatever the
command changes of the process is put back afterwards: the working folder,
os.environ (MPLCONFIGDIR), the signal handlers and the interval timer, the
warnings filters, sys.argv and tempfile's folder (read anew from TMPDIR, as
a process would). It returns what ``subprocess.run`` would: the
exit code, stdout and stderr as text.

``swerve_process(*args, cwd=..., timeout=...)`` runs the installed ``swerve``
command (or ``python -m swerve.cli`` where it is not on PATH) in a process
of its own, as a user would: for the smoke runs of exit codes, signals and
the entry point itself.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import traceback
import warnings


def command() -> list[str]:
    exe = shutil.which("swerve", path=os.path.dirname(sys.executable)) or shutil.which("swerve")
    return [exe] if exe else [sys.executable, "-m", "swerve.cli"]


def swerve_process(*args, cwd=None, timeout=600):
    """The finished run of the installed command: returncode, stdout, stderr (text)."""
    return subprocess.run(
        command() + list(args), capture_output=True, text=True, cwd=cwd, timeout=timeout
    )


_SIGNALS = [
    getattr(signal, name)
    for name in ("SIGINT", "SIGTERM", "SIGHUP", "SIGALRM")
    if hasattr(signal, name)
]


@contextlib.contextmanager
def _fresh_process_state(args):
    """Puts back what a command may change of the process (see the module's docstring)."""
    cwd, environ, argv = os.getcwd(), dict(os.environ), sys.argv
    handlers = {s: signal.getsignal(s) for s in _SIGNALS}
    timer = signal.getitimer(signal.ITIMER_REAL) if hasattr(signal, "setitimer") else None
    root = logging.getLogger()
    root_handlers = root.handlers[:]
    figures, temporary = _figures(), tempfile.tempdir
    try:
        sys.argv = ["swerve", *args]
        tempfile.tempdir = None  # gettempdir() reads TMPDIR again
        root.handlers = []  # no handler: logging's last resort prints on stderr
        with warnings.catch_warnings():
            # A fresh interpreter's filters (pytest's record and show more).
            warnings.resetwarnings()
            for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning):
                warnings.simplefilter("ignore", category, append=True)
            warnings.simplefilter("ignore", ResourceWarning, append=True)
            yield
    finally:
        sys.argv, tempfile.tempdir = argv, temporary
        root.handlers = root_handlers
        for s, handler in handlers.items():
            if handler is not None:
                signal.signal(s, handler)
        if timer is not None:
            signal.setitimer(signal.ITIMER_REAL, *timer)
        os.chdir(cwd)
        if dict(os.environ) != environ:
            os.environ.clear()
            os.environ.update(environ)
        _close_new_figures(figures)


def _figures():
    pyplot = sys.modules.get("matplotlib.pyplot")
    return set(pyplot.get_fignums()) if pyplot else set()


def _close_new_figures(before):
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot:
        for number in set(pyplot.get_fignums()) - before:
            pyplot.close(number)


@contextlib.contextmanager
def _captured():
    """Captures file descriptors 1 and 2 and sys.stdout and sys.stderr, in
    the order written; yields a dict that holds their text ("out", "err") after."""
    text = {}
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        streams = sys.stdout, sys.stderr
        for stream in streams:
            stream.flush()
        saved = os.dup(1), os.dup(2)
        try:
            os.dup2(out.fileno(), 1)
            os.dup2(err.fileno(), 2)
            sys.stdout = _text(1, "strict")
            sys.stderr = _text(2, "backslashreplace")
            try:
                yield text
            finally:
                for stream in (sys.stdout, sys.stderr):
                    with contextlib.suppress(Exception):
                        stream.flush()
                sys.stdout, sys.stderr = streams
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            text["out"], text["err"] = _read(out), _read(err)


def _text(fd: int, errors: str) -> io.TextIOWrapper:
    return io.TextIOWrapper(
        io.FileIO(fd, "w", closefd=False), encoding="utf-8", errors=errors, write_through=True
    )


def _read(file) -> str:
    file.seek(0)
    return file.read().decode("utf-8", errors="replace")


def swerve(*args, cwd=None, timeout=None):
    """The finished run of ``swerve ARGS`` in this process, in the folder
    ``cwd``: returncode, stdout, stderr (text), as subprocess.run gives them.

    ``timeout`` is taken for the calls written for swerve_process and not
    enforced: the command's own wall-time budget bounds it."""
    del timeout
    from swerve.cli import main

    args = [str(a) for a in args]
    with _fresh_process_state(args), _captured() as text:
        if cwd is not None:
            os.chdir(cwd)
        try:
            code = main(args)
        except SystemExit as exit:  # argparse's: --help, or a refused option
            code = exit.code
            if isinstance(code, str):
                print(code, file=sys.stderr)
                code = 1
        except KeyboardInterrupt:  # the test run's own Ctrl-C (main handles the command's)
            raise
        except BaseException:  # what Python does with an exception that ends a process
            traceback.print_exc()
            code = 1
        code = 0 if code is None else code
    return subprocess.CompletedProcess(["swerve", *args], code, text["out"], text["err"])
