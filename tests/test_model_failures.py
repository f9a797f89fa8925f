"""The failure paths of the user's own arm (docs/failure_paths.md, "Your model
file"): every model Drake cannot load, or the method cannot drive, is refused
before anything runs, with exit 2 and one line naming arm.urdf, the file and
the reason, and the API raises ScenarioError; Drake's warnings keep the
one-line promise; caches that lie are refitted; numbers at the edge of floats
are bounded. The broken models are written here, each a small edit of the
paper's arm."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cli_runner import command

from swerve.cli import main
from swerve.diagrams import PAPER, add_swerve_controller, fit_cache, make_swerve_diagram, simulate
from swerve.diagrams.fitting import fit_regions
from swerve.diagrams.scenario_file import load_scenario
from swerve.systems.checks import ScenarioError

REPO = Path(__file__).resolve().parents[1]
ARM = (REPO / "urdf" / "two_link_arm.urdf").read_text()
PAPER_TOML = (REPO / "scenarios" / "paper.toml").read_text()
J2 = '<joint name="joint2" type="revolute">'
J2_LIMIT = 'lower="-1e10" upper="1e10"/>\n    <dynamics damping="0.2457"/>'
LINK2_MASS = '<mass value="17.333333333333333"/>'
LINK2_INERTIA = '<inertia ixx="0.198" ixy="0" ixz="0" iyy="0.198" iyz="0" izz="0.33"/>'
LINK2_COLLISION = '<geometry><capsule radius="0.21" length="0.30"/></geometry>'
BEFORE_TRANSMISSIONS = '  <transmission name="joint1_transmission"'
EXTRA_LINK = """  <link name="extra">
    <inertial><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.3 0 0"/><geometry><sphere radius="0.2"/></geometry></collision>
  </link>
"""


def edit(old: str, new: str, text: str = ARM) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def added(block: str) -> str:
    """The arm with ``block`` (links, joints) before its transmissions."""
    return edit(BEFORE_TRANSMISSIONS, block + BEFORE_TRANSMISSIONS)


BROKEN = {
    # name: (the model file's text, words the one line holds besides arm.urdf and the file)
    "malformed XML": (ARM[:-200], "XML"),
    "empty file": ("", "XML_ERROR_EMPTY_DOCUMENT"),
    "ball joint": (edit(J2, '<joint name="joint2" type="ball">'), "ball"),
    "missing mesh": (
        edit(LINK2_COLLISION, '<geometry><mesh filename="nowhere.obj"/></geometry>'),
        "nowhere.obj",
    ),
    "nan mass": (edit(LINK2_MASS, '<mass value="nan"/>'), "nan"),
    "nan inertia": (edit(LINK2_INERTIA, LINK2_INERTIA.replace('izz="0.33"', 'izz="nan"')), "nan"),
    "nan limit": (edit(J2_LIMIT, J2_LIMIT.replace('lower="-1e10"', 'lower="nan"')), "nan"),
    "empty robot": ('<robot name="empty"></robot>', "no links"),
    "kinematic loop": (
        added(
            '  <joint name="loop" type="revolute"><parent link="link2"/><child link="link1"/>'
            '<axis xyz="0 0 1"/></joint>\n'
        ),
        "kinematic loop",
    ),
    "loop through the base": (
        added(
            '  <joint name="loop" type="revolute"><parent link="link2"/><child link="base"/>'
            '<axis xyz="0 0 1"/></joint>\n'
        ),
        "kinematic loop",
    ),
    "lower > upper": (
        edit(J2_LIMIT, J2_LIMIT.replace('lower="-1e10" upper="1e10"', 'lower="1" upper="-1"')),
        "joint joint2's position limits are lower = 1 and upper = -1",
    ),
    "zero mass": (
        edit(LINK2_MASS, '<mass value="0"/>').replace(
            LINK2_INERTIA, '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>'
        ),
        "not positive-definite",
    ),
    "floating joint": (edit(J2, '<joint name="joint2" type="floating">'), "floating"),
    "floating joint, no transmission": (
        edit(J2, '<joint name="joint2" type="floating">').split("  <transmission")[0]
        + "</robot>\n",
        "body link2 is free",
    ),
    "a body with two driven child joints": (
        added(
            EXTRA_LINK + '  <joint name="joint3" type="revolute"><parent link="link1"/>'
            '<child link="extra"/><axis xyz="0 0 1"/></joint>\n'
        ),
        "different branches",
    ),
    "package URL out of its package": (None, "outside package://swerve/"),
    "inertia that breaks the triangle inequality": (
        edit(LINK2_INERTIA, LINK2_INERTIA.replace('izz="0.33"', 'izz="5"')),
        "not physically valid",
    ),
    "negative mass": (edit(LINK2_MASS, '<mass value="-1"/>'), "not physically valid"),
    "no collision geometry": (
        re.sub(r"<collision.*?</collision>", "", ARM, flags=re.S),
        "no collision geometry",
    ),
    "a link a kilometre long": (
        ARM.replace('<origin xyz="0.25 0 0"/>', '<origin xyz="1000 0 0"/>'),
        "at most 100 m",
    ),
}
"""Each model the method cannot use, and what its refusal says."""


def scenario_text(urdf: str, extra: str = "") -> str:
    """The paper's scenario on the arm ``urdf``, its grid coarse (fast)."""
    text = edit('urdf = "package://swerve/two_link_arm.urdf"', f'urdf = "{urdf}"', PAPER_TOML)
    return edit("k = 2.0", "k = 2.0\ngrid = 50", text) + extra


def write_case(folder: Path, model: str | None, extra: str = "") -> tuple[Path, str]:
    """(the scenario file, the model's file or URL) of a case in ``folder``."""
    if model is None:
        url = "package://swerve/../../../../etc/hostname"
    else:
        (folder / "arm.urdf").write_text(model)
        url = str((folder / "arm.urdf").resolve())
    (folder / "s.toml").write_text(scenario_text("arm.urdf" if model is not None else url, extra))
    return folder / "s.toml", url


def run(capfd, *args) -> tuple[int, list[str], str]:
    """(exit code, stderr's lines, stdout) of the real command line, in
    this process; every line C++ or Python prints is captured."""
    try:
        code = main(list(args))
    except SystemExit as exit:  # argparse's refusal of an option
        code = exit.code
    out, err = capfd.readouterr()
    return code, err.strip().splitlines(), out


def one_refusal(lines: list[str], *words) -> str:
    assert len(lines) == 1, lines
    (line,) = lines
    assert "error:" in line and "Traceback" not in line and "bazel-out" not in line, line
    for word in words:
        assert word in line, (word, line)
    return line


@pytest.mark.parametrize("name", BROKEN)
def test_a_model_the_method_cannot_use_is_refused_in_one_line(tmp_path, capfd, name):
    model, words = BROKEN[name]
    path, url = write_case(tmp_path, model)
    code, lines, out = run(capfd, "simulate", "--scenario", str(path), "--traces", "t.csv")
    assert code == 2
    one_refusal(lines, "arm.urdf", url if model is not None else "package://", words)
    assert out == "" and not (tmp_path / "t.csv").exists()
    with pytest.raises(ScenarioError) as caught:  # the API: the same refusal
        simulate(load_scenario(path))
    assert caught.value.key == "arm.urdf" and words in str(caught.value)


@pytest.mark.parametrize(
    "args",
    [
        ["fit"],
        ["graph", "--out", "g.dot"],
        ["paper", "--out", "rep", "--no-animation"],
        ["bench", "--problems", "1", "--workers", "1", "--out", "b"],
        ["scenes", "--count", "1", "--out", "sc"],
    ],
    ids=lambda args: args[0],
)
def test_every_command_refuses_a_broken_model_alike(tmp_path, capfd, monkeypatch, args):
    monkeypatch.chdir(tmp_path)
    path, url = write_case(tmp_path, BROKEN["lower > upper"][0])
    code, lines, _ = run(capfd, args[0], "--scenario", str(path), *args[1:])
    assert code == 2
    one_refusal(lines, "arm.urdf", url, "lower = 1 and upper = -1")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.urdf", "s.toml"]


@pytest.mark.parametrize(
    "call",
    [
        lambda s: make_swerve_diagram(s),
        lambda s: fit_regions(s, grid=50),
        lambda s: add_swerve_controller(*_paper_plant(), s),
        lambda s: simulate(s),
    ],
    ids=["make_swerve_diagram", "fit_regions", "add_swerve_controller", "simulate"],
)
def test_the_api_raises_scenario_error_for_a_broken_model(tmp_path, call):
    (tmp_path / "arm.urdf").write_text(BROKEN["kinematic loop"][0])
    scenario = PAPER.replace(**{"arm.urdf": str(tmp_path / "arm.urdf")})
    with pytest.raises(ScenarioError, match="arm.urdf"):
        call(scenario)


SDF = """<?xml version="1.0"?>
<sdf version="1.7"><model name="two">
<link name="base"/>
<joint name="w" type="fixed"><parent>world</parent><child>base</child></joint>
<link name="l1"><inertial><mass>MASS</mass>
<inertia><ixx>1</ixx><iyy>1</iyy><izz>1</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
</inertial><collision name="c1"><geometry><sphere><radius>0.1</radius></sphere></geometry>
</collision></link>
<joint name="joint1" type="revolute"><parent>base</parent><child>l1</child>
<axis><xyz>0 0 1</xyz><limit><lower>LOWER</lower><upper>1</upper></limit></axis></joint>
</model>OTHER</sdf>"""


@pytest.mark.parametrize(
    "mass, lower, other, words",
    [
        ("nan", "-1", "", "invalid inertia"),
        ("1", "2", "", "lower limit must be lower"),
        ("1", "-1", '<model name="m2"><link name="x"/></model>', "holds 2 models"),
    ],
    ids=["nan mass", "lower > upper", "two models"],
)
def test_an_sdformat_model_the_method_cannot_use_is_refused(
    tmp_path, capfd, mass, lower, other, words
):
    text = SDF.replace("MASS", mass).replace("LOWER", lower).replace("OTHER", other)
    if other:
        text = text.replace('<sdf version="1.7">', '<sdf version="1.7"><world name="w">')
        text = text.replace("</sdf>", "</world></sdf>")
    (tmp_path / "arm.sdf").write_text(text)
    (tmp_path / "s.toml").write_text(scenario_text("arm.sdf"))
    code, lines, _ = run(capfd, "simulate", "--scenario", str(tmp_path / "s.toml"))
    assert code == 2
    one_refusal(lines, "arm.urdf", str(tmp_path / "arm.sdf"), words)


def test_a_folder_is_no_model(tmp_path, capfd):
    (tmp_path / "arm.urdf").mkdir()
    (tmp_path / "s.toml").write_text(scenario_text("arm.urdf"))
    code, lines, _ = run(capfd, "simulate", "--scenario", str(tmp_path / "s.toml"))
    assert code == 2
    one_refusal(lines, "arm.urdf", "is a folder")


def test_load_scenario_raises_scenario_error_for_a_broken_model_it_fits(tmp_path):
    (tmp_path / "arm.urdf").write_text(BROKEN["malformed XML"][0])
    text = scenario_text("arm.urdf")
    region = text[text.index("[region]") : text.index("[control]")]
    (tmp_path / "s.toml").write_text(text.replace(region, "[region]\nfit = true\ngrid = 50\n"))
    with pytest.raises(ScenarioError, match="arm.urdf") as caught:
        load_scenario(tmp_path / "s.toml")
    assert caught.value.key == "arm.urdf"


def _paper_plant():
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from swerve.diagrams.scene import populate_scene

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    populate_scene(plant, scene_graph, PAPER)
    return builder, plant, scene_graph


def test_an_arm_with_a_fixed_body_overlapping_another_link_runs(tmp_path, capfd):
    # The fixed body's sphere overlaps link 2's capsule at every pose: the
    # arm's collisions with itself are filtered, so the run does not stall.
    model = added(
        EXTRA_LINK + '  <joint name="fix" type="fixed"><parent link="link1"/>'
        '<child link="extra"/></joint>\n'
    )
    path, _ = write_case(tmp_path, model)
    start = time.perf_counter()
    code, lines, out = run(capfd, "simulate", "--scenario", str(path), "--duration", "1", "--json")
    assert code == 0 and lines == []
    summary = json.loads(out)
    assert summary["failure"] is None and summary["steps"] < 2000
    assert time.perf_counter() - start < 60


# Drake's warnings


def test_warnings_about_tags_drake_skips_are_silent(tmp_path, capfd):
    model = edit(
        '<dynamics damping="0.2457"/>',
        '<dynamics damping="0.2457"/>\n    <safety_controller k_velocity="10" '
        'soft_lower_limit="-1" soft_upper_limit="1"/>',
    ).replace("</robot>", '<gazebo reference="link1"><material>x</material></gazebo>\n</robot>')
    path, _ = write_case(tmp_path, model)
    code, lines, _ = run(capfd, "simulate", "--scenario", str(path), "--duration", "0.2", "--json")
    assert code == 0 and lines == []


def test_a_warning_that_concerns_the_user_is_said_once_in_swerves_words(tmp_path, capfd):
    model = edit('<dynamics damping="0.2457"/>', '<dynamics damping="0.2457" friction="0.5"/>')
    path, url = write_case(tmp_path, model)
    code, lines, _ = run(capfd, "simulate", "--scenario", str(path), "--duration", "0.2", "--json")
    assert code == 0
    (line,) = lines  # the model is loaded several times, and said once
    assert line.startswith("swerve simulate: warning: arm.urdf = ") and url in line
    assert "friction" in line and "WARNING:drake" not in line


# Caches that lie are refitted.


@pytest.fixture
def private_cache(tmp_path, monkeypatch):
    # Without SWERVE_CACHE_DIR (the suite's own cache), the cache is under XDG_CACHE_HOME.
    monkeypatch.delenv("SWERVE_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    from swerve.diagrams import torus_grid

    torus_grid._GRIDS.clear()
    yield tmp_path / "cache" / "swerve"
    torus_grid._GRIDS.clear()


def test_the_cache_folder_is_swerve_cache_dir_else_under_xdg_cache_home_else_home(
    tmp_path, monkeypatch
):

    monkeypatch.setenv("SWERVE_CACHE_DIR", str(tmp_path / "own"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert fit_cache.grids_folder() == tmp_path / "own" / "grids"
    assert fit_cache.fit_path("k") == tmp_path / "own" / "fits" / "k.json"
    for unset in ("", None):  # set but empty, or not set: as before the variable
        if unset is None:
            monkeypatch.delenv("SWERVE_CACHE_DIR")
        else:
            monkeypatch.setenv("SWERVE_CACHE_DIR", unset)
        assert fit_cache.grids_folder() == tmp_path / "xdg" / "swerve" / "grids"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert fit_cache.grids_folder() == tmp_path / "home" / ".cache" / "swerve" / "grids"


@pytest.mark.parametrize(
    "content",
    [b"", b"garbage", "shape (3, 3)", "nan", "object", "huge"],
)
def test_a_2_joint_grid_cache_that_lies_is_measured_anew(private_cache, content):
    from swerve.diagrams import torus_grid

    scenario = PAPER.replace(**{"region.grid": 50})
    _, (good,) = torus_grid.obstacle_clearances(scenario, 50)
    (path,) = (private_cache / "grids").glob("*.npy")
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        bad = {
            "shape (3, 3)": np.zeros((3, 3)),
            "nan": np.full((50, 50), np.nan),
            "object": np.array([None] * 2500, dtype=object).reshape(50, 50),
            "huge": np.full((50, 50), 1e300),
        }[content]
        np.save(path, bad, allow_pickle=True)
    torus_grid._GRIDS.clear()
    _, (again,) = torus_grid.obstacle_clearances(scenario, 50)
    np.testing.assert_allclose(again, good)
    np.testing.assert_allclose(np.load(path), good)  # and rewritten


def _three_link_toml(tmp_path: Path, extra: str = "") -> Path:
    path = tmp_path / "three.toml"
    tmp_path.mkdir(parents=True, exist_ok=True)
    path.write_text(THREE_LINK + extra)
    return path


THREE_LINK = """duration = 0.5
[arm]
urdf = "package://swerve/three_link_arm.urdf"
[obstacle]
center = [0.495, 0.339]
radius = 0.03
[region]
theta0 = [0.620297, -0.0354, 0.00442385]
L = [[0.0512249, -0.342273, 0.432038], [0.441605, -0.47435, -0.477745],
     [-2.80328, -1.63922, -0.691268]]
k = 1.9
[control]
variant = "governed"
vmax = 2.0
[reference]
times = [0.0, 1.0, 5.0]
waypoints = [[-0.4, 0.1, 0.1], [-0.4, 0.1, 0.1], [1.6, 0.1, 0.1]]
"""
"""scenarios/three_link.toml with the region its fit gives written out (no fit)."""


@pytest.mark.parametrize(
    "lie",
    ["{}", "[]", "[{}]", "k edited to 9.0", "wrong shapes", "another margin", "bad coverage"],
)
def test_an_n_joint_fit_cache_that_lies_is_refitted(private_cache, monkeypatch, lie):
    from swerve.diagrams import joint_fit

    scenario = load_scenario(_three_link_toml(private_cache.parent)).replace(
        **{"region.fit_samples": 1024}
    )
    settings = (scenario.fit.margin, scenario.fit.fit_samples, scenario.fit.fit_seed, None)
    key = fit_cache.fit_file_key(scenario, *settings)
    region = joint_fit.EllipsoidRegion(
        theta0=scenario.regions[0].theta0, L=scenario.regions[0].L, k=1.5
    )
    truth = [
        joint_fit.JointRegionFit(
            region=region,
            k_bound="k <= 2",
            fit=joint_fit.sampled_fit.SampledFit(
                theta0=np.asarray(region.theta0),
                L=np.asarray(region.L),
                joints=np.ones(3, bool),
                grow=0.01,
                samples=1024,
                colliding=300,
                coverage=1.0,
                coverage_bound=0.99,
                check_samples=4096,
                check_colliding=1200,
                box_share=0.01,
                wall_s=1.0,
            ),  # fmt: skip
            obstacles=(0,),
            margin=0.0,
        )
    ]
    joint_fit._write_fits(key, truth)
    fitted = []
    monkeypatch.setattr(joint_fit, "_fit_joint_regions", lambda *args: fitted.append(1) or truth)
    assert joint_fit.fit_joint_regions(scenario) and fitted == []  # the cache holds
    path = fit_cache.fit_path(key)
    data = json.loads(path.read_text())
    if lie.startswith(("{", "[")):
        path.write_text(lie)
    else:
        if lie == "k edited to 9.0":
            data[0]["k"] = 9.0
        elif lie == "wrong shapes":
            data[0]["L"] = [[1.0, 0.0], [0.0, 1.0]]
            data[0]["theta0"] = [0.0, 0.0]
        elif lie == "another margin":
            data[0]["margin"] = 0.05
        else:
            data[0]["fit"]["coverage_bound"] = 7.0
        path.write_text(json.dumps(data))
    fits = joint_fit.fit_joint_regions(scenario)
    assert fitted == [1] and fits[0].region.k == 1.5
    assert json.loads(path.read_text())[0]["k"] == 1.5  # and rewritten


# Numbers at the edge of floats


AT = "center = [0.6, 0.0, 0.1]"
BOX = "shape = 'box'"
EDGE = [
    # (what, the [obstacle] table's lines, the key named)
    ("tiny axis", (AT, "radius = 0.05", "axis = [1e-300, 0, 0]"), "obstacle.axis"),
    ("huge axis", (AT, "radius = 0.05", "axis = [1e300, 1e300, 0]"), "obstacle.axis[0]"),
    ("long cylinder", (AT, "radius = 0.05", "length = 1e9"), "obstacle.length"),
    ("far 3-D centre", ("center = [0.6, 0.0, 1e300]", "radius = 0.05"), "obstacle.center[2]"),
    ("huge box side", (BOX, AT, "size = [0.1, 0.1, 1e300]"), "obstacle.size[2]"),
    ("huge rpy", (BOX, AT, "size = [0.1, 0.1, 0.1]", "rpy = [0, 0, 1e300]"), "obstacle.rpy[2]"),
    ("cone with a radius", ("shape = 'cone'", AT, "radius = 0.05"), "obstacle.shape"),
]


@pytest.mark.parametrize("what, table, key", EDGE, ids=[e[0] for e in EDGE])
def test_obstacle_numbers_at_the_edge_of_floats_are_bounded(tmp_path, capfd, what, table, key):
    start = PAPER_TOML.index("[obstacle]")
    table = "\n".join(("[obstacle]", *table))
    text = PAPER_TOML[:start] + table + "\n" + PAPER_TOML[PAPER_TOML.index("[region]") :]
    (tmp_path / "s.toml").write_text(text)
    code, lines, _ = run(capfd, "simulate", "--scenario", str(tmp_path / "s.toml"))
    assert code == 2
    one_refusal(lines, f"{key} = ")


@pytest.mark.parametrize(
    "region, key",
    [
        ("L = [[1e300, 0, 0], [0, 1, 0], [0, 0, 1]]", "region.L"),
        ("semi_axes = [1e-300, 0.3, 0.3]", "region.semi_axes"),
        ("semi_axes = [0.3, 0.3]\naxes = [[1e300, 0, 0], [0, 1, 0]]", "region.axes"),
        ("theta0 = [1e300, 0, 0]\nL = [[1, 0, 0]]", "region.theta0"),
    ],
)
def test_region_numbers_at_the_edge_of_floats_are_bounded(tmp_path, capfd, region, key):
    own = THREE_LINK.split("[region]")[1].split("[control]")[0]
    table = region if "theta0" in region else "theta0 = [0.62, -0.03, 0.0]\n" + region
    text = THREE_LINK.replace(own, "\n" + table + "\nk = 1.9\n")
    (tmp_path / "s.toml").write_text(text)
    code, lines, _ = run(capfd, "simulate", "--scenario", str(tmp_path / "s.toml"))
    assert code == 2
    one_refusal(lines, f"{key} = ")
    assert not any("RuntimeWarning" in line for line in lines)


def test_a_vmax_below_where_governed_holds_is_refused(capfd):
    code, lines, _ = run(capfd, "simulate", "--variant", "governed", "--vmax", "1e-6")
    assert code == 2  # argparse's usage, then the one line of the refusal
    one_refusal(lines[-1:], "argument --vmax: 1e-6: must be a number >= 0.001")


def test_governed_keeps_its_bound_at_the_lowest_vmax_accepted(tmp_path):
    scenario = load_scenario(_three_link_toml(tmp_path)).replace(
        **{"control.vmax": 1e-3, "duration": 6.0}
    )
    summary = simulate(scenario).summary
    assert max(summary.max_joint_rate) <= 1e-3 and summary.rate_violation == 0.0


# Smaller gaps


def test_traces_of_an_n_joint_arm_hold_every_joint(tmp_path, capfd):
    path = _three_link_toml(tmp_path)
    code, lines, _ = run(
        capfd, "simulate", "--scenario", str(path), "--traces", str(tmp_path / "t.csv"), "--json"
    )
    assert code == 0, lines
    header = (tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    for name in ("theta3 [rad]", "theta3_dot [rad/s]", "torque3 [N m]", "theta_r3 [rad]"):
        assert name in header


def test_a_start_past_a_joint_limit_is_refused(tmp_path, capfd):
    model = edit(J2_LIMIT, J2_LIMIT.replace('lower="-1e10" upper="1e10"', 'lower="-1" upper="1"'))
    path, _ = write_case(tmp_path, model)
    path.write_text(path.read_text().replace("theta = [0.0, 0.1]", "theta = [0.0, 1.5]"))
    code, lines, _ = run(capfd, "simulate", "--scenario", str(path))
    assert code == 2
    one_refusal(lines, "initial.theta", "joint2", "upper position limit 1.0000")


def test_fit_grid_is_refused_for_an_arm_of_n_joints(tmp_path, capfd):
    code, lines, out = run(
        capfd, "fit", "--scenario", str(REPO / "scenarios" / "three_link.toml"), "--grid", "100"
    )
    assert code == 2 and out == ""
    one_refusal(lines, "--grid 100", "two joints", "fit_samples")


def test_load_scenario_names_a_path_of_the_wrong_type():
    for bad in (123, 1.5, ["a.toml"]):
        with pytest.raises(ScenarioError) as caught:
            load_scenario(bad)
        assert caught.value.key == "path"


def test_add_swerve_controller_names_a_plant_of_another_joint_count():
    from swerve.systems.ellipsoid import EllipsoidRegion

    builder, plant, scene_graph = _paper_plant()
    three = PAPER.replace(
        **{
            "arm.urdf": "package://swerve/three_link_arm.urdf",
            "reference.waypoints": ((0.0,) * 3, (0.0, 0.1, 0.0), (0.1, 0.1, 0.0)),
            "initial.theta": None,
            "initial.theta_dot": None,
            "control.variant": "governed",
        },
        regions=[EllipsoidRegion(theta0=(9.0,) * 3, L=np.eye(3), k=2.0)],
    )
    with pytest.raises(ScenarioError) as caught:
        add_swerve_controller(builder, plant, scene_graph, three)
    assert caught.value.key == "plant" and "3 joints" in str(caught.value)


def test_an_unwritable_cache_folder_gives_matplotlib_a_private_one(tmp_path):
    (tmp_path / "afile").write_text("")
    env = {k: v for k, v in os.environ.items() if k != "MPLCONFIGDIR"}
    env |= {"XDG_CACHE_HOME": str(tmp_path / "afile" / "cache"), "TMPDIR": str(tmp_path)}
    code = (
        "from swerve.cli import _matplotlib_folder; _matplotlib_folder();"
        "import os, matplotlib.pyplot, matplotlib.font_manager;"
        "print(os.environ['MPLCONFIGDIR'])"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )
    assert done.returncode == 0 and done.stderr == ""
    assert not Path(done.stdout.strip()).exists()  # removed at exit


def test_ctrl_c_during_the_bench_leaves_no_dask_scratch_space(tmp_path):
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    env = dict(os.environ, TMPDIR=str(scratch))
    process = subprocess.Popen(
        command() + ["bench", "--problems", "4", "--workers", "1", "--out", "b"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.time() + 120
    while time.time() < deadline and not list(scratch.rglob("worker-*.dirlock")):
        time.sleep(0.1)
    assert list(scratch.rglob("worker-*.dirlock")), "no worker started"
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert list(scratch.rglob("*dirlock")) == [] and list(scratch.rglob("dask-scratch-space")) == []
    assert not (tmp_path / "b").exists()


def test_a_cached_grid_does_not_let_a_broken_model_through(private_cache, capfd):
    from swerve.diagrams import torus_grid

    folder = private_cache.parent
    folder.mkdir(parents=True, exist_ok=True)
    path, url = write_case(folder, BROKEN["zero mass"][0])
    scenario = load_scenario(path)
    key = torus_grid._geometry_key(scenario, scenario.obstacles[0], 50)
    (private_cache / "grids").mkdir(parents=True)
    np.save(private_cache / "grids" / f"{key}.npy", np.ones((50, 50)))  # a grid that holds
    code, lines, out = run(capfd, "fit", "--scenario", str(path))
    assert code == 2 and out == ""
    one_refusal(lines, "arm.urdf", url, "not positive-definite")
