"""The tables of a scenario, one frozen dataclass each: the arm, an obstacle,
the fit's settings, the controller, the sensor, the reference and the initial
state (swerve.diagrams.scenario.Scenario holds them, shaped like its file).

Each field is a key of its table, documented in the class's docstring, and
each check names the value it rejects by its scenario-file key (e.g.
``control.vmax``).
"""

from __future__ import annotations

import dataclasses
import math
import types

import numpy as np

from swerve.diagrams.variants import spec_of
from swerve.systems.checks import (
    MIN_AXIS_LENGTH,
    ScenarioError,
    number,
    number_or_vector,
    pair,
)
from swerve.systems.composition import OUTPUT_MAPS
from swerve.systems.control import PAPER_KD, PAPER_KP, check_gains
from swerve.systems.reference import PAPER_TIMES, PAPER_WAYPOINTS, PiecewiseLinearPath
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


def as_tuples(value):
    """Lists (and arrays) as tuples, all the way down: a frozen scenario's values."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list | tuple):
        return tuple(as_tuples(v) for v in value)
    return value


def _freeze(obj) -> None:
    """Turns every list field of a frozen dataclass into a tuple."""
    for field in dataclasses.fields(obj):
        object.__setattr__(obj, field.name, as_tuples(getattr(obj, field.name)))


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
            object.__setattr__(self, "joints", as_tuples(self.joints))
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
