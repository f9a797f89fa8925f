"""The docs' generated lists are the code's: the scenario-file keys (from the
Scenario's dataclasses) and the summary's keys (from the Summary's fields).

``python tests/test_docs.py --update`` rewrites the blocks from the code.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from swerve.diagrams.scenario_file import keys_markdown as scenario_keys
from swerve.diagrams.summary import keys_markdown as summary_keys

DOCS = Path(__file__).resolve().parent.parent / "docs"

BLOCKS = {
    "scenario.md": ("scenario keys", scenario_keys),
    "summary.md": ("summary keys", summary_keys),
}


def _pattern(name: str) -> re.Pattern:
    return re.compile(rf"(<!-- BEGIN {name}[^>]*-->\n)(.*?)(<!-- END {name} -->)", re.S)


def block(page: str) -> str:
    name, _ = BLOCKS[page]
    match = _pattern(name).search((DOCS / page).read_text())
    assert match, f"docs/{page} has no generated block '{name}'"
    return match.group(2).rstrip("\n")


def test_the_scenario_keys_in_the_docs_are_the_dataclasses():
    assert block("scenario.md") == scenario_keys()


def test_the_summary_keys_in_the_docs_are_the_summary_fields():
    assert block("summary.md") == summary_keys()


def test_every_scenario_key_is_documented():
    from swerve.diagrams.scenario import file_keys

    for key in file_keys().values():
        assert key.doc, f"{key.key} has no documentation in its dataclass's docstring"


def _update() -> None:
    for page, (name, generate) in BLOCKS.items():
        path = DOCS / page
        text = _pattern(name).sub(
            lambda m, gen=generate: m.group(1) + gen() + "\n" + m.group(3), path.read_text()
        )
        path.write_text(text)


if __name__ == "__main__":
    if sys.argv[1:] == ["--update"]:
        _update()
