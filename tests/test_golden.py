"""The paper's experiment against its stored figures (tests/data/golden.json):
what a change to the code must not move, checked on every run instead of by
hand ("figures identical to the bit").

1. Every method's summary on the paper's experiment (Section 4.3, 6 s): Swerve's
   four variants (swerve.diagrams.variants.VARIANTS) and the baselines
   (BASELINES), key by key. Tolerances: exact for strings, booleans, None and
   integers (counts such as the integrator's steps); floats, alone or in lists,
   within 1e-9 relative (and 1e-15 absolute, for zeros; a NaN only as a NaN).
   The wall-time keys (WALL_TIME_KEYS) are measurements of the machine, not
   figures, and are left out. A key added to or removed from the summary
   fails the test too.
2. ``swerve paper``'s files (those of ``--no-animation``), by SHA-256: the CSVs (the summary
   table and each variant's traces) exact; the PNG figures exact too, but only
   where matplotlib and FreeType are the versions that wrote the stored hashes
   (a PNG is matplotlib's rendering: another version draws other bytes), and
   skipped otherwise, saying which versions differ. The diagram's graph (its
   layout is Graphviz's) and the report's text are not hashed.

After a change that moves the figures on purpose, write the file anew with
``python tests/test_golden.py`` (from the repository's root, Swerve installed)
and say in the commit why they moved.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from pathlib import Path

import pytest

GOLDEN = Path(__file__).resolve().parent / "data" / "golden.json"

WALL_TIME_KEYS = ("sim_wall_s", "controller_time_median_us", "controller_time_p99_us")
"""Summary keys that measure the machine's speed: not compared."""

REL, ABS = 1e-9, 1e-15


def summaries(runs: dict | None = None) -> dict:
    """Every method's summary on the paper's experiment, without the wall-time
    keys; ``runs`` (variant: SimulationResult) are reused where given."""
    from swerve.diagrams.run import simulate
    from swerve.diagrams.variants import BASELINES, VARIANTS

    runs = dict(runs or {})
    out = {}
    for method in VARIANTS + BASELINES:
        run = runs.get(method) or simulate(variant=method)
        out[method] = {k: v for k, v in run.summary.as_dict().items() if k not in WALL_TIME_KEYS}
    return out


def paper_files(out: Path) -> dict:
    """SHA-256 of the CSVs and the PNG figures of ``swerve paper`` in ``out``."""
    digest = {}
    for suffix in ("csv", "png"):
        digest[suffix] = {
            p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.glob(f"*.{suffix}"))
            if p.name != "diagram.png"  # Graphviz's layout, not the experiment's
        }
    return digest


def renderer() -> dict:
    import matplotlib
    from matplotlib import ft2font

    return {"matplotlib": matplotlib.__version__, "freetype": ft2font.__freetype_version__}


def write_paper(out: Path) -> None:
    from cli_runner import swerve

    done = swerve("paper", "--no-animation", "--out", str(out))
    assert done.returncode == 0, done.stderr


def _same(got, want, where: str) -> None:
    """Asserts ``got`` equals ``want`` within the module's tolerances."""
    if isinstance(want, float) and not isinstance(want, bool):
        assert isinstance(got, float), (where, got, want)
        if math.isnan(want):
            assert math.isnan(got), (where, got, want)
        else:
            assert math.isclose(got, want, rel_tol=REL, abs_tol=ABS), (where, got, want)
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), (where, got, want)
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _same(g, w, f"{where}[{i}]")
    else:  # str, bool, int, None: exact, and of the same type
        assert type(got) is type(want) and got == want, (where, got, want)


@pytest.fixture
def golden():
    return json.loads(GOLDEN.read_text())


def test_every_methods_summary_is_the_stored_one(golden, paper_runs):
    got = json.loads(json.dumps(summaries(paper_runs)))  # as stored: tuples are lists
    want = golden["summaries"]
    assert list(got) == list(want)
    for method, summary in want.items():
        assert list(got[method]) == list(summary), method  # the same keys, in order
        for key, value in summary.items():
            _same(got[method][key], value, f"{method}.{key}")


@pytest.fixture
def paper(paper_report):
    """The files of the suite's one ``swerve paper`` run (conftest.paper_report,
    which test_report checks too); its animation aside, they are the files
    ``swerve paper --no-animation`` writes, which main() hashes."""
    return paper_files(paper_report[0])


def test_the_papers_csvs_are_the_stored_bytes(golden, paper):
    assert paper["csv"] == golden["paper"]["csv"]


def test_the_papers_figures_are_the_stored_bytes(golden, paper):
    stored = golden["paper"]["renderer"]
    if renderer() != stored:
        pytest.skip(
            f"the PNGs' hashes are matplotlib's and FreeType's of {stored}, not {renderer()}"
        )
    assert paper["png"] == golden["paper"]["png"]


def main() -> None:
    """Writes tests/data/golden.json from the code as it is."""
    import tempfile

    sys.path.insert(0, str(GOLDEN.parent.parent))  # cli_runner
    with tempfile.TemporaryDirectory() as folder:
        write_paper(Path(folder) / "paper")
        files = paper_files(Path(folder) / "paper")
    data = {
        "summaries": summaries(),
        "paper": {"renderer": renderer(), **files},
    }
    GOLDEN.write_text(json.dumps(data, indent=1, sort_keys=False) + "\n")
    print(f"wrote {GOLDEN}")


if __name__ == "__main__":
    main()
