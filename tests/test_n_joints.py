"""Arms of n joints in 3-D (docs/n_joints.md): the blocks in n joints, the
arm's joints and welds, obstacles in 3-D, the sampled fit's coverage bound,
the joint-limit check, and a closed-loop run per shipped arm."""

import importlib.util
import math

import numpy as np
import pytest

from swerve.diagrams import joint_fit, planning
from swerve.diagrams.run import simulate
from swerve.diagrams.scenario import Arm, Obstacle, Reference
from swerve.diagrams.scenario_file import load_scenario
from swerve.diagrams.swerve_diagram import clearance_along, make_swerve_diagram
from swerve.systems import sampled_fit
from swerve.systems.checks import ScenarioError
from swerve.systems.composition import Transform
from swerve.systems.control import linearized_acceleration, pd_law
from swerve.systems.ellipsoid import axes_region
from swerve.systems.fit import COVERAGE_MIN
from swerve.systems.scaling import governed_terms, governed_terms_flat

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
SPATIAL = "package://swerve/spatial_arm.urdf"


@pytest.fixture(scope="module")
def three_link():
    return load_scenario(ROOT / "scenarios" / "three_link.toml")


@pytest.fixture(scope="module")
def spatial():
    return load_scenario(ROOT / "scenarios" / "spatial_arm.toml")


# --- the blocks' math in n joints -----------------------------------------


def test_linearized_acceleration_in_n_joints_solves_its_equations():
    rng = np.random.default_rng(0)
    n = 4
    J = np.eye(n) + 0.3 * rng.normal(size=(n, n))
    B = np.eye(n) + 0.2 * rng.normal(size=(n, n))
    a, h, v = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
    u = linearized_acceleration(v, [*a, *B.ravel()], [*J.ravel(), *h])
    # B (J u + h) + a = v: (5) and (25).
    np.testing.assert_allclose(B @ (J @ u + h) + a, v, atol=1e-12)


def test_governed_terms_in_n_joints_are_the_two_joint_form_for_two():
    rng = np.random.default_rng(1)
    J = np.eye(2) + 0.2 * rng.normal(size=(2, 2))
    x_dot, h = rng.normal(size=2), rng.normal(size=2)
    s, a, B = governed_terms(x_dot, J, h, 3.0)
    flat = governed_terms_flat(*x_dot, *J.ravel(), *h, 3.0)
    np.testing.assert_allclose([s, s, *a, *B.ravel()], flat, rtol=1e-12)


def test_pd_law_in_n_joints_compares_joint_angles_as_they_are():
    v = pd_law([4.0, 0.0, 0.0, 0.0, 0.0, 1.0], [0.0] * 6, [2.0, 1.0, 3.0], (1.0,) * 3, (1.0,) * 3)
    assert v == [4.0, 0.0, 3.0]  # 4 rad is not wrapped to 4 - 2 pi


def test_joint_transform_inverts_itself_with_its_rate():
    region = axes_region((0.2, -0.1, 0.4), (0.5, 0.3), [[1, 0, 0], [0, 0.6, 0.8]], k=1.8)
    psi = Transform(region)
    rng = np.random.default_rng(2)
    for _ in range(10):
        theta = np.asarray(region.theta0) + rng.normal(size=3)
        if region.rho(theta) <= 1.05:
            continue
        theta_dot = rng.normal(size=3)
        t = psi.terms(*theta, *theta_dot)
        back = psi.inverse_terms(*t[:6])
        np.testing.assert_allclose(back, [*theta, *theta_dot], atol=1e-9)


# --- the arm: its joints, welds and actuators ---------------------------------


def test_an_arm_drives_the_joints_named_and_welds_the_others(spatial):
    """The spatial arm with joint2 welded at 0.3 rad drives joints 1 and 3:
    its tip is the full arm's at (q1, 0.3, q3)."""
    from swerve.diagrams.scene import make_controller_plant
    from swerve.urdf import TIP_FRAME

    reduced = spatial.replace(
        arm=Arm(urdf=SPATIAL, joints=("joint1", "joint3"), welded={"joint2": 0.3}),
        regions=[axes_region((9.0, 9.0), (0.1, 0.1))],
        reference=Reference(times=(0.0,), waypoints=((0.0, 0.0),)),
        **{"control.output_map": "identity"},
    )
    swerve = make_swerve_diagram(reduced, variant="governed", log_period=None)
    full = make_swerve_diagram(spatial, variant="governed", log_period=None)
    assert swerve.plant.num_positions() == 2 and swerve.plant.num_actuated_dofs() == 2
    assert make_controller_plant(reduced).num_positions() == 2

    def tip(sw, q):
        context = sw.plant.CreateDefaultContext()
        sw.plant.SetPositions(context, q)
        return sw.plant.GetFrameByName(TIP_FRAME).CalcPoseInWorld(context).translation()

    np.testing.assert_allclose(tip(swerve, [0.4, -0.7]), tip(full, [0.4, 0.3, -0.7]), atol=1e-12)


def test_a_model_without_transmissions_is_driven_through_added_actuators(tmp_path, spatial):
    text = (ROOT / "urdf" / "spatial_arm.urdf").read_text()
    head, _, rest = text.partition("<transmission")
    tail = rest.rsplit("</transmission>", 1)[1]
    (tmp_path / "bare.urdf").write_text(head + tail)
    bare = spatial.replace(**{"arm.urdf": str(tmp_path / "bare.urdf")})
    swerve = make_swerve_diagram(bare, variant="governed", log_period=None)
    assert swerve.plant.num_actuated_dofs() == 3


def test_an_unknown_joint_or_weld_is_refused_naming_it(spatial):
    for arm, words in (
        (Arm(urdf=SPATIAL, joints=("joint1", "elbow", "joint3")), "arm.joints = 'elbow'"),
        (Arm(urdf=SPATIAL, welded={"joint2": 0.1}), "arm.welded.joint2"),
    ):
        with pytest.raises(ScenarioError, match=words.replace(".", r"\.")):
            make_swerve_diagram(spatial.replace(arm=arm), log_period=None)


def test_full_is_refused_for_three_joints_with_the_reason(three_link):
    why = "in two joints with the polar output map.*a region of rank 3 in 3 joints"
    with pytest.raises(ScenarioError, match=why):
        simulate(three_link, variant="full")


# --- obstacles in 3-D -----------------------------------------------------------


@pytest.mark.parametrize(
    "obstacle, expected",
    [
        (Obstacle(shape="sphere", center=(0.8, 0.0, 0.3), radius=0.05), 0.05),
        (
            Obstacle(shape="box", center=(0.8, 0.0, 0.3), size=(0.1, 0.1, 0.1),
                     rpy=(0.0, 0.0, math.pi / 4)),
            0.15 - 0.05 * math.sqrt(2) - 0.05,
        ),
        (
            Obstacle(shape="cylinder", center=(0.8, 0.0, 0.3), radius=0.05, length=0.1,
                     axis=(1.0, 0.0, 0.0)),
            0.05,
        ),
    ],
    ids=["sphere", "turned box", "cylinder along x"],
)  # fmt: skip
def test_a_3d_obstacle_is_measured_at_its_true_distance(spatial, obstacle, expected):
    """The spatial arm at zero reaches along x to its tip at (0.65, 0, 0.3),
    capped by a 0.05 m hemisphere: each obstacle's near side is 0.75 m out."""
    scene = spatial.replace(obstacles=[obstacle])
    swerve = make_swerve_diagram(scene, variant="governed", log_period=None)
    assert clearance_along(swerve, [np.zeros(3)])[0] == pytest.approx(expected, abs=1e-6)


# --- the sampled fit and the checks ---------------------------------------------


def test_the_fits_coverage_bound_holds_on_a_dense_independent_sample(three_link):
    (fit,) = joint_fit.fit_joint_regions(three_link)
    assert fit.fit.coverage_bound >= COVERAGE_MIN
    model = planning.planning(three_link)
    poses = np.random.default_rng(12345).uniform(model.lower, model.upper, (1 << 17, 3))
    hits = poses[planning.collisions(three_link)(poses)[0]]
    covered = sampled_fit.points_in_s1(fit.region.matrix, np.asarray(fit.region.theta0), hits)
    assert len(hits) > 300
    assert covered.mean() >= fit.fit.coverage_bound


def test_a_deformed_reference_past_a_joint_limit_is_refused(spatial):
    """A region about the shoulder's 1.3 rad, 0.4 rad wide along it, pushes a
    reference through it out past the 1.6 rad limit."""
    region = axes_region((0.0, 1.3, 0.0), (0.4, 0.4, 0.4), k=1.6)
    scenario = spatial.replace(
        regions=[region],
        reference=Reference(times=(0.0, 2.0), waypoints=((-1.5, 1.35, 0.0), (1.5, 1.35, 0.0))),
    )
    with pytest.raises(ScenarioError) as refused:
        planning.check_joint_limits(scenario)
    message = str(refused.value)
    assert "joint 2" in message and "upper limit 1.6000 rad by" in message and "t = " in message


def test_a_slab_region_that_the_reference_crosses_is_refused(three_link):
    slab = axes_region((0.6, 0.0, 0.0), (0.2,), k=1.5)
    with pytest.raises(ScenarioError, match="slab across joint space"):
        joint_fit.check_joint_regions(three_link.replace(regions=[slab]))


# --- a closed-loop run per shipped arm -------------------------------------------


@pytest.mark.parametrize("name", ["three_link", "spatial"])
def test_governed_avoids_the_obstacle_under_vmax_on_a_shipped_arm(request, name):
    scenario = request.getfixturevalue(name)
    result = simulate(scenario, variant="governed")
    s = result.summary
    estimate, bound, colliding, drawn = result.checks.coverage  # the box's coverage check
    assert bound >= COVERAGE_MIN and 0 < colliding <= drawn and estimate >= bound
    assert result.checks.plane_clearance_m is None
    assert s.reference_min_clearance_m < -0.05  # followed exactly, the reference collides
    assert not s.collided and s.min_clearance_m > 0.01
    assert max(s.max_joint_rate) < scenario.control.vmax
    assert s.final_error_rad < 0.05 and s.joint_limit_violation == 0.0


@pytest.mark.skipif(
    importlib.util.find_spec("cmeel") is None, reason="the robots extra is not installed"
)
def test_the_box_fit_of_the_panda_scenario_is_refused_saying_how_much_of_the_box_it_fills():
    """The finding behind scenarios/panda.toml's plane region (docs/n_joints.md):
    a sphere in the middle of the Panda's reach collides in so much of the
    7-joint box that its ellipsoid fills it, leaving no k > 1.2."""
    scenario = load_scenario(ROOT / "scenarios" / "panda.toml")
    with pytest.raises(ScenarioError) as refused:
        joint_fit.fit_joint_regions(scenario)
    message = str(refused.value)
    assert message.startswith("region.fit = 'box'") and "of the joints' box" in message


def test_diffik_runs_an_arm_of_three_joints_its_command_within_vmax(three_link):
    """Drake's differential IK on the 3-link arm: its joint-velocity
    constraint holds the command within V_max (the arm, tracking it by
    computed torque, may overshoot it, as on the paper's arm)."""
    result = simulate(three_link, variant="diffik")
    command = result.traces["diffik_reference"][:, 3:]
    assert command.shape[1] == 3
    assert np.abs(command).max() <= three_link.control.vmax * (1 + 1e-6)
    assert result.summary.final_error_rad is not None


# --- random problems for any arm --------------------------------------------------


def test_a_random_problem_of_the_3_link_arm_is_deterministic_and_reruns():
    from swerve.analysis.arm_problems import arm_scenario
    from swerve.analysis.bench import draw_problem
    from swerve.diagrams.fitting import check_regions
    from swerve.diagrams.scenario_file import scenario_from_dict

    base = arm_scenario("three_link")
    first = draw_problem(0, 7, base=base)
    assert first is not None and first == draw_problem(0, 7, base=base)
    problem = scenario_from_dict(first)
    assert problem.num_joints == 3 and problem.obstacles[0].shape == "sphere"
    check_regions(problem)  # the problem file passes every check a run makes


@pytest.mark.parametrize(
    "args, words",
    [
        (["bench", "--arm", "three_link", "--methods", "full"], "--methods full: full"),
        (["scenes", "--arm", "spatial_arm", "--output-maps", "polar"], "--output-maps polar"),
    ],
)
def test_a_method_the_arm_cannot_run_is_refused_before_anything_runs(tmp_path, args, words):
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-m", "swerve.entry", *args, "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert done.returncode == 2 and words in done.stderr, done.stderr
    assert not (tmp_path / "out").exists()
