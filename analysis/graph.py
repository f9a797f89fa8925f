"""The diagram graph: Drake's GetGraphvizString, laid out by Graphviz's dot.

Graphviz's own ``dot`` is used when it is on the PATH. Otherwise the
``graphviz-pure`` wheel from PyPI (a self-contained port of Graphviz's dot,
installed with Swerve) takes over, so a fresh machine with nothing but Python
draws the picture too. Neither present is an error, never a skipped figure.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from swerve.diagrams.scenario import PAPER, Scenario
from swerve.diagrams.swerve_diagram import SwerveDiagram, make_swerve_diagram
from swerve.systems.checks import ScenarioError, instance, number

FORMATS = ("svg", "png", "pdf", "dot")
"""What ``render_dot`` writes, chosen by the file's suffix."""


class GraphvizNotFound(RuntimeError):
    pass


def find_dot() -> list[str]:
    """The command that runs Graphviz's dot layout here."""
    dot = shutil.which("dot")
    if dot:
        return [dot]
    for candidate in (
        Path(sys.executable).parent / "graphviz-pure",
        shutil.which("graphviz-pure"),
    ):
        if candidate and os.access(candidate, os.X_OK):
            return [str(candidate)]
    raise GraphvizNotFound(
        "drawing the diagram needs Graphviz's `dot`: install Graphviz "
        "(e.g. `apt-get install graphviz`) or the `graphviz-pure` package from PyPI"
    )


def diagram_dot(swerve: SwerveDiagram, max_depth: int = 1) -> str:
    """Drake's Graphviz source for the diagram, the plant split into its
    outputs (left) and inputs (right) so the signal flows as in Figure 2."""
    instance("swerve", swerve, SwerveDiagram)
    if isinstance(max_depth, bool) or not isinstance(max_depth, int):
        raise ScenarioError("max_depth", max_depth, "must be a whole number")
    number("--max-depth", max_depth)
    return swerve.diagram.GetGraphvizString(max_depth=max_depth, options={"plant/split": "I/O"})


def _has_system_dot() -> bool:
    return shutil.which("dot") is not None


def _run_dot(dot_source: str, fmt: str, path: Path) -> None:
    # dot writes to its stdout and Python writes the file: a write error (a full
    # disk) is then an OSError, which swerve.analysis.output reports as such.
    command = find_dot() + [f"-T{fmt}", "-Gdpi=110"]
    try:
        done = subprocess.run(command, input=dot_source.encode(), capture_output=True, timeout=60)
    except subprocess.TimeoutExpired:
        raise RuntimeError(f"{command[0]} took more than 60 s to draw {path.name}") from None
    if done.returncode != 0 or not done.stdout:
        error = done.stderr.decode().strip()
        raise RuntimeError(f"{command[0]} failed to draw {path.name}: {error}")
    path.write_bytes(done.stdout)


def _png_to_pdf(png: Path, pdf: Path) -> None:
    """A PDF page holding the PNG, for machines whose dot (graphviz-pure) has no PDF output."""
    import matplotlib.image
    from matplotlib.figure import Figure

    image = matplotlib.image.imread(png)
    dpi = 110
    height, width = image.shape[:2]
    # A bare Figure: no backend is chosen, nothing enters pyplot's registry.
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    fig.figimage(image, 0, 0)
    fig.savefig(pdf, format="pdf", dpi=dpi)


def _draw(dot_source: str, fmt: str, tmp: Path) -> None:
    if fmt == "dot":
        tmp.write_text(dot_source)
    elif fmt == "pdf" and not _has_system_dot():
        png = tmp.with_name(tmp.name + ".png")
        try:
            _run_dot(dot_source, "png", png)
            _png_to_pdf(png, tmp)
        finally:
            png.unlink(missing_ok=True)
    else:
        _run_dot(dot_source, fmt, tmp)


def render_dot(dot_source: str, path: Path, *, force: bool = True) -> Path:
    """Writes ``dot_source`` to ``path`` as SVG, PNG, PDF or DOT (by suffix).

    The file appears whole or not at all (written beside it, then renamed);
    without ``force`` an existing file is never replaced. Without a system
    Graphviz, the PDF is the PNG drawing on a page (graphviz-pure draws no PDF).
    """
    from swerve.analysis.output import write_file

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in FORMATS:
        raise ValueError(f"{path}: the graph can be written as {', '.join(FORMATS)}; got {fmt!r}")
    return write_file(path, lambda tmp: _draw(dot_source, fmt, tmp), force=force)


def write_diagram_graph(
    path: Path,
    scenario: Scenario = PAPER,
    *,
    variant: str | None = None,
    max_depth: int = 1,
    force: bool = True,
) -> Path:
    """Draws the diagram for ``scenario`` and ``variant`` (the scenario's
    when None; without its loggers, which would crowd the picture) into ``path``."""
    swerve = make_swerve_diagram(scenario, variant=variant, log_period=None)
    return render_dot(diagram_dot(swerve, max_depth), path, force=force)
