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
import re
import types
import typing

import numpy as np

from swerve.diagrams.scenario_parts import (
    FIT_MODES,
    MAX_OBSTACLES,
    MAX_SAMPLES,
    OBSTACLE_SHAPES,
    REGION_GRID,
    Arm,
    Control,
    FitSettings,
    Initial,
    Obstacle,
    Reference,
    Sensor,
    as_tuples,
)
from swerve.diagrams.variants import ANY_PSI_VARIANTS, spec_of
from swerve.systems.checks import (
    ScenarioError,
    format_value,
    number,
    number_or_vector,
)
from swerve.systems.composition import Transform, default_output, output_map
from swerve.systems.ellipsoid import PAPER_REGION, EllipsoidRegion
from swerve.systems.reference import PiecewiseLinearPath

__all__ = [  # the tables (swerve.diagrams.scenario_parts) are this module's too
    "FIT_MODES",
    "MAX_OBSTACLES",
    "MAX_SAMPLES",
    "OBSTACLE_SHAPES",
    "PAPER",
    "REGION_GRID",
    "Arm",
    "Control",
    "FitSettings",
    "Initial",
    "Obstacle",
    "Reference",
    "Scenario",
    "Sensor",
    "check_variant_supported",
    "file_keys",
    "supported_variants",
]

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
        regions: S1 and S2 in joint space, one EllipsoidRegion per
            joint-space obstacle component (the paper's, PAPER_REGION, by
            default), their S2 closures pairwise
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
    regions: tuple[EllipsoidRegion, ...] = dataclasses.field(
        default=(PAPER_REGION,), metadata={SINGLE: "region"}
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
        if self.control.output_map is not None:
            try:
                output_map(self.control.output_map, self.regions).check(n)
            except ValueError as err:
                raise ScenarioError(
                    "control.output_map", self.control.output_map, f"{err} (or leave it out)"
                ) from None
        several = len(self.regions) > 1
        for n_region, region in enumerate(self.regions):
            name = (
                f"the obstacle region S1 of regions[{n_region}]"
                if several
                else "the obstacle region S1"
            )
            _check_outside_s1(region, name, self.reference.waypoints, self.theta_initial())

    @property
    def output_map(self) -> str:
        """psi's output map P by name: control.output_map, or its default
        for the regions (composition.default_output: polar for ellipses in
        two joints, the paper's psi; the identity otherwise)."""
        if self.control.output_map is not None:
            return self.control.output_map
        return default_output(self.regions)

    @property
    def polar(self) -> bool:
        """psi's output map is the polar one and every region an ellipse:
        the paper's coordinates (phi, nu), in which its Figures 4 and 7 draw
        S1 and S2 (by mu(phi))."""
        return self.output_map == "polar" and all(r.ellipse is not None for r in self.regions)

    def transform(self) -> Transform:
        """psi = P o D of the scenario's regions and output map."""
        return Transform(self.regions, self.output_map)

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
                top[key] = as_tuples(value) if key not in ARRAYS else value
            elif key in keys and keys[key].table is not None:
                place = keys[key]
                tables.setdefault(place.field, {})[place.name] = as_tuples(value)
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
                item = base[0]
                top[field] = (
                    item.replace(**values)
                    if isinstance(item, EllipsoidRegion)
                    else dataclasses.replace(item, **values),
                )
            else:
                top[field] = dataclasses.replace(base, **values)
        return dataclasses.replace(self, **top)


TABLES = {
    f.name: typing.get_type_hints(Scenario)[f.name]
    for f in dataclasses.fields(Scenario)
    if dataclasses.is_dataclass(f.default)
}
"""The Scenario fields that are tables: field name -> dataclass."""

ARRAYS = {"obstacles": (Obstacle,), "regions": (EllipsoidRegion,)}
"""The Scenario fields that are arrays of tables: field name -> the
dataclasses an element may be."""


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
        # Where L maps the segment closest to 0:
        # theta0 itself, or for a region of rank m < n the set L (theta -
        # theta0) = 0, which D^-1 has no image of.
        L = region.matrix
        u, v = L @ (a - theta0), L @ (b - a)
        t = np.clip(-np.dot(u, v) / max(np.dot(v, v), 1e-300), 0.0, 1.0)
        if np.linalg.norm(u + t * v) < 1e-9:
            slab = region.rank == 1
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
    """theta in S1 of a region."""
    return float(region.rho(np.asarray(theta, dtype=float))) <= 1.0


def supported_variants(scenario: Scenario) -> tuple[str, ...]:
    """Swerve's variants that can run the scenario: every one for the paper's
    psi (one region, polar output), ANY_PSI_VARIANTS otherwise (the baselines,
    which use no psi, run every scenario)."""
    from swerve.diagrams.variants import VARIANTS

    return VARIANTS if scenario.transform().is_paper else ANY_PSI_VARIANTS


def check_variant_supported(scenario: Scenario, variant, key: str = "control.variant") -> str:
    """Refuses a variant the scenario's psi does not support, saying why."""
    spec = spec_of(variant, key)
    if not spec.any_psi and not scenario.transform().is_paper:
        n = len(scenario.regions)
        why = f"{n} regions" if n > 1 else f"the {scenario.output_map!r} output map"
        if n == 1 and scenario.regions[0].ellipse is None:
            why = f"a region of rank {scenario.regions[0].rank} in {scenario.num_joints} joints"
        raise ScenarioError(
            key,
            variant,
            "the paper's feedback time scales (28)-(32) are defined for one ellipse region (35) "
            "in two joints with the polar output map (docs/reading.md, sections 9 and 11), and "
            f"this scenario has {why}: use "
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
