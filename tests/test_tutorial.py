"""docs/tutorial.ipynb runs from top to bottom and shows what it says it shows.

The notebook is executed with nbclient in a kernel of this interpreter (so it
imports the Swerve under test), from the repository's root, as the Drake
course's repositories test their notebooks.
"""

import json
import sys
from pathlib import Path

import nbclient
import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "docs" / "tutorial.ipynb"
VARIANTS = ("none", "feedforward", "full", "governed")


def _text(cell) -> str:
    """Everything a code cell printed or displayed as text."""
    parts = []
    for output in cell.get("outputs", []):
        if output.output_type == "stream":
            parts.append(output.text)
        elif output.output_type in ("execute_result", "display_data"):
            parts.append(output.data.get("text/plain", ""))
    return "".join(parts)


def _displays(cell, mime: str) -> int:
    return sum(
        mime in output.get("data", {})
        for output in cell.get("outputs", [])
        if output.output_type in ("execute_result", "display_data")
    )


def _cell(nb, needle: str):
    """The one code cell whose source holds ``needle``."""
    found = [c for c in nb.cells if c.cell_type == "code" and needle in c.source]
    assert len(found) == 1, f"{len(found)} code cells hold {needle!r}"
    return found[0]


def test_committed_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, cell.source[:60]


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """The notebook executed in a "python3" kernel that is this interpreter.

    A kernel spec of that name is put first on JUPYTER_PATH, so a user's own
    "python3" kernel (another interpreter, without this Swerve) is not used.
    """
    home = tmp_path_factory.mktemp("jupyter")
    spec = home / "kernels" / "python3"
    spec.mkdir(parents=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    (spec / "kernel.json").write_text(
        json.dumps({"argv": argv, "display_name": "Python 3", "language": "python"})
    )
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("JUPYTER_PATH", str(home))
        mp.setenv("IPYTHONDIR", str(home / "ipython"))
        mp.setenv("MPLBACKEND", "Agg")  # the notebook selects the inline backend itself
        nb = nbformat.read(NOTEBOOK, as_version=4)
        client = nbclient.NotebookClient(
            nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}
        )
        client.execute()  # raises CellExecutionError on any cell's error
    return nb


def test_runs_without_errors(executed):
    for cell in executed.cells:
        if cell.cell_type != "code":
            continue
        assert cell.execution_count is not None, cell.source[:60]
        for output in cell.outputs:
            assert output.output_type != "error", f"{cell.source[:60]}: {output.get('ename')}"
            if output.output_type == "stream":
                assert "Traceback" not in output.text, cell.source[:60]


def test_shows_the_diagram(executed):
    cell = _cell(executed, "swerve = make_swerve_diagram(PAPER")
    text = _text(cell)
    for name in ("psi", "feedback_time_scaling", "pd", "clearance"):
        assert name in text
    for name in ("state", "torque", "s_feedback"):
        assert name in text
    graph = _cell(executed, "diagram_dot(")
    # graphviz-pure comes with Swerve, so the graph is drawn, not only its source printed.
    assert _displays(graph, "image/svg+xml") == 1, _text(graph)


def test_prints_the_summary_and_draws_the_figures(executed):
    assert "peak joint rate (rad/s)" in _text(_cell(executed, "print(result.summary.table())"))
    figures = sum(_displays(c, "image/png") for c in executed.cells if c.cell_type == "code")
    assert figures >= 5


def test_compares_every_variant(executed):
    text = _text(_cell(executed, "runs = {variant: simulate(PAPER"))
    lines = text.splitlines()
    assert lines[0].split()[0] == "variant"
    assert [line.split()[0] for line in lines[1:]] == list(VARIANTS)
    assert all(line.split()[-1] == "no" for line in lines[1:]), text  # none collides
    outcomes = _text(_cell(executed, "reference_clearance ="))
    assert "above V_max: True" in outcomes and "within V_max: True" in outcomes
    assert "(collides: True)" in outcomes
    tight = _text(_cell(executed, "tight = PAPER.replace"))
    assert "full" in tight and "governed" in tight
    assert "governed: rate above V_max 0.000 rad/s" in tight
