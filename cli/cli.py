"""The ``swerve`` command line: simulate, paper, graph, limits, sweep, scenes, bench, fit.

Each command is a module of swerve.commands (its parser and its handler,
listed in COMMANDS); this module parses the command line, runs the command
under the signal handlers and its wall-time budget, turns each kind of error
into its one line and exit code, and keeps a failed run's traces
(results/failed).

Exit codes: 0 done; 1 a run failed (its traces are saved) or an output could
not be written; 2 bad input (nothing was run or written); 3 (simulate
--check) the run collided or exceeded V_max; 130 interrupted
(Ctrl-C), 143 terminated (SIGTERM) and 129 hung up (SIGHUP: the terminal
closed), with nothing written. No path prints a
traceback (set SWERVE_DEBUG=1 to see one for an internal error).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import warnings

from swerve.commands import (
    EXIT_BAD_INPUT,
    EXIT_RUN_FAILED,
    EXIT_SIGNALLED,
    BadInput,
    bench,
    fit,
    graph,
    limits,
    paper,
    scenes,
    simulate,
    sweep,
)
from swerve.commands.failed_runs import save_failed_traces
from swerve.commands.options import scenario_overrides
from swerve.systems.checks import ScenarioError

__all__ = [
    "COMMANDS",
    "main",
    "one_line_warnings",
    "save_failed_traces",
    "scenario_overrides",  # swerve.commands.options's, where it was before the split
]

COMMANDS = {
    "simulate": (simulate.add_parser, simulate.run),
    "paper": (paper.add_parser, paper.run),
    "graph": (graph.add_parser, graph.run),
    "limits": (limits.add_parser, limits.run),
    "sweep": (sweep.add_parser, sweep.run),
    "scenes": (scenes.add_parser, scenes.run),
    "bench": (bench.add_parser, bench.run),
    "fit": (fit.add_parser, fit.run),
}
"""Each command: the function that adds its parser, and its handler (the
modules of swerve.commands); the help lists them in this order."""


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swerve",
        description=(
            "Online obstacle avoidance for manipulators with joint-rate constraints (the paper's "
            "2-link arm, or any arm of revolute joints): the "
            "control system of 'Obstacle Avoidance of Manipulators with Rate Constraints' "
            "as a Drake diagram."
        ),
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (add_parser, _) in COMMANDS.items():
        add_parser(commands)
        commands.choices[name].set_defaults(command=name)
    return parser


@contextlib.contextmanager
def one_line_warnings(name: str):
    """Python warnings said as one line each, ``NAME: warning: ...`` (a
    ModelWarning is Swerve's words for what Drake said of the model), not
    Python's two lines of file, line number and source."""

    def show(message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())
        print(f"{name}: warning: {text}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield


def _matplotlib_folder() -> None:
    """Points matplotlib at a private temporary folder (MPLCONFIGDIR, removed
    at exit) where its own config or cache folder cannot be written (a
    read-only XDG_CACHE_HOME, say): it would print two warning lines at every
    start, and make such a folder itself."""
    import atexit
    import shutil

    if os.environ.get("MPLCONFIGDIR") or "matplotlib" in sys.modules:
        return
    home = os.path.expanduser("~")
    folders = [
        os.path.join(
            os.environ.get("XDG_CONFIG_HOME") or os.path.join(home, ".config"), "matplotlib"
        ),
        os.path.join(
            os.environ.get("XDG_CACHE_HOME") or os.path.join(home, ".cache"), "matplotlib"
        ),
    ]
    for folder in folders:
        try:
            os.makedirs(folder, exist_ok=True)
            if os.path.isdir(folder) and os.access(folder, os.W_OK):
                continue
        except OSError:
            pass
        private = tempfile.mkdtemp(prefix="swerve-matplotlib-")
        atexit.register(shutil.rmtree, private, ignore_errors=True)
        os.environ["MPLCONFIGDIR"] = private
        return


def main(argv=None) -> int:
    _matplotlib_folder()
    args = _build_parser().parse_args(argv)
    from swerve.analysis.output import OutputRefused, WriteFailed
    from swerve.diagrams import budget

    name = f"swerve {args.command}"

    def interrupted(kind: str) -> int:
        print(f"{name}: {kind}, nothing written", file=sys.stderr)
        return EXIT_SIGNALLED[kind]

    try:
        with (
            budget.handle_signals(),
            budget.wall_budget(args.max_wall_s),
            one_line_warnings(name),
        ):
            return COMMANDS[args.command][1](args)
    except KeyboardInterrupt:
        return interrupted("interrupted")
    except SystemExit as err:
        if not isinstance(err.code, str):  # argparse's, and sys.exit's
            raise
        # A C++ assertion of Drake's (pydrake raises it as a SystemExit with its
        # text): a defect, said in one line without its build paths.
        from swerve.diagrams.drake_messages import plain

        print(
            f"{name}: internal error: Drake stopped: {plain(err.code)} (nothing written; "
            "please report it)",
            file=sys.stderr,
        )
        return EXIT_RUN_FAILED
    except budget.Terminated:
        return interrupted(budget.signalled() or "terminated")
    except Exception as err:
        if budget.signalled():  # an error that a signal caused (see budget.signalled)
            return interrupted(budget.signalled())
        if isinstance(err, (BadInput, OutputRefused, ScenarioError)):
            print(f"{name}: error: {err}", file=sys.stderr)
            return EXIT_BAD_INPUT
        if isinstance(err, WriteFailed):
            print(f"{name}: error: {err}", file=sys.stderr)
            return EXIT_RUN_FAILED
        if isinstance(err, budget.WallTimeExceeded):
            print(f"{name}: {err} (--max-wall-s); nothing written", file=sys.stderr)
            return EXIT_RUN_FAILED
        if os.environ.get("SWERVE_DEBUG"):  # a defect: one line, not a traceback
            raise
        print(
            f"{name}: internal error: {type(err).__name__}: {err} (nothing written; "
            "SWERVE_DEBUG=1 shows the traceback; please report it)",
            file=sys.stderr,
        )
        return EXIT_RUN_FAILED


if __name__ == "__main__":
    sys.exit(main())
