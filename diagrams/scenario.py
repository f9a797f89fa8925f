"""A scenario: the arm, the obstacle, the region, the reference and the gains.

The default Scenario() is the paper's experiment (Section 4, SPEC section 7);
``scenarios/paper.toml`` is the same as a file (see swerve.diagrams.scenario_file).

Every check names the value it rejects by its scenario-file key (e.g.
``control.vmax``), so a message reads the same whether the scenario came from a
file, the command line or Python.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from swerve.systems.checks import ScenarioError, format_value, number, number_or_pair, pair
from swerve.systems.composition import OUTPUT_MAPS, Transform
from swerve.systems.control import PAPER_KD, PAPER_KP, check_gains
from swerve.systems.reference import PAPER_TIMES, PAPER_WAYPOINTS, PiecewiseLinearPath
from swerve.systems.region import JointSpaceRegion, in_s1
from swerve.systems.scaling import GOVERNOR_Q
from swerve.urdf import ARM_URL

OBSTACLE_SHAPES = ("cylinder", "box")
"""The obstacle shapes: a vertical cylinder (radius) or a vertical box (size, yaw)."""

REGION_GRID = 400
"""The default N of the N x N grid over the joint-space torus on which the
regions are fitted and checked ([region] grid)."""

MAX_SAMPLES = 1e6
"""The most samples a sampled part of the diagram (digital controller, sensor
noise, periodic logging) may take in one run: each one forces an integrator
step, and every step is kept in memory."""

VARIANTS = ("none", "feedforward", "full", "governed")
"""The controllers: the paper's three (no time scaling, eta only, eta and s1, s2
of (28)-(32)) and Swerve's `governed` (eta and the rate-governed feedback time
scale of docs/governed.md, which knows V_max)."""

BASELINES = ("tracking", "potential_field", "cbf_qp")
"""The baselines to compare with (swerve.systems.baselines, docs/baselines.md):
computed-torque tracking of theta_r alone, with Khatib's potential field, and
with a CBF-QP safety filter. The same harness runs them."""

METHODS = VARIANTS + BASELINES
"""Everything `--variant` (and `swerve bench --methods`) takes."""

PAPER_VARIANTS = VARIANTS[:3]
"""The paper's three variants (Section 4.3), which its figures compare."""

ANY_PSI_VARIANTS = ("none", "feedforward", "governed")
"""The variants that work for any psi = P o D (several regions, or the
identity output map): eta needs only psi^-1, the governed scale only J and h.
The paper's feedback scales (28)-(32) use one region's polar coordinates and
are defined for one region with the polar output map only (SPEC section 9)."""


def check_variant(variant: str, key: str = "control.variant") -> str:
    if variant not in METHODS:
        raise ScenarioError(key, variant, f"must be one of {', '.join(METHODS)}")
    return variant


def supported_variants(scenario: Scenario) -> tuple[str, ...]:
    """Swerve's variants that can run the scenario: all of them for the
    paper's psi (one region, polar output), ANY_PSI_VARIANTS otherwise (the
    baselines, which use no psi, run every scenario)."""
    return VARIANTS if scenario.transform().is_paper else ANY_PSI_VARIANTS


def check_variant_supported(scenario: Scenario, variant: str, key: str = "control.variant") -> str:
    """Refuses a variant the scenario's psi does not support, saying why."""
    check_variant(variant, key)
    if variant not in BASELINES and variant not in supported_variants(scenario):
        n = len(scenario.regions)
        why = f"{n} regions" if n > 1 else f"the {scenario.output_map!r} output map"
        raise ScenarioError(
            key,
            variant,
            "the paper's feedback time scales (28)-(32) are defined for one region with the "
            f"polar output map (SPEC section 9), and this scenario has {why}: use one of "
            f"{', '.join(ANY_PSI_VARIANTS)} (governed keeps the rate bound for any psi)",
        )
    return variant


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """One obstacle, a vertical prism through the arm's plane. Units: m, rad.

    Attributes (the keys of an [obstacle] or [[obstacles]] table):
        center: its axis (x, y).
        radius: a cylinder's radius.
        shape: "cylinder" or "box".
        size: a box's sides (sx, sy).
        yaw: a box's turn about the vertical axis.
    """

    center: tuple[float, float] = (0.0, 0.70)
    radius: float = 0.09
    shape: str = "cylinder"
    size: tuple[float, float] | None = None
    yaw: float = 0.0

    def check(self, key: str = "obstacle") -> Obstacle:
        """Raises ScenarioError naming ``key``.field for a bad value."""
        number(f"{key}.radius", self.radius, low=0, unit="m")
        pair(f"{key}.center", self.center, unit="m")
        if self.shape not in OBSTACLE_SHAPES:
            raise ScenarioError(
                f"{key}.shape", self.shape, f"must be one of {', '.join(OBSTACLE_SHAPES)}"
            )
        if self.shape == "box":
            if self.size is None:
                raise ScenarioError(
                    f"{key}.size", None, "a box needs its sides: size = [sx, sy] (m)"
                )
            pair(f"{key}.size", self.size, low=0, unit="m")
        elif self.size is not None:
            raise ScenarioError(f"{key}.size", self.size, 'applies to shape = "box" only')
        number(f"{key}.yaw", self.yaw, unit="rad")
        return self

    def key(self) -> tuple:
        """A hashable description of the geometry (for caches)."""
        return (
            tuple(self.center),
            self.radius,
            self.shape,
            None if self.size is None else tuple(self.size),
            self.yaw,
        )


@dataclasses.dataclass(frozen=True)
class Scenario:
    """Everything a run needs. Units: rad, rad/s, m, s, N m.

    Attributes (their scenario-file keys in brackets):
        region: S1 and S2 in joint space (theta0, a, b, phi0, k) [region.*];
            with several regions, the first [regions[0].*].
        more_regions: the other regions, one per joint-space obstacle
            component, their S2 closures pairwise disjoint [regions[1:]].
        output_map: psi's output map P of psi = P o D, "polar" (psi0 about
            the first region's theta0: the paper) or "identity" (x = D(theta))
            [control.output_map]. ``transform()`` gives psi.
        region_grid: the N of the N x N grid over the torus on which the
            regions are fitted and checked [region.grid].
        vmax: the joint-rate bound V_max of (19), rad/s [control.vmax].
        gamma: (gamma1, gamma2) of (30)-(31) [control.gamma].
        kp, kd: the PD gains of (37), scalars or one per coordinate
            [control.kp, control.kd].
        variant: the controller "none", "feedforward" or "full"
            [control.variant].
        control_period: None for the continuous-time controller; a period
            T, s, for a digital controller sampled every T with a zero-order
            hold on the torque, as on a real rig [control.period].
        torque_limit: None, or the motors' saturation, N m, for both joints
            or one per joint [control.torque_limit].
        model_scale: the controller's model of rho1, rho2, rho3 relative to
            the plant's (1: exact) [control.model_scale].
        governor_q: the exponent q of the governed variant's barrier
            s = (1 - sigma^8)^(-q) [control.governor_q].
        sensor_noise: None, or the standard deviations of white Gaussian
            noise on the measured theta (rad) and theta_dot (rad/s)
            [sensor.noise], redrawn every noise_period s [sensor.period].
        reference_times, reference_waypoints: theta_r, piecewise linear
            through the waypoints at those times, held after the last
            [reference.times, reference.waypoints].
        initial_theta, initial_theta_dot: the arm's initial state; theta
            defaults to the first waypoint [initial.theta, initial.theta_dot].
        duration: simulated time, s [duration].
        arm_url: the arm's URDF, a package:// URL or a file path [arm.urdf].
        link_radius: the capsules' radius around the link centre lines, m
            [arm.link_radius].
        obstacle_center, obstacle_radius: the obstacle's axis (x, y) and,
            for a cylinder, its radius, m [obstacle.center, obstacle.radius].
        obstacle_shape: "cylinder" or "box" [obstacle.shape].
        obstacle_size, obstacle_yaw: a box's sides (sx, sy), m, and its
            turn about the vertical axis, rad [obstacle.size, obstacle.yaw].
        more_obstacles: the other obstacles, as Obstacles [obstacles[1:]].

    ``obstacles`` and ``regions`` give them all (the obstacle_* fields and
    ``region`` are the first); ``replace(obstacles=..., regions=...)`` sets
    them all.
    """

    region: JointSpaceRegion = JointSpaceRegion()
    vmax: float = 5.0
    gamma: tuple[float, float] = (10.0, 5.0)
    kp: float | tuple[float, float] = PAPER_KP
    kd: float | tuple[float, float] = PAPER_KD
    variant: str = "full"
    control_period: float | None = None
    torque_limit: float | tuple[float, float] | None = None
    model_scale: float = 1.0
    governor_q: float = GOVERNOR_Q
    sensor_noise: tuple[float, float] | None = None
    noise_period: float = 1e-3
    reference_times: tuple[float, ...] = PAPER_TIMES
    reference_waypoints: tuple[tuple[float, float], ...] = PAPER_WAYPOINTS
    initial_theta: tuple[float, float] | None = None
    initial_theta_dot: tuple[float, float] = (0.0, 0.0)
    duration: float = 6.0
    arm_url: str = ARM_URL
    link_radius: float = 0.21
    obstacle_center: tuple[float, float] = (0.0, 0.70)
    obstacle_radius: float = 0.09
    obstacle_shape: str = "cylinder"
    obstacle_size: tuple[float, float] | None = None
    obstacle_yaw: float = 0.0
    more_obstacles: tuple[Obstacle, ...] = ()
    more_regions: tuple[JointSpaceRegion, ...] = ()
    output_map: str = "polar"
    region_grid: int = REGION_GRID

    def __post_init__(self):
        number("control.vmax", self.vmax, low=0, unit="rad/s")
        number("duration", self.duration, low=0, unit="s")
        number("arm.link_radius", self.link_radius, low=0, unit="m")
        object.__setattr__(self, "more_obstacles", tuple(self.more_obstacles))
        object.__setattr__(self, "more_regions", tuple(self.more_regions))
        several = bool(self.more_obstacles)
        for i, obstacle in enumerate(self.obstacles):
            if not isinstance(obstacle, Obstacle):
                raise ScenarioError(f"obstacles[{i}]", obstacle, "must be an Obstacle")
            obstacle.check(f"obstacles[{i}]" if several else "obstacle")
        if self.output_map not in OUTPUT_MAPS:
            raise ScenarioError(
                "control.output_map", self.output_map, f"must be one of {', '.join(OUTPUT_MAPS)}"
            )
        if isinstance(self.region_grid, bool) or not isinstance(self.region_grid, int):
            raise ScenarioError("region.grid", self.region_grid, "must be a whole number")
        number("region.grid", self.region_grid)
        pair("control.gamma", self.gamma, low=0, low_open=False)
        check_gains(self.kp, self.kd)
        check_variant(self.variant)
        if self.control_period is not None:
            number("control.period", self.control_period, low=0, unit="s")
            self._check_samples("control.period", self.control_period)
        if self.torque_limit is not None:
            number_or_pair("control.torque_limit", self.torque_limit, low=0, unit="N m")
        number("control.model_scale", self.model_scale, low=0)
        number("control.governor_q", self.governor_q, low=0)
        if self.sensor_noise is not None:
            pair("sensor.noise", self.sensor_noise, low=0, low_open=False)
        number("sensor.period", self.noise_period, low=0, unit="s")
        if self.sensor_noise is not None:
            self._check_samples("sensor.period", self.noise_period)
        if not isinstance(self.arm_url, str) or not self.arm_url:
            raise ScenarioError("arm.urdf", self.arm_url, "must be a file path or package:// URL")
        self._check_region()
        self._check_reference()
        check_variant_supported(self, self.variant)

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

    def _check_region(self):
        for i, r in enumerate(self.regions):
            if not isinstance(r, JointSpaceRegion):
                raise ScenarioError(
                    f"regions[{i}]" if i else "region", r, "must be a JointSpaceRegion"
                )

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """Every obstacle: the first (the obstacle_* fields), then more_obstacles."""
        first = Obstacle(
            center=self.obstacle_center,
            radius=self.obstacle_radius,
            shape=self.obstacle_shape,
            size=self.obstacle_size,
            yaw=self.obstacle_yaw,
        )
        return (first, *self.more_obstacles)

    @property
    def regions(self) -> tuple[JointSpaceRegion, ...]:
        """Every region: ``region``, then more_regions."""
        return (self.region, *self.more_regions)

    def transform(self) -> Transform:
        """psi = P o D of the scenario's regions and output map."""
        return Transform(self.regions, self.output_map)

    def _check_reference(self):
        times, waypoints = self.reference_times, self.reference_waypoints
        if not isinstance(times, (list, tuple, np.ndarray)) or len(times) == 0:
            raise ScenarioError("reference.times", times, "must be a list of one or more times (s)")
        for i, t in enumerate(times):
            number(f"reference.times[{i}]", t, unit="s")
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ScenarioError("reference.times", times, "must be strictly increasing")
        if not isinstance(waypoints, (list, tuple, np.ndarray)) or len(waypoints) != len(times):
            raise ScenarioError(
                "reference.waypoints",
                waypoints,
                f"must be one [theta1, theta2] per time: {len(times)} times given",
            )
        points = [pair(f"reference.waypoints[{i}]", w, unit="rad") for i, w in enumerate(waypoints)]
        several = len(self.regions) > 1
        for n, region in enumerate(self.regions):
            name = (
                f"the obstacle region S1 of regions[{n}]" if several else "the obstacle region S1"
            )
            theta0 = np.array(region.theta0)
            for i, p in enumerate(points):
                if in_s1(region, p):
                    raise ScenarioError(
                        f"reference.waypoints[{i}]",
                        list(p),
                        f"lies inside {name} (r <= mu(phi) about theta0 = "
                        f"{format_value(list(region.theta0))}); waypoints must lie outside it",
                    )
            for i in range(len(points) - 1):
                a, b = np.array(points[i]), np.array(points[i + 1])
                d = b - a
                t = np.clip(np.dot(theta0 - a, d) / max(np.dot(d, d), 1e-300), 0.0, 1.0)
                if np.linalg.norm(a + t * d - theta0) < 1e-9:
                    raise ScenarioError(
                        "reference.waypoints",
                        [list(points[i]), list(points[i + 1])],
                        f"the segment passes through theta0 = {format_value(list(region.theta0))}"
                        ", where phi is undefined; move it off theta0",
                    )
        if self.initial_theta is not None:
            pair("initial.theta", self.initial_theta, unit="rad")
        pair("initial.theta_dot", self.initial_theta_dot, unit="rad/s")
        theta = self.theta_initial()
        for region in self.regions:
            if in_s1(region, theta):
                raise ScenarioError(
                    "initial.theta",
                    theta.tolist(),
                    "lies inside the obstacle region S1 about theta0 = "
                    f"{format_value(list(region.theta0))}, where psi is not defined; start "
                    "outside it",
                )

    def path(self) -> PiecewiseLinearPath:
        """theta_r as a PiecewiseLinearPath."""
        return PiecewiseLinearPath(self.reference_times, self.reference_waypoints)

    def theta_initial(self) -> np.ndarray:
        if self.initial_theta is None:
            return np.array(self.reference_waypoints[0], dtype=float)
        return np.array(self.initial_theta, dtype=float)

    def torque_limits(self) -> tuple[float, float] | None:
        if self.torque_limit is None:
            return None
        return number_or_pair("control.torque_limit", self.torque_limit)

    def replace(self, **changes) -> Scenario:
        """A copy with some fields changed (None values are ignored).

        ``obstacles`` (Obstacles) and ``regions`` (JointSpaceRegions) set all
        of them: the first into the obstacle_* fields and ``region``, the
        rest into more_obstacles and more_regions.
        """
        changes = {k: v for k, v in changes.items() if v is not None}
        if "obstacles" in changes:
            changes |= obstacle_fields(changes.pop("obstacles"))
        if "regions" in changes:
            changes |= region_fields(changes.pop("regions"))
        return dataclasses.replace(self, **changes)


def obstacle_fields(obstacles) -> dict:
    """The Scenario fields that hold these Obstacles (the first in the
    obstacle_* fields, the rest in more_obstacles)."""
    first, *rest = obstacles
    return dict(
        obstacle_center=first.center,
        obstacle_radius=first.radius,
        obstacle_shape=first.shape,
        obstacle_size=first.size,
        obstacle_yaw=first.yaw,
        more_obstacles=tuple(rest),
    )


def region_fields(regions) -> dict:
    """The Scenario fields that hold these regions (region, more_regions)."""
    first, *rest = regions
    return dict(region=first, more_regions=tuple(rest))


PAPER = Scenario()
"""The paper's experiment: (38), V_max = 5, (gamma1, gamma2) = (10, 5), 6 s."""
