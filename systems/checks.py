"""Checks of user input that name what they reject: the key, its value and
what is accepted (shared by the systems, the scenario, the runner and the
command line).

Every number a user can give has its accepted range in BOUNDS, the one place
where the ranges live; ``docs/scenario.md`` lists them (a test keeps the two
the same). A value outside its range is refused before anything runs, with the
reason for the bound in the message.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np


class ScenarioError(ValueError):
    """A scenario value that is not accepted: which key, its value, what is accepted."""

    def __init__(self, key: str, value, accepted: str):
        self.key, self.value, self.accepted = key, value, accepted
        super().__init__(f"{key} = {format_value(value)}: {accepted}")


def format_value(value) -> str:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**15:
        return f"{str(value)[:12]}... ({len(str(abs(value)))} digits)"
    if isinstance(value, dict):
        return "{...}"
    return repr(value) if isinstance(value, str) else str(value)


@dataclasses.dataclass(frozen=True)
class Bound:
    """An accepted range [low, high] (open at an end where ``*_open``) and why."""

    low: float | None
    high: float | None
    unit: str = ""
    why: str = ""
    low_open: bool = True
    high_open: bool = False

    def describe(self) -> str:
        parts = []
        if self.low is not None:
            parts.append(f"{'>' if self.low_open else '>='} {self.low:g}")
        if self.high is not None:
            parts.append(f"{'<' if self.high_open else '<='} {self.high:g}")
        unit = f" ({self.unit})" if self.unit else ""
        return " and ".join(parts) + unit

    def holds(self, value: float) -> bool:
        if self.low is not None and not (value > self.low if self.low_open else value >= self.low):
            return False
        if self.high is not None and not (
            value < self.high if self.high_open else value <= self.high
        ):
            return False
        return True


MIN_VMAX = 1e-3
"""rad/s: the smallest V_max accepted; see BOUNDS["control.vmax"]."""

MIN_AXIS_LENGTH = 1e-6
"""The shortest direction vector (an obstacle's axis, a region's axes) accepted."""

MAX_DURATION = 600.0
"""s: the longest run; see BOUNDS["duration"]."""

_ANGLE = Bound(
    -100.0,
    100.0,
    "rad",
    "a joint angle beyond 100 rad (16 turns) is a mistake, and loses precision in psi",
    low_open=False,
)

_WRAPS = "a semi-axis longer than pi wraps the joint-space torus"

BOUNDS: dict[str, Bound | tuple[Bound, ...]] = {
    "duration": Bound(
        0.0,
        MAX_DURATION,
        "s",
        "a run keeps every integrator step in memory, and 600 s of the paper's arm take "
        "about 20 s of wall time",
    ),
    "arm.link_radius": Bound(
        0.0,
        1.0,
        "m",
        "the capsules pad links well under a metre long; a larger one fills the work space",
    ),
    "obstacle.center": Bound(
        -100.0,
        100.0,
        "m",
        "further than 100 m from the base, no arm of this size reaches it",
        low_open=False,
    ),
    "obstacle.radius": Bound(
        0.0, 10.0, "m", "an obstacle wider than 10 m swallows the arm's whole work space"
    ),
    "obstacle.size": Bound(
        0.0, 10.0, "m", "an obstacle wider than 10 m swallows the arm's whole work space"
    ),
    "obstacle.length": Bound(
        0.0,
        100.0,
        "m",
        "FCL's distance to a cylinder loses precision with its length (at 1e6 m a clearance of "
        "-0.14 m is measured as -5e-5 m); 100 m passes every arm of this size",
    ),
    "obstacle.axis": Bound(
        -1e6,
        1e6,
        "",
        "a direction, normalized: each item at most 1e6 (its squared length stays a float) "
        f"and its length at least {MIN_AXIS_LENGTH:g}",
        low_open=False,
    ),
    "obstacle.rpy": Bound(
        -2 * math.pi, 2 * math.pi, "rad", "an angle is defined modulo 2 pi", low_open=False
    ),
    "obstacle.yaw": Bound(
        -2 * math.pi, 2 * math.pi, "rad", "a box's turn is defined modulo pi/2", low_open=False
    ),
    "region.theta0": _ANGLE,
    "region.a": Bound(
        1e-6, math.pi, "rad", f"a semi-axis shorter than 1e-6 rad is no region; {_WRAPS}", False
    ),
    "region.b": Bound(
        1e-6, math.pi, "rad", f"a semi-axis shorter than 1e-6 rad is no region; {_WRAPS}", False
    ),
    "region.phi0": Bound(
        -2 * math.pi, 2 * math.pi, "rad", "an axis angle is defined modulo pi", low_open=False
    ),
    "region.L": Bound(
        -1e6,
        1e6,
        "1/rad",
        "rows of axes over semi-axes: a semi-axis shorter than 1e-6 rad is no region, and rho's "
        "squares must stay floats",
        low_open=False,
    ),
    "region.semi_axes": Bound(
        1e-6,
        100.0,
        "rad",
        "a semi-axis shorter than 1e-6 rad is no region; one beyond 100 rad (16 turns) a mistake",
        low_open=False,
    ),
    "region.axes": Bound(
        -1e6,
        1e6,
        "",
        "directions, normalized: each item at most 1e6 (their squared lengths stay floats) and "
        f"each length at least {MIN_AXIS_LENGTH:g}",
        low_open=False,
    ),
    "region.margin": Bound(
        0.0,
        0.5,
        "m",
        "a margin beyond half a metre swallows this arm's work space",
        low_open=False,
    ),
    "region.k": Bound(
        1.0, 10.0, "", "S2 = k S1 must fit in the joint-space torus; k > 1 for S2 to contain S1"
    ),
    "control.vmax": Bound(
        MIN_VMAX,
        1000.0,
        "rad/s",
        "no joint motor turns faster than 1000 rad/s (160 rev/s); below 1e-3 rad/s (0.06 deg/s) "
        "the integrator's error on the joint rates, about 1e-5 rad/s, is a share of V_max that "
        "governed's bound does not hold against (measured: peak 1.07 V_max at 1e-4 rad/s on "
        "three_link.toml, 9.3 at 1e-6 on spatial_arm.toml; 0.88 and 0.86 at 1e-3)",
        low_open=False,
    ),
    "control.gamma": Bound(
        0.0,
        1e4,
        "",
        "beyond 1e4 the feedback time scales stiffen the loop past what an integrator resolves",
        low_open=False,
    ),
    "control.kp": Bound(None, 1e6, "1/s^2", "poles beyond 1000 rad/s cannot be tracked"),
    "control.kd": Bound(None, 1e3, "1/s", "poles beyond 1000 rad/s cannot be tracked"),
    "control.period": Bound(
        1e-5,
        1.0,
        "s",
        "a digital controller faster than 100 kHz is not one; slower than 1 Hz cannot hold "
        "the arm (the period must also be shorter than the run)",
        low_open=False,
    ),
    "control.torque_limit": Bound(0.0, 1e6, "N m", "no motor gives 1e6 N m"),
    "control.governor_q": Bound(
        0.0, 4.0, "", "q of the governed barrier (1 - sigma^8)^-q; beyond 4 it brakes from rest"
    ),
    "control.model_scale": Bound(
        0.01, 100.0, "", "a model off by more than 100 times is no model", low_open=False
    ),
    "sensor.noise": (
        Bound(
            0.0,
            1.0,
            "rad",
            "noise of more than 1 rad on an angle is no measurement",
            low_open=False,
        ),
        Bound(
            0.0,
            100.0,
            "rad/s",
            "noise of more than 100 rad/s on a rate is no measurement",
            low_open=False,
        ),
    ),
    "sensor.period": Bound(
        1e-5, 1.0, "s", "noise redrawn faster than 100 kHz or slower than 1 Hz", low_open=False
    ),
    "reference.times": Bound(
        0.0, MAX_DURATION, "s", "the run starts at 0 and lasts at most 600 s", low_open=False
    ),
    "reference.waypoints": _ANGLE,
    "initial.theta": _ANGLE,
    "arm.welded": Bound(
        -100.0,
        100.0,
        "rad or m",
        "a welded joint's position beyond 100 rad (16 turns) or 100 m is a mistake",
        low_open=False,
    ),
    "region.fit_samples": Bound(
        1, 2**20, "", "each pose is a geometry query (2^20 take minutes)", low_open=False
    ),
    "region.fit_seed": Bound(0, 2**32 - 1, "", "numpy's seeds are 32-bit", low_open=False),
    "initial.theta_dot": Bound(
        -100.0,
        100.0,
        "rad/s",
        "a start faster than 100 rad/s is not a state this arm reaches",
        low_open=False,
    ),
    # Arguments of simulate() and the command line.
    "log_period": Bound(
        0.0, MAX_DURATION, "s", "0 logs every step; > 0 samples uniformly", low_open=False
    ),
    "accuracy": Bound(0.0, 0.1, "", "the integrator's relative accuracy"),
    "max_step": Bound(0.0, 1.0, "s", "a step longer than 1 s skips the reference's corners"),
    "max_wall_s": Bound(0.0, 3600.0, "s", "a run that takes more than an hour has failed"),
    "--max-depth": Bound(0, 100, "", "the diagram nests at most a few levels", low_open=False),
    "--random": Bound(
        0, 100, "", "each random reference costs a run per V_max and variant", low_open=False
    ),
    "region.grid": Bound(
        50, 2000, "", "the fit poses the arm grid^2 times (2000^2 takes minutes)", low_open=False
    ),
    "--seed": Bound(0, 2**32 - 1, "", "numpy's seeds are 32-bit", low_open=False),
    "--count": Bound(1, 10000, "", "each scene costs a fit and a run (about 5 s)", low_open=False),
    "--workers": Bound(1, 256, "", "one worker process per core of the machines", low_open=False),
    "--obstacles": Bound(
        1,
        8,
        "",
        "each cylinder costs a joint-space grid (scenario_file.MAX_OBSTACLES)",
        low_open=False,
    ),
}


_PLURAL = {"obstacles.": "obstacle.", "regions.": "region."}
"""An item of an array of tables (obstacles[1].radius) has its table's bounds."""


def _bound_for(key: str, index: int | None = None) -> Bound | None:
    base = re.sub(r"\[\d+\]", "", key)
    if base.startswith("arm.welded."):  # a table of joint positions: one bound for all
        base = "arm.welded"
    for plural, singular in _PLURAL.items():
        if base.startswith(plural):
            base = singular + base[len(plural) :]
    bound = BOUNDS.get(base)
    if isinstance(bound, tuple):
        return bound[index or 0]
    return bound


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _to_finite(key, value, unit, whole=None) -> float:
    """float(value) for a finite number; raises ScenarioError naming ``key``."""
    shown = value if whole is None else whole
    unit = f" ({unit})" if unit else ""
    if not _is_number(value):
        raise ScenarioError(key, shown, f"must be a number{unit}")
    try:
        out = float(value)
    except OverflowError:
        raise ScenarioError(key, shown, f"must be a finite number{unit}; it is too large") from None
    if not math.isfinite(out):
        raise ScenarioError(key, shown, f"must be a finite number{unit}")
    return out


def _check_bound(key, out, bound: Bound | None, shown) -> None:
    if bound is not None and not bound.holds(out):
        why = f": {bound.why}" if bound.why else ""
        raise ScenarioError(key, shown, f"must be a number {bound.describe()}{why}")


def number(key, value, *, low=None, low_open=True, unit="", bounded=True) -> float:
    """A finite number in BOUNDS[key] (when listed and ``bounded``), optionally
    > low (or >= low); raises ScenarioError."""
    bound = _bound_for(key) if bounded else None
    unit = unit or (bound.unit if bound else "")
    out = _to_finite(key, value, unit)
    if low is not None and not (out > low if low_open else out >= low):
        unit_text = f" ({unit})" if unit else ""
        raise ScenarioError(
            key, value, f"must be a number {'>' if low_open else '>='} {low:g}{unit_text}"
        )
    _check_bound(key, out, bound, value)
    return out


def pair(key, value, *, low=None, low_open=True, unit="") -> tuple[float, float]:
    """Two finite numbers, each in BOUNDS[key] when listed (optionally bounded below)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    bound = _bound_for(key)
    unit = unit or (bound.unit if bound else "")
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ScenarioError(key, value, f"must be two numbers [a, b]{f' ({unit})' if unit else ''}")
    out = []
    for i, v in enumerate(value):
        if not _is_number(v):
            raise ScenarioError(
                key, value, f"must be two finite numbers; item {i + 1} is {format_value(v)}"
            )
        try:
            f = float(v)
        except OverflowError:
            f = math.inf
        if not math.isfinite(f):
            raise ScenarioError(
                key, value, f"must be two finite numbers; item {i + 1} is {format_value(v)}"
            )
        out.append(f)
    if low is not None and not all(v > low if low_open else v >= low for v in out):
        raise ScenarioError(key, value, f"must be two numbers {'>' if low_open else '>='} {low:g}")
    for i, v in enumerate(out):
        b = _bound_for(key, i)
        if b is not None and not b.holds(v):
            why = f": {b.why}" if b.why else ""
            raise ScenarioError(key, value, f"item {i + 1} must be {b.describe()}{why}")
    return tuple(out)


def number_or_pair(key, value, **bounds):
    """A number or two numbers, as a 2-tuple."""
    if _is_number(value):
        v = number(key, value, **bounds)
        return (v, v)
    return pair(key, value, **bounds)


def number_or_vector(key, value, n: int | None = 2, **bounds) -> tuple[float, ...]:
    """A number (the same for every joint) or one number per joint, as an
    n-tuple; with n None, any number of them (a lone number gives one)."""
    if _is_number(value):
        v = number(key, value, **bounds)
        return (v,) * (n or 1)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, list | tuple) or not value or (n is not None and len(value) != n):
        count = "one" if n is None else str(n)
        raise ScenarioError(key, value, f"must be a number, or {count} per joint")
    return tuple(number(f"{key}[{i}]", v, **bounds) for i, v in enumerate(value))


def check_array(key: str, values, shown=None) -> np.ndarray:
    """Finite numbers (any shape), each in BOUNDS[key]; raises ScenarioError
    naming ``key`` and the first item refused, before any arithmetic on them
    (a square of 1e300 overflows)."""
    array = np.asarray(values, dtype=float)
    bound = _bound_for(key)
    shown = values if shown is None else shown
    for index, value in np.ndenumerate(array):
        where = "".join(f"[{i}]" for i in index)
        if not math.isfinite(value):
            raise ScenarioError(key, shown, f"item {where} must be a finite number")
        if bound is not None and not bound.holds(value):
            why = f": {bound.why}" if bound.why else ""
            raise ScenarioError(
                key, shown, f"item {where} = {value:g} must be {bound.describe()}{why}"
            )
    return array


def bounds_markdown() -> str:
    """The table of BOUNDS that docs/scenario.md shows."""
    lines = ["| key | accepted | why |", "|---|---|---|"]
    for key, bound in BOUNDS.items():
        items = bound if isinstance(bound, tuple) else (bound,)
        accepted = "; ".join(
            (f"item {i + 1} " if len(items) > 1 else "") + b.describe() for i, b in enumerate(items)
        )
        why = "; ".join(b.why for b in items)
        lines.append(f"| `{key}` | {accepted} | {why} |")
    return "\n".join(lines)


def instance(key: str, value, cls, what: str | None = None):
    """``value`` if it is a ``cls`` (a class or a tuple of them); raises
    ScenarioError naming ``key`` otherwise, before Drake sees the value."""
    if not isinstance(value, cls):
        names = " or ".join(c.__name__ for c in (cls if isinstance(cls, tuple) else (cls,)))
        raise ScenarioError(key, type(value).__name__, f"must be {what or 'a ' + names}")
    return value


def joint_points(key: str, values, n: int) -> np.ndarray:
    """Joint-space points as an (m, n) array of finite numbers; raises ScenarioError."""
    try:
        points = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(key, "...", f"must be a list of points of {n} joint angles") from None
    if points.ndim == 1 and points.size == n:
        points = points.reshape(1, n)
    if points.ndim != 2 or points.shape[1] != n:
        raise ScenarioError(
            key, f"shape {points.shape}", f"must be a list of points of {n} joint angles"
        )
    if not np.all(np.isfinite(points)):
        raise ScenarioError(key, "...", "must be finite numbers")
    return points
