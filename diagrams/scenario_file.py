"""Scenario files: a TOML file that holds a Scenario (docs/scenario.md lists the keys).

    scenario = load_scenario("scenarios/paper.toml")
    scenario = load_scenario("mine.toml", overrides={"control.variant": ("governed", "--variant")})

The file's tables and keys are the Scenario's dataclasses and fields
(swerve.diagrams.scenario.file_keys): nothing here lists them by hand.
Everything is checked before anything runs: a bad file raises
ScenarioFileError, whose message says where the value came from (the file, or
the command-line option that replaced the file's value), the key, the value
and what is accepted. ``python -m swerve.diagrams.scenario_file --keys`` prints
the table of keys that docs/scenario.md shows.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import os
import stat
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from swerve import urdf
from swerve.diagrams.scenario import (
    ARRAYS,
    FIT_MODES,
    MAX_OBSTACLES,
    PAPER,
    SINGLE,
    TABLES,
    Obstacle,
    Scenario,
    array_keys,
    file_keys,
)
from swerve.systems.checks import ScenarioError, format_value
from swerve.systems.ellipsoid import ELLIPSE_KEYS, PAPER_REGION, EllipsoidRegion

MAX_FILE_BYTES = 1 << 20
"""A scenario file holds a few dozen keys; anything over 1 MiB is not one."""

SHAPE_KEYS = {
    "cylinder": ("radius", "length", "axis"),
    "box": ("size", "yaw", "rpy"),
    "sphere": ("radius",),
}
"""The obstacle keys that apply to some shapes only."""

TABLE_VALUED = {"arm.welded"}
"""The keys whose value is itself a table ({joint = position})."""

ELLIPSOID_KEYS = ("L", "semi_axes", "axes")
"""The region keys that give its shape other than as the paper's ellipse (a, b, phi0)."""


class ScenarioFileError(ScenarioError):
    """A scenario file that cannot be used; the message says where the value
    came from. A ScenarioError (so the API raises one kind of error for bad
    input); ``key``, ``value`` and ``accepted`` are the refused value's, when
    it was one (``cause``), else "" and the message."""

    def __init__(self, message: str, cause: ScenarioError | None = None):
        ValueError.__init__(self, message)
        self.key, self.value, self.accepted = (
            (cause.key, cause.value, cause.accepted) if cause else ("", None, message)
        )


def _layout() -> tuple[dict[str, set[str]], dict[str, str]]:
    """(tables, arrays): each file table's keys, and each array of tables'
    single table ("obstacles" -> "obstacle"), from the Scenario's fields."""
    tables: dict[str, set[str]] = {}
    for key in file_keys().values():
        tables.setdefault(key.table, set()).add(key.name)
    arrays = {f.name: f.metadata[SINGLE] for f in dataclasses.fields(Scenario) if f.name in ARRAYS}
    return tables, arrays


def _unknown(key: str, allowed, where: str) -> ScenarioError:
    close = difflib.get_close_matches(key, list(allowed), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    known = ", ".join(sorted(allowed))
    return ScenarioError(f"{where}{key}", "...", f"unknown key{hint} (known keys: {known})")


def resolve_urdf(value, base_dir: Path) -> str:
    """The arm's URDF as Drake loads it: package://swerve/... or an absolute path."""
    if not isinstance(value, str) or not value:
        raise ScenarioError("arm.urdf", value, "must be a file path or a package:// URL")
    if value.startswith("package://"):
        from swerve.urdf import robots

        package, _, rest = value[len("package://") :].partition("/")
        folders = {urdf.PACKAGE_NAME: urdf.MODELS_DIR}
        if package == robots.EXAMPLE_ROBOT_DATA:
            folders[package] = robots.example_robot_data_dir()
            if folders[package] is None:
                raise ScenarioError("arm.urdf", value, robots.missing_robot_message(value))
        if package not in folders:
            raise ScenarioError(
                "arm.urdf",
                value,
                f"unknown package {package!r}: package://{urdf.PACKAGE_NAME}/ and, with the "
                f"robots extra, package://{robots.EXAMPLE_ROBOT_DATA}/ are known",
            )
        root = os.path.realpath(folders[package])
        target = os.path.realpath(os.path.join(root, rest))
        if os.path.commonpath([root, target]) != root:
            raise ScenarioError(
                "arm.urdf", value, f"names a file outside package://{package}/ (.. leaves it)"
            )
        if not os.path.isfile(target):
            raise ScenarioError("arm.urdf", value, f"no such file in package://{package}/")
        return value
    path = Path(value)
    if not path.is_absolute():
        path = base_dir / path
    try:
        if path.is_dir():
            raise ScenarioError("arm.urdf", value, f"{path} is a folder, not a model file")
        if not path.is_file():
            raise ScenarioError("arm.urdf", value, f"no such file: {path}")
        if not os.access(path, os.R_OK):
            raise ScenarioError("arm.urdf", value, f"{path} cannot be read (permission denied)")
        return str(path.resolve(strict=True))
    except (OSError, RuntimeError) as err:  # a loop of links, a name too long
        raise ScenarioError("arm.urdf", value, f"cannot be read: {err}") from None


def _checked_table(key: str, value, allowed) -> dict:
    """A table's values, each a value (not a table) under a known key."""
    if not isinstance(value, dict):
        raise ScenarioError(
            key, value, f"must be a table ([{key}] with keys {', '.join(sorted(allowed))})"
        )
    for sub, sub_value in value.items():
        if sub not in allowed:
            raise _unknown(sub, allowed, f"{key}.")
        if isinstance(sub_value, dict) and f"{key}.{sub}" not in TABLE_VALUED:
            raise ScenarioError(f"{key}.{sub}", sub_value, "must be a value, not a table")
    return value


def _array_of_tables(key: str, single: str, value, allowed) -> list[dict]:
    """The tables of [[key]], each checked against its single table's keys."""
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
    return [_checked_table(f"{key}[{i}]", table, allowed) for i, table in enumerate(value)]


def _split(data: dict) -> tuple[dict, dict, dict]:
    """(top, tables, arrays) of a parsed file, every key checked as known."""
    tables_keys, arrays = _layout()
    top_keys = tables_keys.pop(None)
    top, tables, lists = {}, {}, {}
    for key, value in data.items():
        if key in arrays:
            lists[key] = _array_of_tables(key, arrays[key], value, set(array_keys(key)))
        elif key in tables_keys:
            tables[key] = dict(_checked_table(key, value, tables_keys[key]))
        elif key in top_keys:
            if isinstance(value, dict):
                raise ScenarioError(key, value, "must be a value, not a table")
            top[key] = value
        elif isinstance(value, dict):
            raise _unknown(key, list(tables_keys) + list(arrays), "")
        else:
            raise _unknown(key, list(top_keys) + [f"[{k}]" for k in tables_keys], "")
    return top, tables, lists


def _obstacle(table: dict, key: str) -> Obstacle:
    """An Obstacle from an [obstacle] or [[obstacles]] table: a key that
    applies to another shape than the table's is refused."""
    shape = table.get("shape", Obstacle.shape)
    if not isinstance(shape, str) or shape not in SHAPE_KEYS:  # first: the keys depend on it
        raise ScenarioError(f"{key}.shape", shape, f"must be one of {', '.join(SHAPE_KEYS)}")
    own = SHAPE_KEYS[shape]
    for name in sorted({k for keys in SHAPE_KEYS.values() for k in keys} - set(own)):
        if name in table:
            shapes = [s for s, keys in SHAPE_KEYS.items() if name in keys]
            only = " or ".join(f'shape = "{s}"' for s in shapes)
            raise ScenarioError(f"{key}.{name}", table[name], f"applies to {only} only")
    return Obstacle(**table).check(key)


def _region(table: dict, key: str, single: str):
    """A region of [region] or [[regions]]: the paper's ellipse (theta0, a, b,
    phi0, k; the paper's values where absent) or, with L or semi_axes, an
    ellipsoid in n joints (theta0 then required); an EllipsoidRegion either
    way, the errors naming ``key`` (regions[1].k)."""
    try:
        if any(name in table for name in ELLIPSOID_KEYS):
            for name in sorted(set(ELLIPSE_KEYS) & set(table)):
                raise ScenarioError(
                    f"{single}.{name}",
                    table[name],
                    "is the paper's ellipse: give it or L/semi_axes",
                )
            if "theta0" not in table:
                raise ScenarioError(f"{single}.theta0", None, "an ellipsoid region needs theta0")
            return EllipsoidRegion(**table)
        theta0 = table.get("theta0", PAPER_REGION.theta0)
        if isinstance(theta0, list | tuple) and len(theta0) != len(PAPER_REGION.theta0):
            raise ScenarioError(
                f"{single}.theta0",
                theta0,
                f"has {len(theta0)} joints and the region gives no shape but the paper's "
                "ellipse's: give L, or semi_axes (and axes)",
            )
        return dataclasses.replace(PAPER_REGION, **table)
    except ScenarioError as err:
        raise ScenarioError(
            err.key.replace(f"{single}.", f"{key}.", 1), err.value, err.accepted
        ) from None


def _arrays(tables: dict, lists: dict, fitting: bool) -> dict:
    """The obstacles and regions, from [[obstacles]] / [[regions]] or the
    single [obstacle] / [region] table."""
    _, arrays = _layout()
    out = {}
    for name, single in arrays.items():
        own = set(array_keys(name))
        given = {k: v for k, v in tables.pop(single, {}).items() if k in own}
        if name in lists and (given or (name == "regions" and fitting)):
            raise ScenarioError(
                name, "...", f"give either one [{single}] table or [[{name}]] tables, not both"
            )
        if name == "regions" and fitting:
            continue  # the fit gives each obstacle component its region
        make = _obstacle if name == "obstacles" else functools.partial(_region, single=single)
        if name in lists:  # the errors name the tables as written: obstacles[1].radius
            out[name] = tuple(make(t, f"{name}[{i}]") for i, t in enumerate(lists[name]))
        elif given or name == "obstacles":
            out[name] = (make(given, single),)
    return out


def scenario_from_dict(data: dict, base_dir: Path = Path(".")) -> Scenario:
    """A Scenario from a parsed scenario file; paths resolve against base_dir.

    Raises:
        ScenarioError: an unknown key, a value of the wrong type or range.
    """
    top, tables, lists = _split(data)
    region = dict(tables.get("region", {}))
    fit_names = {f.name for f in dataclasses.fields(TABLES["fit"])}
    fit_values = {k: region.pop(k) for k in list(region) if k in fit_names}
    fitting = fit_values.get("fit") is True or fit_values.get("fit") in FIT_MODES
    k = None
    if fitting:
        given = sorted(set(region) - {"k"})
        if given:
            raise ScenarioError(
                f"region.{given[0]}",
                region[given[0]],
                "must be absent with region.fit (the fit chooses theta0, a, b and phi0, or L)",
            )
        k = region.pop("k", None)
    tables["region"] = region
    fields = {"fit": TABLES["fit"](**fit_values)}
    for name, cls in TABLES.items():
        if name != "fit" and name in tables:
            values = tables[name]
            if name == "arm" and "urdf" in values:
                values = values | {"urdf": resolve_urdf(values["urdf"], base_dir)}
            fields[name] = cls(**values)
    fields |= _arrays(tables, lists, fitting) | top
    if fitting:
        return _fitted_scenario(fields, k)
    _check_default_region(fields)
    return Scenario(**fields)


def _check_default_region(fields: dict) -> None:
    """A file that gives no region gets the paper's; refused, naming the
    region, where that one does not fit the file's reference."""
    if "regions" in fields or "reference" not in fields:
        return
    default = Scenario.__dataclass_fields__["regions"].default
    n = fields["reference"].num_joints
    if default and len(default[0].theta0) != n:
        raise ScenarioError(
            "region",
            "absent",
            f"the file gives no region, and the default one (the paper's) has "
            f"{len(default[0].theta0)} joints where this reference has {n}: add [region] "
            f"fit = true (fitted from the obstacles) or a region of {n} joints",
        )


def _fitted_scenario(fields: dict, k) -> Scenario:
    """The scenario with its regions fitted from its geometry ([region] fit = true)."""
    from swerve.diagrams.fitting import fit_regions
    from swerve.systems.checks import number
    from swerve.systems.ellipsoid import nowhere

    k = number("region.k", k, low=1) if k is not None else None
    # The geometry, before its regions are known (the variant is checked where it runs).
    reference = fields.get("reference", PAPER.reference)
    provisional = Scenario(**fields, regions=(nowhere(reference.num_joints),))
    settings = provisional.fit
    fits = fit_regions(
        provisional, grid=settings.grid, margin=settings.margin, k=k, mode=settings.fit
    )
    return Scenario(**fields, regions=tuple(f.region for f in fits))


def read_toml(path, what: str = "scenario file") -> dict:
    """A TOML file's table, checked as text first (a regular file, its size,
    UTF-8 with or without a byte-order mark, no NUL bytes).

    Raises:
        ScenarioFileError: the file is missing, unreadable, not text or not TOML.
    """
    if str(path) == "":
        raise ScenarioFileError(f"an empty path; give a {what} (TOML)")
    path = Path(path)
    try:
        info = path.stat()
        if stat.S_ISDIR(info.st_mode):
            raise ScenarioFileError(f"{path}: is a folder, not a {what}")
        if not stat.S_ISREG(info.st_mode):
            raise ScenarioFileError(
                f"{path}: not a regular file (a pipe, socket or device); a {what} is a file"
            )
        if info.st_size > MAX_FILE_BYTES:
            raise ScenarioFileError(
                f"{path}: {info.st_size} bytes; a {what} is at most "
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
        text = raw.decode("utf-8-sig")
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


def with_overrides(data: dict, overrides: dict) -> dict:
    """The parsed file with some keys' values replaced ("control.vmax" -> 4.0)."""
    data = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    keys = file_keys()
    for key, value in overrides.items():
        place = keys[key]
        if place.table is None:
            data[key] = value
        else:
            table = data.setdefault(place.table, {})
            if not isinstance(table, dict):
                continue  # the file's own error is reported
            if value is None:
                table.pop(place.name, None)
            else:
                table[place.name] = list(value) if isinstance(value, tuple) else value
    return data


def source_of(err: ScenarioError, path, overrides: dict) -> str:
    """Where a refused value came from: the option that set it, or the file."""
    for key, (_, option) in overrides.items():
        if err.key == key or err.key.startswith(f"{key}["):
            return f"{option} ({key})"
    return str(path) if path is not None else "the paper's scenario"


def load_scenario(path=None, overrides: dict | None = None) -> Scenario:
    """Reads and checks a scenario file (the paper's experiment for None),
    with some of its keys replaced before any check.

    Args:
        path: the scenario file, or None for the built-in paper's experiment.
        overrides: file key -> (value, where it came from, e.g. "--vmax"):
            each replaces the file's value before anything is checked, so a
            check of how values combine sees the replaced one.

    Raises:
        ScenarioFileError: the file is missing, not TOML, or holds a bad
            value; the message names where the value came from.
    """
    if path is not None and (isinstance(path, bool) or not isinstance(path, str | os.PathLike)):
        raise ScenarioError(
            "path",
            type(path).__name__,
            "must be a scenario file's path (str or os.PathLike) or None",
        )
    if overrides is not None and not isinstance(overrides, dict):
        raise ScenarioError("overrides", type(overrides).__name__, "must be a dict or None")
    overrides = overrides or {}
    keys = file_keys()
    for key in overrides:
        if key not in keys:
            raise ScenarioFileError(f"overrides: {_unknown(key, keys, '')}")
    values = {key: value for key, (value, _) in overrides.items()}
    try:
        if path is None:
            return PAPER.replace(**values)
        data = with_overrides(read_toml(path), values)
        return scenario_from_dict(data, Path(path).parent)
    except ScenarioError as err:
        raise ScenarioFileError(f"{source_of(err, path, overrides)}: {err}", err) from None


def _toml(value) -> str:
    """A default as the file writes it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    return format_value(value)


def _default(classes, name: str, instance=None) -> str:
    """A key's default: the ``instance``'s value where given (an array's
    default element: the paper's region), else the dataclass field's."""
    if instance is not None and getattr(instance, name) is not None:
        return f"`{_toml(getattr(instance, name))}`"
    for cls in classes if isinstance(classes, tuple) else (classes,):
        for f in dataclasses.fields(cls):
            if f.name == name:
                if f.default is dataclasses.MISSING:
                    return "required"
                return "absent" if f.default is None else f"`{_toml(f.default)}`"
    raise KeyError(name)


def keys_markdown() -> str:
    """The table of scenario-file keys that docs/scenario.md shows, from the
    Scenario's dataclasses: each key, its default and its docstring."""
    lines = ["| key | default | meaning |", "|---|---|---|"]
    fields = {f.name: f for f in dataclasses.fields(Scenario)}
    _, arrays = _layout()
    keys = file_keys().values()
    last = {key.field: key for key in keys}  # each field's last key
    for key in keys:
        field = fields[key.field]
        if key.table is None:
            default = f"`{_toml(field.default)}`"
            lines.append(f"| `{key.key}` | {default} | {key.doc} |")
            continue
        cls = ARRAYS.get(key.field) or TABLES[key.field]
        instance = field.default[0] if key.field in ARRAYS else None
        lines.append(
            f"| `[{key.table}] {key.name}` | {_default(cls, key.name, instance)} | {key.doc} |"
        )
        if key.field in arrays and last[key.field] is key:
            lines.append(
                f"| `[[{key.field}]]` | absent | several: one `[[{key.field}]]` table each, with "
                f"the keys of `[{arrays[key.field]}]`; give either `[{arrays[key.field]}]` or "
                f"`[[{key.field}]]`. Errors name them `{key.field}[i].key` (from 0) |"
            )
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover - the docs' generator
    if sys.argv[1:] == ["--keys"]:
        print(keys_markdown())
    else:
        print("usage: python -m swerve.diagrams.scenario_file --keys", file=sys.stderr)
        sys.exit(2)
