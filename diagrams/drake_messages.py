"""Drake's words about a user's model, made fit for one line of Swerve's.

Drake says what it thinks of a model file in two ways: an exception when it
cannot load it (a RuntimeError from the parser or from Finalize, or, for a
C++ assertion such as a joint's lower limit above its upper one, a
SystemExit whose text is ``Failure at bazel-out/...: condition '...'
failed.``), and warnings logged through the Python logger ``drake`` while it
parses. ``plain`` turns either into one line without build paths;
``captured_warnings`` collects the warnings instead of letting them print;
``concerns_the_user`` tells the warnings about the model's meaning (an
invalid inertia, an ignored friction) from those about tags Drake skips
(``safety_controller``, ``gazebo``), which change nothing Swerve simulates.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import warnings

MAX_REASON = 300
"""The most characters of Drake's words one message repeats."""

_ASSERTION = re.compile(r"Failure at \S+ in (\w+)\(\): condition '(.*?)' failed\.?", re.S)

_ASSERTIONS = {
    "pos_lower_limits": "a joint's lower position limit is above its upper one, or not a number",
    "mass > 0": "a link's mass is not a positive number",
    "IsPhysicallyValid": "a link's mass and inertia are not physically valid",
}
"""Drake's C++ conditions, by a word of theirs, in plain words."""

_IGNORED = re.compile(
    r"\b(tag|attribute|element)\b.*\b(unsupported|ignored|ignoring)\b"
    r"|\bignor(ed|ing)\b.*\b(tag|attribute|element)\b",
    re.I | re.S,
)
"""A parse warning about a part of the file Drake skips, which Swerve does not use either."""


class ModelWarning(UserWarning):
    """A warning Drake gave about the user's model that concerns the run (an
    invalid inertia, a friction or a mimic coupling Drake does not simulate),
    said once in Swerve's words."""


def plain(text: str, path: str | None = None) -> str:
    """Drake's message as one line: its C++ assertions in plain words, the
    model file's path replaced by "line N" (the message names the file
    already), whitespace collapsed, at most MAX_REASON characters."""
    text = str(text)
    match = _ASSERTION.search(text)
    if match:
        function, condition = match.groups()
        said = next((words for key, words in _ASSERTIONS.items() if key in condition), None)
        text = _ASSERTION.sub(said or f"Drake's check {condition} failed in {function}()", text)
    if path:
        for spelling in (f"/{path}", path):
            text = re.sub(re.escape(spelling) + r":(\d+):", r"line \1:", text)
            text = text.replace(spelling, os.path.basename(path))
    text = re.sub(r"\b(error|warning): ", "", text)
    text = " ".join(text.split()).strip()
    if len(text) > MAX_REASON:
        text = text[: MAX_REASON - 3].rstrip() + "..."
    return text or "no reason given"


_INVALID_INERTIA = re.compile(
    r"invalid inertia|central inertia|PhysicallyValid|mass (is|must be)", re.I
)
"""A parse warning that Drake replaced a link's mass and inertia, which the
file gives as not physically valid (a nan, a negative mass, moments that
break the triangle inequality), by made-up ones: the arm simulated would not
be the file's."""


def replaced_inertia(messages: list[str], path: str | None = None) -> str | None:
    """The first warning that Drake replaced a link's mass or inertia, in one
    line; None when there is none."""
    return next((plain(m, path) for m in messages if _INVALID_INERTIA.search(m)), None)


def concerns_the_user(message: str) -> bool:
    """Whether a parse warning says something about what is simulated (not
    merely a tag or an attribute Drake skips)."""
    return not _IGNORED.search(message)


class _Collector(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record):
        self.messages.append(record.getMessage())


@contextlib.contextmanager
def captured_warnings():
    """Drake's log messages of WARNING and above, collected into the list
    this yields instead of printed (the ``drake`` logger stops passing them
    on meanwhile); Python warnings raised meanwhile are left as they are."""
    log = logging.getLogger("drake")
    collector = _Collector()
    propagate = log.propagate
    log.addHandler(collector)
    log.propagate = False
    try:
        yield collector.messages
    finally:
        log.removeHandler(collector)
        log.propagate = propagate


def warn_once(key: str, value: str, messages: list[str], path: str | None = None) -> None:
    """Says the messages that concern the user, each once, as ModelWarnings
    naming ``key`` and ``value`` (the arm's file)."""
    said = []
    for message in messages:
        line = plain(message, path)
        if concerns_the_user(message) and line not in said:
            said.append(line)
    for line in said:
        warnings.warn(f"{key} = {value!r}: Drake warns: {line}", ModelWarning, stacklevel=3)
