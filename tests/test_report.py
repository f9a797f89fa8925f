"""``swerve paper`` and ``swerve graph``, run as a user would, and their files."""

import csv
import hashlib
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from PIL import Image
from test_cli import swerve

from swerve.analysis.run_files import TRACE_COLUMNS, summary_rows

FIGURES = {
    # name: the smallest (width, height) in pixels at the report's 110 dpi (the
    # figures are saved tight around their legends, so a little larger)
    "fig4_joint_space.png": (1100, 500),
    "fig4_workspace.png": (700, 700),
    "fig5_joint_rates.png": (1000, 650),
    "fig6_joint_angles.png": (1000, 650),
    "fig7_phi_r.png": (900, 550),
    "fig8_workspace.png": (700, 700),
    "clearance.png": (1000, 450),
    "time_scales.png": (1000, 600),
    "torques.png": (1000, 600),
}


def digest(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.fixture
def report(paper_report):
    """The suite's one ``swerve paper`` run (conftest.paper_report; test_golden reads it too)."""
    return paper_report


def test_progress_is_shown(report):
    _, done = report
    for line in (
        "[1/4] none",
        "[2/4] feedforward",
        "[3/4] full",
        "[4/4] governed",
        "animation recorded",
        "wrote",
    ):
        assert line in done.stderr
    assert done.stdout.strip().endswith("report.md")


def test_every_file_is_there_and_not_empty(report):
    out, _ = report
    expected = set(FIGURES) | {
        "diagram.svg",
        "diagram.png",
        "summary.csv",
        "summary.md",
        "report.md",
        "traces_none.csv",
        "traces_feedforward.csv",
        "traces_full.csv",
        "traces_governed.csv",
        "animation_full.html",
    }
    assert {p.name for p in out.iterdir()} == expected | {".swerve-report"}
    for name in expected:
        assert (out / name).stat().st_size > 100, name
    # No hidden half-written folder is left beside it.
    assert [p.name for p in out.parent.iterdir()] == ["paper"]


def test_images_decode_at_their_size(report):
    out, _ = report
    for name, size in FIGURES.items():
        with Image.open(out / name) as image:
            image.load()
            assert image.width >= size[0] and image.height >= size[1], (name, image.size)
            assert image.width <= 2 * size[0] and image.height <= 2 * size[1], (name, image.size)
    with Image.open(out / "diagram.png") as image:
        image.load()
        assert image.width > 1500 and image.height > 500
    root = ET.parse(out / "diagram.svg").getroot()
    assert root.tag.endswith("svg")
    text = (out / "diagram.svg").read_text()
    for block in (
        "reference",
        "eta",
        "psi",
        "feedback_time_scaling",
        "pd",
        "linearizing_torque",
        "clearance",
        "plant",
        "scene_graph",
    ):
        assert f"name={block}<" in text, block


def test_report_links_every_file_with_a_caption(report):
    out, _ = report
    text = (out / "report.md").read_text()
    for p in out.iterdir():
        if p.name not in ("report.md", ".swerve-report"):
            assert f"({p.name})" in text, p.name
    assert "| variant |" in text


def test_summary_table_equals_the_simulation_api(report, paper_runs):
    out, _ = report
    with open(out / "summary.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0][:3] == ["variant", "peak rate joint 1 (rad/s)", "peak rate joint 2 (rad/s)"]
    assert len(rows[0]) == 9
    expected = summary_rows(paper_runs)
    assert len(rows) == 1 + len(expected)
    for row, want in zip(rows[1:], expected, strict=True):
        assert row[0] == want[0]
        for got, value in zip(row[1:], want[1:], strict=True):
            if value is None:
                assert got == ""
            else:
                assert math.isclose(float(got), value, rel_tol=1e-12, abs_tol=1e-15), (
                    row[0],
                    got,
                    value,
                )


def test_traces_have_named_columns_with_units(report, paper_runs):
    out, _ = report
    header = (out / "traces_full.csv").read_text().splitlines()[0].split(",")
    traces = paper_runs["full"].traces
    assert header == [f"{n} [{u}]" for n, u, trace, _ in TRACE_COLUMNS if trace in traces]
    # Every signal of Swerve's chain, none of a baseline's.
    assert {"phi [rad]", "s [1]", "theta_d1 [rad]", "clearance [m]"} <= set(header)
    assert not {"slack [1]", "q_cmd1 [rad]"} & set(header)
    data = np.loadtxt(out / "traces_full.csv", delimiter=",", skiprows=1)
    traces = paper_runs["full"].traces
    np.testing.assert_allclose(data[:, 0], traces["t"], rtol=1e-8)
    np.testing.assert_allclose(
        data[:, header.index("theta1_dot [rad/s]")],
        traces["theta_dot"][:, 0],
        rtol=1e-8,
        atol=1e-12,
    )
    np.testing.assert_allclose(
        data[:, header.index("clearance [m]")], traces["clearance"], rtol=1e-8
    )


def test_animation_is_self_contained(report):
    out, _ = report
    html = (out / "animation_full.html").read_text()
    assert "set_animation" in html
    assert 'src="http' not in html


def test_a_second_run_without_force_refuses_and_keeps_the_first(report):
    out, _ = report
    before = digest(out)
    done = swerve("paper", "--out", str(out))
    assert done.returncode == 2
    assert "exists; pass --force" in done.stderr
    assert digest(out) == before


def test_force_replaces_a_swerve_report_whole(tmp_path):
    out = tmp_path / "paper"
    done = swerve("paper", "--out", str(out), "--no-animation", "--duration", "1")
    assert done.returncode == 0, done.stderr
    first = (out / "summary.csv").read_text()
    done = swerve("paper", "--out", str(out), "--force", "--no-animation", "--duration", "1.5")
    assert done.returncode == 0, done.stderr
    assert (out / "summary.csv").read_text() != first
    assert "animation_full.html" not in {p.name for p in out.iterdir()}
    assert [p.name for p in tmp_path.iterdir()] == ["paper"]  # no temporaries, no lock


def test_force_never_replaces_a_folder_swerve_did_not_write(tmp_path):
    out = tmp_path / "paper"
    out.mkdir()
    (out / "old.txt").write_text("somebody's work")
    done = swerve("paper", "--out", str(out), "--force", "--no-animation")
    assert done.returncode == 2
    assert "not a report folder Swerve wrote" in done.stderr
    assert (out / "old.txt").read_text() == "somebody's work"
    assert [p.name for p in tmp_path.iterdir()] == ["paper"]


@pytest.mark.parametrize("suffix", ["svg", "png", "dot"])
def test_graph_writes_the_diagram(tmp_path, suffix):
    out = tmp_path / f"diagram.{suffix}"
    done = swerve("graph", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert out.stat().st_size > 1000
    if suffix == "png":
        with Image.open(out) as image:
            image.load()
    if suffix == "dot":
        assert out.read_text().startswith("digraph")
    # Not overwritten without --force.
    before = out.read_bytes()
    done = swerve("graph", "--out", str(out))
    assert done.returncode == 2 and "pass --force" in done.stderr
    assert out.read_bytes() == before


def test_graph_rejects_an_unknown_format(tmp_path):
    done = swerve("graph", "--out", str(tmp_path / "diagram.jpg"))
    assert done.returncode == 2
    assert "must be one of .svg, .png, .pdf, .dot" in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_animation_is_written_from_the_runs_record(tmp_path):
    from swerve.analysis.animation import write_animation
    from swerve.diagrams import PAPER, simulate

    short = simulate(PAPER, variant="full", duration=0.3)
    text = write_animation(tmp_path / "a.html", PAPER, short, "full").read_text()
    assert text.lstrip().lower().startswith("<!doctype html") or "<html" in text[:200].lower()
    assert len(text) > 100_000  # the models and the recorded frames, offline
    # The frames are the run's own: a longer run records more of them.
    longer = simulate(PAPER, variant="full", duration=1.5)
    assert len(write_animation(tmp_path / "b.html", PAPER, longer, "full").read_text()) > len(text)
