"""Scenario files: a TOML file that holds a Scenario (docs/scenario.md lists the keys).

    scenario = load_scenario("scenarios/paper.toml")

Everything is checked before anything runs: a bad file raises ScenarioFileError,
whose message names the file, the key, the value and what is accepted.
"""

from __future__ import annotations

import difflib
import os
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from swerve import urdf
from swerve.diagrams.scenario import Obstacle, Scenario, obstacle_fields, region_fields
from swerve.systems.checks import ScenarioError, number
from swerve.systems.region import JointSpaceRegion

# table -> {key: Scenario field}; None as the table holds top-level keys.
SCHEMA = {
    None: {"duration": "duration"},
    "arm": {"urdf": "arm_url", "link_radius": "link_radius"},
    "obstacle": {
        "shape": "obstacle_shape",
        "center": "obstacle_center",
        "radius": "obstacle_radius",
        "size": "obstacle_size",
        "yaw": "obstacle_yaw",
    },
    "region": {
        "theta0": "theta0",
        "a": "a",
        "b": "b",
        "phi0": "phi0",
        "k": "k",
        "fit": "fit",
        "margin": "margin",
        "grid": "grid",
    },
    "control": {
        "variant": "variant",
        "vmax": "vmax",
        "gamma": "gamma",
        "kp": "kp",
        "kd": "kd",
        "period": "control_period",
        "torque_limit": "torque_limit",
        "model_scale": "model_scale",
        "governor_q": "governor_q",
        "output_map": "output_map",
    },
    "sensor": {"noise": "sensor_noise", "period": "noise_period"},
    "reference": {"times": "reference_times", "waypoints": "reference_waypoints"},
    "initial": {"theta": "initial_theta", "theta_dot": "initial_theta_dot"},
}


ARRAYS = {"obstacles": "obstacle", "regions": "region"}
"""Arrays of tables ([[obstacles]], [[regions]]): one table each, with the keys
of the single table ([obstacle], [region]) it stands for."""

REGION_KEYS = ("theta0", "a", "b", "phi0", "k")
"""The keys of a hand-given region (of [region] or each [[regions]] table)."""

MAX_OBSTACLES = 8
"""The most obstacles a scenario may hold: each costs a joint-space grid of
geometry queries, and every region a squeeze on every psi evaluation."""

MAX_FILE_BYTES = 1 << 20
"""A scenario file holds a few dozen keys; anything over 1 MiB is not one."""


class ScenarioFileError(ValueError):
    """A scenario file that cannot be used; the message starts with the file's path."""


def _unknown(key: str, allowed, where: str) -> ScenarioError:
    close = difflib.get_close_matches(key, list(allowed), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    known = ", ".join(sorted(allowed))
    return ScenarioError(f"{where}{key}", "...", f"unknown key{hint} (known keys: {known})")


def _as_tuple(value):
    if isinstance(value, list):
        return tuple(_as_tuple(v) for v in value)
    return value


def resolve_urdf(value, base_dir: Path) -> str:
    """The arm's URDF as Drake loads it: package://swerve/... or an absolute path."""
    if not isinstance(value, str) or not value:
        raise ScenarioError("arm.urdf", value, "must be a file path or a package:// URL")
    if value.startswith("package://"):
        package, _, rest = value[len("package://") :].partition("/")
        if package != urdf.PACKAGE_NAME:
            raise ScenarioError(
                "arm.urdf", value, f"unknown package {package!r}: only package://swerve/ is known"
            )
        if not os.path.isfile(os.path.join(urdf.MODELS_DIR, rest)):
            raise ScenarioError("arm.urdf", value, "no such file in package://swerve/")
        return value
    path = Path(value)
    if not path.is_absolute():
        path = base_dir / path
    if not path.is_file():
        raise ScenarioError("arm.urdf", value, f"no such file: {path}")
    return str(path.resolve())


def _array_of_tables(key: str, value) -> list[dict]:
    """The tables of [[key]], each checked against its single table's keys."""
    single = ARRAYS[key]
    allowed = SCHEMA[single] if key == "obstacles" else dict.fromkeys(REGION_KEYS)
    if not isinstance(value, list) or not value or not all(isinstance(v, dict) for v in value):
        raise ScenarioError(
            key, value, f"must be an array of tables: one [[{key}]] table per {single}"
        )
    if key == "obstacles" and len(value) > MAX_OBSTACLES:
        raise ScenarioError(
            key,
            f"{len(value)} tables",
            f"at most {MAX_OBSTACLES} obstacles are accepted (each costs a joint-space grid of "
            "geometry queries, and a squeeze in every evaluation of psi)",
        )
    tables = []
    for i, table in enumerate(value):
        for sub, sub_value in table.items():
            if sub not in allowed:
                raise _unknown(sub, allowed, f"{key}[{i}].")
            if isinstance(sub_value, dict):
                raise ScenarioError(f"{key}[{i}].{sub}", sub_value, "must be a value, not a table")
        tables.append({sub: _as_tuple(v) for sub, v in table.items()})
    return tables


def _obstacle(table: dict, key: str) -> Obstacle:
    """An Obstacle from an [obstacle] or [[obstacles]] table."""
    if table.get("shape") == "box" and "radius" in table:
        raise ScenarioError(f"{key}.radius", table["radius"], 'applies to shape = "cylinder" only')
    return Obstacle(**table)


def _region(table: dict, key: str) -> JointSpaceRegion:
    """A JointSpaceRegion from a [region] or [[regions]] table; errors name ``key``."""
    try:
        return JointSpaceRegion(**table)
    except ScenarioError as err:
        raise ScenarioError(
            err.key.replace("region.", f"{key}.", 1), err.value, err.accepted
        ) from None


def scenario_from_dict(data: dict, base_dir: Path = Path(".")) -> Scenario:
    """A Scenario from a parsed scenario file; paths resolve against base_dir.

    Raises:
        ScenarioError: an unknown key, a value of the wrong type or range.
    """
    fields, region, arrays = {}, {}, {}
    for key, value in data.items():
        if key in ARRAYS:
            if ARRAYS[key] in data:
                raise ScenarioError(
                    key,
                    "...",
                    f"give either one [{ARRAYS[key]}] table or [[{key}]] tables, not both",
                )
            arrays[key] = _array_of_tables(key, value)
        elif key in SCHEMA and key is not None:
            if not isinstance(value, dict):
                raise ScenarioError(
                    key,
                    value,
                    f"must be a table ([{key}] with keys {', '.join(sorted(SCHEMA[key]))})",
                )
            table = SCHEMA[key]
            for sub, sub_value in value.items():
                if sub not in table:
                    raise _unknown(sub, table, f"{key}.")
                if isinstance(sub_value, dict):
                    raise ScenarioError(f"{key}.{sub}", sub_value, "must be a value, not a table")
                target = region if key == "region" else fields
                target[table[sub]] = _as_tuple(sub_value)
        elif key in SCHEMA[None]:
            if isinstance(value, dict):
                raise ScenarioError(key, value, "must be a value, not a table")
            fields[SCHEMA[None][key]] = value
        elif isinstance(value, dict):
            raise _unknown(key, [k for k in SCHEMA if k] + list(ARRAYS), "")
        else:
            raise _unknown(key, list(SCHEMA[None]) + [f"[{k}]" for k in SCHEMA if k], "")
    if "arm_url" in fields:
        fields["arm_url"] = resolve_urdf(fields["arm_url"], base_dir)
    obstacle_keys = ("center", "radius", "shape", "size", "yaw")
    single = {k: fields.pop(f"obstacle_{k}") for k in obstacle_keys if f"obstacle_{k}" in fields}
    if "obstacles" in arrays:
        obstacles = [_obstacle(t, f"obstacles[{i}]") for i, t in enumerate(arrays["obstacles"])]
    else:
        obstacles = [_obstacle(single, "obstacle")]
    if "grid" in region:  # the fit's and the checks' grid
        fields["region_grid"] = region.pop("grid")
    fitting = {key: region.pop(key) for key in ("fit", "margin") if key in region}
    if fitting.get("fit", False) is not False or set(fitting) - {"fit"}:
        if "regions" in arrays:
            raise ScenarioError(
                "regions",
                "...",
                "must be absent with region.fit = true (the fit gives each obstacle component "
                "its region)",
            )
        return _fitted_scenario(fields, obstacles, region, fitting)
    if "regions" in arrays:
        regions = [_region(t, f"regions[{i}]") for i, t in enumerate(arrays["regions"])]
    elif region:
        regions = [_region(region, "region")]
    else:
        regions = None
    fields |= obstacle_fields(obstacles)
    if regions is not None:
        fields |= region_fields(regions)
    return Scenario(**fields)


def _fitted_scenario(fields: dict, obstacles, region: dict, fitting: dict) -> Scenario:
    """The scenario with its regions fitted from its geometry ([region] fit = true)."""
    from swerve.diagrams.region_fit import _NOWHERE, DEFAULT_GRID, fit_regions

    if "fit" not in fitting:
        key = sorted(set(fitting) - {"fit"})[0]
        raise ScenarioError(
            f"region.{key}",
            fitting[key],
            f"applies with region.fit = true only; add it, or drop region.{key}",
        )
    if fitting["fit"] is not True:
        raise ScenarioError(
            "region.fit", fitting["fit"], "must be true or false (true: fit S1 to the geometry)"
        )
    given = sorted(set(region) - {"k"})
    if given:
        raise ScenarioError(
            f"region.{given[0]}",
            region[given[0]],
            "must be absent with region.fit = true (the fit chooses theta0, a, b and phi0)",
        )
    margin = number("region.margin", fitting.get("margin", 0.0), low=0, low_open=False)
    grid = fields.get("region_grid", DEFAULT_GRID)
    if isinstance(grid, bool) or not isinstance(grid, int):
        raise ScenarioError("region.grid", grid, "must be a whole number")
    number("region.grid", grid)
    k = number("region.k", region["k"], low=1) if "k" in region else None
    # The variant is checked against the fitted regions, once they are known.
    fields |= obstacle_fields(obstacles)
    provisional = Scenario(**(fields | {"variant": "none"}), region=_NOWHERE)
    fits = fit_regions(provisional, grid=grid, margin=margin, k=k)
    return Scenario(**fields, **region_fields([f.region for f in fits]))


def read_toml(path, what: str = "scenario file") -> dict:
    """A TOML file's table, checked as text first (size, UTF-8, NUL bytes).

    Raises:
        ScenarioFileError: the file is missing, unreadable, not text or not TOML.
    """
    if str(path) == "":
        raise ScenarioFileError(f"an empty path; give a {what} (TOML)")
    path = Path(path)
    try:
        if path.is_file() and path.stat().st_size > MAX_FILE_BYTES:
            raise ScenarioFileError(
                f"{path}: {path.stat().st_size} bytes; a {what} is at most "
                f"{MAX_FILE_BYTES} bytes (it holds a few dozen keys)"
            )
        with open(path, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ScenarioFileError(f"{path}: no such {what}") from None
    except IsADirectoryError:
        raise ScenarioFileError(f"{path}: is a folder, not a {what}") from None
    except PermissionError:
        raise ScenarioFileError(f"{path}: cannot be read (permission denied)") from None
    except OSError as err:
        raise ScenarioFileError(f"{path}: cannot be read: {err.strerror or err}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioFileError(
            f"{path}: not UTF-8 text (byte {err.start} is {raw[err.start]:#04x}); a {what} "
            "is TOML, which is UTF-8"
        ) from None
    if "\x00" in text:
        raise ScenarioFileError(f"{path}: not a text file (it holds NUL bytes); expected TOML")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioFileError(f"{path}: not valid TOML: {err}") from None
    except RecursionError:
        raise ScenarioFileError(f"{path}: not valid TOML: nested too deeply") from None


def load_scenario(path) -> Scenario:
    """Reads and checks a scenario file.

    Raises:
        ScenarioFileError: the file is missing, not TOML, or holds a bad value.
    """
    data = read_toml(path)
    path = Path(path)
    try:
        return scenario_from_dict(data, path.parent)
    except ScenarioError as err:
        raise ScenarioFileError(f"{path}: {err}") from None
