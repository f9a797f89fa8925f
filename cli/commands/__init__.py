"""The ``swerve`` command's subcommands, one module each.

Each command module (``simulate``, ``paper``, ``graph``, ``limits``,
``sweep``, ``scenes``, ``bench``, ``fit``) has ``add_parser(commands)``,
which adds its parser to the subparsers, and ``run(args)``, which runs it and
returns its exit code; ``swerve.cli`` lists them in COMMANDS, parses the
command line, and handles signals, budgets and errors around ``run``. Shared
by the commands: ``options`` (their options and argparse types) and
``inputs`` (the scenario and the arm the options describe). This module
holds what every command answers with: its exit codes, and BadInput.
"""

EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_CHECK_FAILED = 3
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143
EXIT_HUNG_UP = 129
EXIT_SIGNALLED = {
    "interrupted": EXIT_INTERRUPTED,
    "terminated": EXIT_TERMINATED,
    "hung up": EXIT_HUNG_UP,
}
"""128 + the signal's number, as a shell reports a command the signal ended."""


class BadInput(Exception):
    """Input the command refuses before running anything."""
