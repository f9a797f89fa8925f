"""A scenario: the arm, the obstacles, the regions, the controller, the reference.

A Scenario is shaped like its file (``scenarios/paper.toml``; the loader is
swerve.diagrams.scenario_file): one frozen dataclass per TOML table, whose
fields are the table's keys and whose docstring documents them. The key map
of the file, the ``replace`` keys and the docs' list of keys are all derived
from these dataclasses (``file_keys``), so there is one spelling of each.

The default Scenario() is the paper's experiment (Section 4; docs/reading.md,
section 7). Every check names the value it rejects by its scenario-file key
(e.g. ``control.vmax``), so a message reads the same whether the scenario came
from a file, the command line or Python.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import re
import types
import typing

import numpy as np

from swerve.diagrams.variants import ANY_PSI_VARIANTS, spec_of
from swerve.systems.checks import (
    MIN_AXIS_LENGTH,
    ScenarioError,
    format_value,
    number,
    number_or_vector,
    pair,
)
from swerve.systems.composition import OUTPUT_MAPS, Transform
from swerve.systems.control import PAPER_KD, PAPER_KP, check_gains
from swerve.systems.ellipsoid import EllipsoidRegion, JointTransform, as_ellipsoid
from swerve.systems.reference import PAPER_TIMES, PAPER_WAYPOINTS, PiecewiseLinearPath
from swerve.systems.region import JointSpaceRegion, in_s1
from swerve.systems.scaling import GOVERNOR_Q
from swerve.urdf import ARM_URL

OBSTACLE_SHAPES = ("cylinder", "box", "sphere")
"""The obstacle shapes: a cylinder (radius, length, axis), a box (size, yaw or
rpy) or a sphere (radius)."""

REGION_GRID = 400
"""The default N of the N x N grid over the joint-space torus on which the
regions are fitted and checked ([region] grid)."""

MAX_SAMPLES = 1e6
"""The most samples a sampled part of the diagram (digital controller, sensor
noise, periodic logging) may take in one run: each one forces an integrator
step, and every step is kept in memory."""

MAX_OBSTACLES = 8
"""The most obstacles a scenario may hold: each costs a joint-space grid of
geometry queries, and every region a squeeze on every psi evaluation."""


def _tuples(value):
    """Lists (and arrays) as tuples, all the way down: a frozen scenario's values."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list | tuple):
        return tuple(_tuples(v) for v in value)
    return value


def _freeze(obj) -> None:
    """Turns every list field of a frozen dataclass into a tuple."""
    for field in dataclasses.fields(obj):
        object.__setattr__(obj, field.name, _tuples(getattr(obj, field.name)))


def _one_of(key: str, value, choices) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ScenarioError(key, value, f"must be one of {', '.join(choices)}")
    return value


def _vector(key: str, value, unit: str, n: int | None = None) -> tuple[float, ...]:
    """One finite number per joint (n of them when n is given)."""
    if not isinstance(value, tuple) or not value:
        raise ScenarioError(key, value, f"must be a list of numbers, one per joint ({unit})")
    if n is not None and len(value) != n:
        raise ScenarioError(key, value, f"must be {n} numbers, one per joint ({unit})")
    return tuple(number(f"{key}[{i}]", v, unit=unit) for i, v in enumerate(value))


@dataclasses.dataclass(frozen=True)
class Arm:
    """The arm: its model and its collision geometry ([arm]).

    Attributes:
        urdf: the arm's model, URDF or SDFormat: a package:// URL
            (package://swerve/two_link_arm.urdf, the paper's;
            two_link_arm_b.urdf, links of 0.35 m and 0.25 m;
            three_link_arm.urdf; spatial_arm.urdf; with the robots extra,
            package://example-robot-data/robots/...) or a file path
            (relative to the scenario file). A serial chain of revolute
            joints, one driven joint per joint of the reference.
        link_radius: absent, the model's own collision geometry; or the
            radius, m, to which every collision capsule is resized (the
            paper pads its obstacle by its 0.21 m).
        joints: the joints the controller drives, by name, in the
            reference's order; absent: every non-fixed joint of the model, in
            its order. The model's other joints are welded at welded's
            positions (0 when not given).
        welded: the positions of the joints that are not driven, as a table
            {name = position} (rad, or m for a prismatic joint).
        base: the body welded to the world at the origin, when the model
            does not weld itself (absent: its root body).
    """

    urdf: str = ARM_URL
    link_radius: float | None = None
    joints: tuple[str, ...] | None = None
    welded: dict | None = None
    base: str | None = None

    def __post_init__(self):
        if not isinstance(self.urdf, str) or not self.urdf:
            raise ScenarioError("arm.urdf", self.urdf, "must be a file path or package:// URL")
        if self.link_radius is not None:
            number("arm.link_radius", self.link_radius, low=0, unit="m")
        if self.joints is not None:
            object.__setattr__(self, "joints", _tuples(self.joints))
            names = self.joints
            if (
                not isinstance(names, tuple)
                or not names
                or not all(isinstance(j, str) and j for j in names)
            ):
                raise ScenarioError("arm.joints", names, "must be a list of joint names")
            if len(set(names)) != len(names):
                raise ScenarioError("arm.joints", list(names), "names a joint twice")
        if self.welded is not None:
            if not isinstance(self.welded, dict | types.MappingProxyType):
                raise ScenarioError("arm.welded", self.welded, "must be a table {joint = position}")
            welded = {}
            for name, value in self.welded.items():
                welded[str(name)] = number(f"arm.welded.{name}", value)
            object.__setattr__(self, "welded", types.MappingProxyType(welded))
        if self.base is not None and (not isinstance(self.base, str) or not self.base):
            raise ScenarioError("arm.base", self.base, "must be a body's name")

    def __hash__(self):
        welded = None if self.welded is None else tuple(sorted(self.welded.items()))
        return hash((self.urdf, self.link_radius, self.joints, welded, self.base))

    def key(self) -> tuple:
        """A hashable description of the model as loaded (for caches)."""
        welded = None if self.welded is None else tuple(sorted(self.welded.items()))
        return (self.urdf, self.link_radius, self.joints, welded, self.base)


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """One obstacle ([obstacle] or each [[obstacles]] table). Units: m, rad.

    Attributes:
        shape: "cylinder", "box" or "sphere"; the fit, the clearance, the
            figures and the replay use it.
        center: its centre in the base frame, [x, y] (on the plane z = 0, a
            planar arm's) or [x, y, z], m.
        radius: a cylinder's or a sphere's radius, m.
        length: a cylinder's length along its axis, m (1 m when absent).
        axis: a cylinder's axis, [x, y, z] (vertical, [0, 0, 1], when absent).
        size: a box's sides before its turn, [sx, sy] (1 m tall) or
            [sx, sy, sz], m (a box only, and required for one).
        yaw: a box's turn about the vertical axis, rad (a box only).
        rpy: a box's full orientation as roll, pitch, yaw about the base's
            fixed x, y, z axes, rad (a box only; instead of yaw).
    """

    shape: str = "cylinder"
    center: tuple[float, ...] = (0.0, 0.70)
    radius: float = 0.09
    length: float | None = None
    axis: tuple[float, float, float] | None = None
    size: tuple[float, ...] | None = None
    yaw: float = 0.0
    rpy: tuple[float, float, float] | None = None

    def __post_init__(self):
        _freeze(self)

    def check(self, key: str = "obstacle") -> Obstacle:
        """Raises ScenarioError naming ``key``.field for a bad value (the
        shape first: the keys that apply depend on it)."""
        _one_of(f"{key}.shape", self.shape, OBSTACLE_SHAPES)
        number(f"{key}.radius", self.radius, low=0, unit="m")
        _point(f"{key}.center", self.center, "m")
        if self.shape == "box":
            if self.size is None:
                raise ScenarioError(
                    f"{key}.size",
                    None,
                    "a box needs its sides: size = [sx, sy] or [sx, sy, sz] (m)",
                )
            _point(f"{key}.size", self.size, "m", low=0)
        elif self.size is not None:
            raise ScenarioError(f"{key}.size", self.size, 'applies to shape = "box" only')
        for name in ("length", "axis"):
            if getattr(self, name) is not None and self.shape != "cylinder":
                raise ScenarioError(
                    f"{key}.{name}", getattr(self, name), 'applies to shape = "cylinder" only'
                )
        for name in ("rpy",):
            if getattr(self, name) is not None and self.shape != "box":
                raise ScenarioError(f"{key}.{name}", self.rpy, 'applies to shape = "box" only')
        if self.length is not None:
            number(f"{key}.length", self.length, low=0, unit="m")
        if self.axis is not None:
            axis = _point(f"{key}.axis", self.axis, "", count=3)
            if math.hypot(*axis) < MIN_AXIS_LENGTH:
                raise ScenarioError(
                    f"{key}.axis",
                    list(axis),
                    f"must be at least {MIN_AXIS_LENGTH:g} long (a direction, normalized by "
                    "its length)",
                )
        number(f"{key}.yaw", self.yaw, unit="rad")
        if self.yaw != 0.0 and self.shape != "box":
            raise ScenarioError(f"{key}.yaw", self.yaw, 'applies to shape = "box" only')
        if self.rpy is not None:
            if self.yaw != 0.0:
                raise ScenarioError(f"{key}.rpy", list(self.rpy), "give rpy or yaw, not both")
            _point(f"{key}.rpy", self.rpy, "rad", count=3)
        return self

    @property
    def position(self) -> tuple[float, float, float]:
        """The centre in 3-D (z = 0 for a centre given as [x, y])."""
        return (*self.center, 0.0) if len(self.center) == 2 else tuple(self.center)

    @property
    def is_planar(self) -> bool:
        """A vertical prism centred on the plane z = 0 (the paper's kind)."""
        vertical = self.axis is None or (self.axis[0] == 0.0 and self.axis[1] == 0.0)
        return (
            self.shape != "sphere"
            and self.position[2] == 0.0
            and vertical
            and (self.rpy is None and (self.size is None or len(self.size) == 2))
        )

    def key(self) -> tuple:
        """A hashable description of the geometry (for caches)."""
        return (self.center, self.radius, self.shape, self.size, self.yaw) + (
            ()
            if (self.length, self.axis, self.rpy) == (None, None, None)
            else (self.length, self.axis, self.rpy)
        )


def _point(key: str, value, unit: str, *, count: int | None = None, low=None) -> tuple:
    """Two or three finite numbers (``count`` of them when given)."""
    allowed = (count,) if count else (2, 3)
    if not isinstance(value, tuple) or len(value) not in allowed:
        what = "three numbers [x, y, z]" if count else "two numbers [x, y] or three [x, y, z]"
        raise ScenarioError(key, value, f"must be {what}{f' ({unit})' if unit else ''}")
    if len(value) == 2 and low is None:
        return pair(key, value, unit=unit)
    return tuple(number(f"{key}[{i}]", v, low=low, unit=unit) for i, v in enumerate(value))


FIT_MODES = ("box", "plane")
"""The fits region.fit may name, beside true (either) and false (none)."""


@dataclasses.dataclass(frozen=True)
class FitSettings:
    """How the regions are made and checked: the [region] table's keys beside
    a hand-given region's.

    Attributes:
        fit: true: fit S1 to the scenario's own geometry when the file is
            loaded; theta0, a, b, phi0 (and L, semi_axes, axes) must then be
            absent, and k is the fit's choice unless given. Two joints: the
            minimum-area ellipse around the colliding configurations of the
            torus, grown by one grid cell, one region per connected
            component of the joint-space obstacle. More: the box fit (the
            minimum-volume ellipsoid around sampled colliding poses, one
            region per obstacle) where it passes its checks, else the plane
            fit (a region of rank 2 in a plane through each colliding
            stretch of the reference); "box" or "plane" asks for one of them
            (docs/n_joints.md). `swerve fit` prints the regions it finds.
        margin: configurations closer than this to an obstacle count as
            colliding in the fit (at load with fit = true, and in swerve
            fit), m.
        grid: two joints: the torus is sampled grid x grid for the fit and
            for the checks every run makes (cached per arm and obstacle in
            ~/.cache/swerve).
        fit_samples: more than two joints: the scrambled Sobol poses of
            the joints' box that the fit draws (rounded up to a power of
            two); its coverage bound is measured on an independent sample.
        fit_seed: more than two joints: the seed of the fit's samples.
    """

    fit: bool | str = False
    margin: float = 0.0
    grid: int = REGION_GRID
    fit_samples: int = 16384
    fit_seed: int = 0

    def __post_init__(self):
        for key in ("fit_samples", "fit_seed"):
            value, low = getattr(self, key), int(key == "fit_samples")
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ScenarioError(f"region.{key}", value, f"must be a whole number >= {low}")
            number(f"region.{key}", value)
        if not (isinstance(self.fit, bool) or self.fit in FIT_MODES):
            raise ScenarioError(
                "region.fit",
                self.fit,
                'must be true, false, "box" or "plane" (true: fit S1 to the geometry, the box '
                'fit where it passes its checks and else the plane fit; "box" and "plane": that '
                "fit only, for arms of more than two joints)",
            )
        number("region.margin", self.margin, low=0, low_open=False, unit="m")
        if isinstance(self.grid, bool) or not isinstance(self.grid, int):
            raise ScenarioError("region.grid", self.grid, "must be a whole number")
        number("region.grid", self.grid)


@dataclasses.dataclass(frozen=True)
class Control:
    """The controller ([control]). Units: rad/s, N m, s.

    Attributes:
        variant: the controller: "none", "feedforward", "full" (the paper's
            three), "governed" (eta and a feedback time scale that keeps
            every joint rate under V_max, docs/governed.md), or a baseline
            "tracking", "potential_field", "cbf_qp", "diffik" (docs/baselines.md).
            swerve paper runs every variant the scenario supports.
        vmax: the joint-rate bound V_max of (19), rad/s.
        gamma: (gamma1, gamma2) of (30)-(31), the paper's feedback scales.
        kp: the PD's proportional gain of (37), one, or one per coordinate;
            > 0 with kd for a stable e'' + kd e' + kp e = 0.
        kd: the PD's derivative gain of (37), one, or one per coordinate.
        period: absent for the continuous-time controller; a period T, s,
            for a digital controller sampled every T with a zero-order hold
            on the torque.
        torque_limit: absent, or the motors' saturation, N m, one for every
            joint or one per joint.
        model_scale: the controller's model of the arm's masses and
            inertias relative to the plant's (1: exact).
        governor_q: the exponent q of the governed variant's barrier
            s = (1 - sigma^8)^(-q).
        output_map: psi's output map P of psi = P o D (D squeezes each
            region's S1 into its theta0): "polar", the polar map psi0 about
            the first region's theta0 (the paper's psi for one region), or
            "identity", x = D(theta). Absent: "polar" for an arm of two
            joints with the paper's elliptic regions, "identity" for any
            other (the polar map is two-dimensional). full needs one region
            and polar; none, feedforward and governed run any.
    """

    variant: str = "full"
    vmax: float = 5.0
    gamma: tuple[float, float] = (10.0, 5.0)
    kp: float | tuple[float, ...] = PAPER_KP
    kd: float | tuple[float, ...] = PAPER_KD
    period: float | None = None
    torque_limit: float | tuple[float, ...] | None = None
    model_scale: float = 1.0
    governor_q: float = GOVERNOR_Q
    output_map: str | None = None

    def __post_init__(self):
        _freeze(self)
        spec_of(self.variant)
        number("control.vmax", self.vmax, low=0, unit="rad/s")
        pair("control.gamma", self.gamma, low=0, low_open=False)
        check_gains(self.kp, self.kd, None)
        if self.period is not None:
            number("control.period", self.period, low=0, unit="s")
        if self.torque_limit is not None:
            number_or_vector("control.torque_limit", self.torque_limit, None, low=0, unit="N m")
        number("control.model_scale", self.model_scale, low=0)
        number("control.governor_q", self.governor_q, low=0)
        if self.output_map is not None:
            _one_of("control.output_map", self.output_map, OUTPUT_MAPS)


@dataclasses.dataclass(frozen=True)
class Sensor:
    """The measured state ([sensor]).

    Attributes:
        noise: absent, or the standard deviations of white Gaussian noise on
            the measured theta (rad) and theta_dot (rad/s).
        period: how often the noise is redrawn, s.
    """

    noise: tuple[float, float] | None = None
    period: float = 1e-3

    def __post_init__(self):
        _freeze(self)
        if self.noise is not None:
            pair("sensor.noise", self.noise, low=0, low_open=False)
        number("sensor.period", self.period, low=0, unit="s")


@dataclasses.dataclass(frozen=True)
class Reference:
    """theta_r: piecewise linear through the waypoints at the times, held
    after the last ([reference]).

    Attributes:
        times: the waypoints' times, strictly increasing, s.
        waypoints: one joint-space point per time, rad; theta_r is
            piecewise linear between them, held before the first and after
            the last. Each lies outside every S1, no segment passes through
            a theta0, and the last lies outside every S2.
    """

    times: tuple[float, ...] = PAPER_TIMES
    waypoints: tuple[tuple[float, ...], ...] = PAPER_WAYPOINTS

    def __post_init__(self):
        _freeze(self)
        times, waypoints = self.times, self.waypoints
        if not isinstance(times, tuple) or len(times) == 0:
            raise ScenarioError("reference.times", times, "must be a list of one or more times (s)")
        for i, t in enumerate(times):
            number(f"reference.times[{i}]", t, unit="s")
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ScenarioError("reference.times", times, "must be strictly increasing")
        if not isinstance(waypoints, tuple) or len(waypoints) != len(times):
            raise ScenarioError(
                "reference.waypoints",
                waypoints,
                f"must be one [theta1, theta2, ...] per time: {len(times)} times given",
            )
        n = len(waypoints[0]) if isinstance(waypoints[0], tuple) else None
        for i, w in enumerate(waypoints):
            _vector(f"reference.waypoints[{i}]", w, "rad", n)

    @property
    def num_joints(self) -> int:
        return len(self.waypoints[0])

    def path(self) -> PiecewiseLinearPath:
        """theta_r as a PiecewiseLinearPath."""
        return PiecewiseLinearPath(self.times, self.waypoints)


@dataclasses.dataclass(frozen=True)
class Initial:
    """The arm's initial state ([initial]).

    Attributes:
        theta: the joint angles, rad; the first waypoint when absent. It
            lies outside every S2 and not in collision.
        theta_dot: the joint rates, rad/s; at rest when absent.
    """

    theta: tuple[float, ...] | None = None
    theta_dot: tuple[float, ...] | None = None

    def __post_init__(self):
        _freeze(self)
        if self.theta is not None:
            _vector("initial.theta", self.theta, "rad")
        if self.theta_dot is not None:
            _vector("initial.theta_dot", self.theta_dot, "rad/s")


TABLE = "table"
"""Field metadata: the file table that holds a Scenario field's keys."""
SINGLE = "single"
"""Field metadata: the single table ([obstacle]) that an array of tables
([[obstacles]]) may be written as, when it holds one."""


@dataclasses.dataclass(frozen=True)
class Scenario:
    """Everything a run needs, shaped like the scenario file. Units: rad,
    rad/s, m, s, N m.

    Attributes:
        arm: the arm [arm].
        obstacles: every obstacle, as Obstacles [[obstacles]] (or one [obstacle]).
        regions: S1 and S2 in joint space, one JointSpaceRegion per
            joint-space obstacle component, their S2 closures pairwise
            disjoint [[regions]] (or one [region]).
        fit: how the regions are fitted and checked [region].
        control: the controller [control].
        sensor: the measured state [sensor].
        reference: theta_r [reference].
        initial: the initial state [initial].
        duration: the simulated time, s.

    ``replace`` changes fields or file keys; ``transform()`` is psi = P o D.
    """

    arm: Arm = Arm()
    obstacles: tuple[Obstacle, ...] = dataclasses.field(
        default=(Obstacle(),), metadata={SINGLE: "obstacle"}
    )
    regions: tuple[JointSpaceRegion, ...] = dataclasses.field(
        default=(JointSpaceRegion(),), metadata={SINGLE: "region"}
    )
    fit: FitSettings = dataclasses.field(default=FitSettings(), metadata={TABLE: "region"})
    control: Control = Control()
    sensor: Sensor = Sensor()
    reference: Reference = Reference()
    initial: Initial = Initial()
    duration: float = 6.0

    def __post_init__(self):
        for name, cls in TABLES.items():
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise ScenarioError(name, value, f"must be a {cls.__name__}")
        self._check_arrays()
        number("duration", self.duration, low=0, unit="s")
        if self.control.period is not None:
            self._check_samples("control.period", self.control.period)
        if self.sensor.noise is not None:
            self._check_samples("sensor.period", self.sensor.period)
        self._check_reference()

    def _check_arrays(self) -> None:
        for name, classes in ARRAYS.items():
            value = getattr(self, name)
            what = " or ".join(cls.__name__ for cls in classes)
            if isinstance(value, list):
                value = tuple(value)
                object.__setattr__(self, name, value)
            if not isinstance(value, tuple) or not value:
                raise ScenarioError(name, value, f"must be a list of one or more {what}s")
            for i, item in enumerate(value):
                if not isinstance(item, classes):
                    raise ScenarioError(f"{name}[{i}]", item, f"must be a {what}")
        if len(self.obstacles) > MAX_OBSTACLES:
            raise ScenarioError(
                "obstacles",
                f"{len(self.obstacles)} obstacles",
                f"at most {MAX_OBSTACLES} are accepted (each costs a joint-space grid of "
                "geometry queries, and a squeeze in every evaluation of psi)",
            )
        several = len(self.obstacles) > 1
        for i, obstacle in enumerate(self.obstacles):
            obstacle.check(f"obstacles[{i}]" if several else "obstacle")

    def _check_samples(self, key: str, period: float) -> None:
        """A sampled part (digital controller, noise) needs a period shorter
        than the run, and at most MAX_SAMPLES samples in it."""
        if period >= self.duration:
            raise ScenarioError(
                key,
                period,
                f"must be shorter than the run (duration = {self.duration:g} s): a period at "
                "least as long as the run samples it once",
            )
        if self.duration / period > MAX_SAMPLES:
            raise ScenarioError(
                key,
                period,
                f"gives {self.duration / period:.3g} samples in {self.duration:g} s; at most "
                f"{MAX_SAMPLES:.0e} are accepted (each forces an integrator step): lengthen the "
                "period or shorten the run",
            )

    def _check_reference(self) -> None:
        n = self.reference.num_joints
        for key, value in (
            ("initial.theta", self.initial.theta),
            ("initial.theta_dot", self.initial.theta_dot),
        ):
            if value is not None and len(value) != n:
                raise ScenarioError(key, value, f"must be {n} numbers, one per joint")
        for i, region in enumerate(self.regions):
            if len(region.theta0) != n:
                raise ScenarioError(
                    "reference.waypoints",
                    self.reference.waypoints,
                    f"has {n} joints and regions[{i}] {len(region.theta0)}",
                )
        for key, value in (
            ("control.kp", self.control.kp),
            ("control.kd", self.control.kd),
            ("control.torque_limit", self.control.torque_limit),
        ):
            if isinstance(value, tuple) and len(value) != n:
                raise ScenarioError(
                    key, list(value), f"must be one number, or {n} (one per joint of the reference)"
                )
        if n != 2 and self.control.output_map == "polar":
            raise ScenarioError(
                "control.output_map",
                "polar",
                f"the polar map is defined for two joints, and the reference has {n}: use "
                '"identity" (or leave it out)',
            )
        several = len(self.regions) > 1
        for n_region, region in enumerate(self.regions):
            name = (
                f"the obstacle region S1 of regions[{n_region}]"
                if several
                else "the obstacle region S1"
            )
            _check_outside_s1(region, name, self.reference.waypoints, self.theta_initial())

    @property
    def planar_regions(self) -> bool:
        """Two joints and the paper's elliptic regions: psi may be polar."""
        return self.num_joints == 2 and all(isinstance(r, JointSpaceRegion) for r in self.regions)

    @property
    def output_map(self) -> str:
        """psi's output map: control.output_map, or its default for the arm."""
        if self.control.output_map is not None:
            return self.control.output_map
        return "polar" if self.planar_regions else "identity"

    def transform(self) -> Transform | JointTransform:
        """psi = P o D of the scenario's regions and output map: a Transform
        for two joints and elliptic regions, a JointTransform (the identity
        output map) for any other."""
        if self.planar_regions:
            return Transform(self.regions, self.output_map)
        return JointTransform(tuple(as_ellipsoid(r) for r in self.regions))

    def path(self) -> PiecewiseLinearPath:
        """theta_r as a PiecewiseLinearPath."""
        return self.reference.path()

    @property
    def num_joints(self) -> int:
        """The joints the reference moves (the arm's model must have as many)."""
        return self.reference.num_joints

    def theta_initial(self) -> np.ndarray:
        theta = self.initial.theta
        return np.array(self.reference.waypoints[0] if theta is None else theta, dtype=float)

    def theta_dot_initial(self) -> np.ndarray:
        theta_dot = self.initial.theta_dot
        return np.zeros(self.num_joints) if theta_dot is None else np.array(theta_dot, dtype=float)

    def torque_limits(self) -> tuple[float, ...] | None:
        if self.control.torque_limit is None:
            return None
        return number_or_vector("control.torque_limit", self.control.torque_limit, self.num_joints)

    def replace(self, **changes) -> Scenario:
        """A copy with some values changed, each a field (``duration=3.0``,
        ``control=Control(vmax=4.0)``) or a scenario-file key
        (``**{"control.vmax": 4.0}``, ``**{"region.grid": 200}``). None is a
        value: ``**{"control.torque_limit": None}`` removes the limit.

        Raises:
            ScenarioError: an unknown field or key, or a value refused.
        """
        fields = {f.name for f in dataclasses.fields(self)}
        top, tables = {}, {}
        keys = file_keys()
        for key, value in changes.items():
            if key in fields:
                top[key] = _tuples(value) if key not in ARRAYS else value
            elif key in keys and keys[key].table is not None:
                place = keys[key]
                tables.setdefault(place.field, {})[place.name] = _tuples(value)
            else:
                raise _unknown_key(key, sorted(fields | set(keys)))
        for field, values in tables.items():
            base = top.get(field, getattr(self, field))
            if field in ARRAYS:
                if len(base) != 1:
                    key = f"{keys_of_field(field)}.{next(iter(values))}"
                    raise ScenarioError(
                        key, "...", f"applies to one of {len(base)} {field}: give {field}=[...]"
                    )
                top[field] = (dataclasses.replace(base[0], **values),)
            else:
                top[field] = dataclasses.replace(base, **values)
        return dataclasses.replace(self, **top)


TABLES = {
    f.name: typing.get_type_hints(Scenario)[f.name]
    for f in dataclasses.fields(Scenario)
    if dataclasses.is_dataclass(f.default)
}
"""The Scenario fields that are tables: field name -> dataclass."""

ARRAYS = {"obstacles": (Obstacle,), "regions": (JointSpaceRegion, EllipsoidRegion)}
"""The Scenario fields that are arrays of tables: field name -> the
dataclasses an element may be (a region is the paper's ellipse of two joints,
or an ellipsoid in n)."""


def array_keys(field: str) -> list[str]:
    """The keys of one table of an array field, over every dataclass it may be."""
    return list(dict.fromkeys(f.name for cls in ARRAYS[field] for f in dataclasses.fields(cls)))


def keys_of_field(field: str) -> str:
    """The file table that holds a Scenario field's keys ("obstacles" -> "obstacle")."""
    f = {f.name: f for f in dataclasses.fields(Scenario)}[field]
    return f.metadata.get(SINGLE) or f.metadata.get(TABLE) or field


def _check_outside_s1(region, name, waypoints, theta) -> None:
    """Waypoints, the segments between them and the start stay off S1 and theta0."""
    theta0 = np.array(region.theta0)
    about = f"theta0 = {format_value(list(region.theta0))}"
    for i, p in enumerate(waypoints):
        if region_contains(region, p):
            raise ScenarioError(
                f"reference.waypoints[{i}]",
                list(p),
                f"lies inside {name} (about {about}); waypoints must lie outside it",
            )
    for i in range(len(waypoints) - 1):
        a, b = np.array(waypoints[i]), np.array(waypoints[i + 1])
        # Where L (the paper's: the identity) maps the segment closest to 0:
        # theta0 itself, or for a region of rank m < n the set L (theta -
        # theta0) = 0, which D^-1 has no image of.
        L = region.matrix if isinstance(region, EllipsoidRegion) else np.eye(len(theta0))
        u, v = L @ (a - theta0), L @ (b - a)
        t = np.clip(-np.dot(u, v) / max(np.dot(v, v), 1e-300), 0.0, 1.0)
        if np.linalg.norm(u + t * v) < 1e-9:
            slab = isinstance(region, EllipsoidRegion) and region.rank == 1
            raise ScenarioError(
                "reference.waypoints",
                [list(waypoints[i]), list(waypoints[i + 1])],
                "the segment crosses a region whose S1 is a slab across joint space (it bounds "
                "one direction of the joints only), which no path goes around; give the region "
                "bounds in at least two directions (L of two rows or more)"
                if slab
                else f"the segment passes through theta0 = {format_value(list(region.theta0))}"
                " (or the set a region of lower rank squeezes into it), where psi^-1 is "
                "undefined; move it off theta0",
            )
    if region_contains(region, theta):
        raise ScenarioError(
            "initial.theta",
            theta.tolist(),
            f"lies inside {name} about {about}, where psi is not defined; start outside it",
        )


def region_contains(region, theta) -> bool:
    """theta in S1 of a region (either kind)."""
    if isinstance(region, EllipsoidRegion):
        return float(region.rho(np.asarray(theta, dtype=float))) <= 1.0
    return in_s1(region, theta)


def supported_variants(scenario: Scenario) -> tuple[str, ...]:
    """Swerve's variants that can run the scenario: every one for the paper's
    psi (one region, polar output), ANY_PSI_VARIANTS otherwise (the baselines,
    which use no psi, run every scenario)."""
    from swerve.diagrams.variants import VARIANTS

    return VARIANTS if scenario.transform().is_paper else ANY_PSI_VARIANTS


def check_variant_supported(scenario: Scenario, variant, key: str = "control.variant") -> str:
    """Refuses a variant the scenario's psi does not support, saying why."""
    spec = spec_of(variant, key)
    if not spec.any_psi and scenario.num_joints != 2:
        raise ScenarioError(
            key,
            variant,
            "the paper's polar map and its feedback time scales (28)-(32) are defined for two "
            f"joints, and this arm has {scenario.num_joints} (docs/reading.md, section 11): use "
            f"one of {', '.join(ANY_PSI_VARIANTS)} (governed keeps the rate bound for any arm)",
        )
    if not spec.any_psi and not scenario.transform().is_paper:
        n = len(scenario.regions)
        why = f"{n} regions" if n > 1 else f"the {scenario.output_map!r} output map"
        if n == 1 and not scenario.planar_regions:
            why = "an ellipsoid region (region.L or region.semi_axes)"
        raise ScenarioError(
            key,
            variant,
            "the paper's feedback time scales (28)-(32) are defined for one region with the "
            f"polar output map (docs/reading.md, section 9), and this scenario has {why}: use "
            f"one of {', '.join(ANY_PSI_VARIANTS)} (governed keeps the rate bound for any psi)",
        )
    return spec.name


# --- The file's keys, derived from the dataclasses ---------------------------


@dataclasses.dataclass(frozen=True)
class FileKey:
    """One key of the scenario file.

    Attributes:
        key: as the file and messages spell it ("control.vmax", "duration").
        table: its TOML table ("control"), or None at the top level.
        field: the Scenario field that holds it ("control").
        name: its name in that field's dataclass ("vmax"), or the field's.
        doc: what it means, from the dataclass's docstring.
    """

    key: str
    table: str | None
    field: str
    name: str
    doc: str


def attribute_docs(cls) -> dict[str, str]:
    """The ``Attributes:`` section of a dataclass's docstring: name -> text."""
    docs, current = {}, None
    lines = (cls.__doc__ or "").splitlines()
    inside = False
    for line in lines:
        if line.strip() == "Attributes:":
            inside = True
            continue
        if not inside:
            continue
        match = re.match(r"^ {8}([\w, ]+): (.*)$", line)
        if match:
            current = [n.strip() for n in match.group(1).split(",")]
            for name in current:
                docs[name] = match.group(2).strip()
        elif line.startswith(" " * 12) and current:
            for name in current:
                docs[name] += " " + line.strip()
        elif line.strip():
            break
    return docs


def _table_keys(cls, table: str, field: str) -> list[FileKey]:
    docs = attribute_docs(cls)
    return [
        FileKey(f"{table}.{f.name}", table, field, f.name, docs.get(f.name, ""))
        for f in dataclasses.fields(cls)
    ]


@functools.cache
def file_keys() -> dict[str, FileKey]:
    """Every key of the scenario file, in the order the docs list them."""
    keys: list[FileKey] = []
    docs = attribute_docs(Scenario)
    for f in dataclasses.fields(Scenario):
        if f.name in ARRAYS:
            seen = set()
            for cls in ARRAYS[f.name]:
                new = [k for k in _table_keys(cls, f.metadata[SINGLE], f.name) if k.key not in seen]
                seen |= {k.key for k in new}
                keys += new
        elif f.name in TABLES:
            keys += _table_keys(TABLES[f.name], f.metadata.get(TABLE, f.name), f.name)
        else:
            keys.append(FileKey(f.name, None, f.name, f.name, docs.get(f.name, "")))
    return types.MappingProxyType({k.key: k for k in keys})


def _unknown_key(key: str, known) -> ScenarioError:
    leaf = {k.rsplit(".", 1)[-1]: k for k in known}
    close = difflib.get_close_matches(key, known, n=1) or (
        [leaf[key.rsplit("_", 1)[-1]]] if key.rsplit("_", 1)[-1] in leaf else []
    )
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return ScenarioError(key, "...", f"unknown field or key{hint} (known: {', '.join(known)})")


PAPER = Scenario()
"""The paper's experiment: (38), V_max = 5, (gamma1, gamma2) = (10, 5), 6 s."""
