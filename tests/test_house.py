"""The structure the code promises its readers: the scenario shaped like its
file, command-line values in place of the file's before any check, the
controller added into a user's own diagram, one summary type, short functions
and no variant dispatched by string."""

from __future__ import annotations

import ast
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from cli_runner import swerve

from swerve.cli import _build_parser, scenario_overrides
from swerve.diagrams import PAPER, add_swerve_controller, simulate
from swerve.diagrams.scenario import Control, Scenario, file_keys
from swerve.diagrams.scenario_file import ScenarioFileError, load_scenario
from swerve.diagrams.summary import Summary
from swerve.systems.checks import ScenarioError

REPO = Path(__file__).resolve().parent.parent
PACKAGE_DIRS = ("cli", "cli/commands", "diagrams", "systems", "analysis")


def _two_cylinders(tmp_path: Path, variant: str) -> Path:
    """scenarios/two_obstacles.toml with the file's variant set to ``variant``."""
    text = (REPO / "scenarios" / "two_obstacles.toml").read_text()
    path = tmp_path / "mine.toml"
    path.write_text(text.replace('variant = "governed"', f'variant = "{variant}"', 1))
    return path


def test_the_command_line_variant_replaces_the_files_before_its_check(tmp_path):
    # The paper's file says "full", which cannot run two regions; the command
    # line asks for governed, which can: the run goes through and avoids both.
    path = _two_cylinders(tmp_path, "full")
    done = swerve("simulate", "--scenario", str(path), "--variant", "governed", "--json")
    assert done.returncode == 0, done.stderr
    summary = Summary(**json.loads(done.stdout))
    assert summary.variant == "governed" and not summary.collided
    assert summary.min_clearance_m > 0 and summary.rate_violation == 0
    # Without the option, the file's own variant is refused, naming the file's key.
    done = swerve("simulate", "--scenario", str(path), "--duration", "0.2")
    assert done.returncode == 2
    assert "mine.toml: control.variant = 'full'" in done.stderr
    assert "Traceback" not in done.stderr


# For each scenario-file key that an option can replace: the file's value and
# the option's, both accepted, and different.
VALUES = {
    "control.variant": ("none", ["governed"]),
    "control.vmax": (4.0, ["3.0"]),
    "control.gamma": ([8.0, 4.0], ["6.0", "3.0"]),
    "duration": (3.0, ["2.0"]),
    "control.period": (0.002, ["0.001"]),
    "region.grid": (300, ["200"]),
    "region.margin": (0.01, ["0.02"]),
}

# Options whose values are not one scenario value but the axes of a sweep (one
# run per value: they replace the file's value in each run by construction),
# and the sweep's --grid, a file of those axes (not region.grid).
SWEEP_AXES = {("sweep", "vmax"), ("sweep", "variants"), ("sweep", "grid")}


def _subparsers():
    parser = _build_parser()
    (action,) = [a for a in parser._actions if a.dest == "command"]
    return action.choices


def _file_with(tmp_path: Path, key: str, value) -> Path:
    """scenarios/paper.toml with one key set."""
    import tomllib

    from swerve.analysis.scenes import toml_text

    data = tomllib.loads((REPO / "scenarios" / "paper.toml").read_text())
    table, _, name = key.rpartition(".")
    if table:
        data.setdefault(table, {})[name] = value
    else:
        data[name] = value
    path = tmp_path / f"{key.replace('.', '_')}.toml"
    path.write_text(toml_text(data))
    assert load_scenario(path), "the file itself loads"
    return path


def _value(scenario: Scenario, key: str):
    place = file_keys()[key]
    holder = getattr(scenario, place.field)
    return holder if place.table is None else getattr(holder, place.name)


def test_every_option_that_names_a_scenario_key_replaces_the_files_value(tmp_path):
    walked = 0
    for command, parser in _subparsers().items():
        if "scenario" not in {a.dest for a in parser._actions}:
            continue  # reads no scenario file (limits, scenes, bench: their own problems)
        registered = parser.get_default("scenario_keys") or {}
        known_leaves = {k.rsplit(".", 1)[-1] for k in file_keys()}
        for action in parser._actions:
            leaf = action.dest.replace("control_", "")
            if leaf in known_leaves and (command, action.dest) not in SWEEP_AXES:
                assert action.dest in registered, (
                    f"swerve {command} {action.option_strings}: names a scenario key but does "
                    "not replace the file's value"
                )
        for dest, (key, flag) in registered.items():
            file_value, option_value = VALUES[key]
            path = _file_with(tmp_path, key, file_value)
            args = parser.parse_args(["--scenario", str(path), flag, *option_value])
            scenario = load_scenario(path, scenario_overrides(args))
            given = getattr(args, dest)
            assert _value(scenario, key) == (tuple(given) if isinstance(given, list) else given)
            assert _value(scenario, key) != _value(load_scenario(path), key), (command, flag)
            walked += 1
    assert walked >= 15  # simulate, paper, graph: 4-5 each; fit: 2


def test_a_refused_option_value_names_the_option_not_the_file(tmp_path):
    path = _two_cylinders(tmp_path, "governed")
    with pytest.raises(ScenarioFileError, match=r"--vmax \(control.vmax\): control.vmax = -1"):
        load_scenario(path, {"control.vmax": (-1.0, "--vmax")})
    with pytest.raises(ScenarioFileError, match=r"mine.toml: control.variant = 'fulll'"):
        load_scenario(_two_cylinders(tmp_path, "fulll"))
    done = swerve("simulate", "--scenario", str(path), "--variant", "full")
    assert done.returncode == 2
    assert "--variant (control.variant): control.variant = 'full'" in done.stderr


def test_fit_takes_the_files_grid_and_margin_unless_given(tmp_path):
    path = _file_with(tmp_path, "region.grid", 120)
    done = swerve("fit", "--scenario", str(path), "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["grid"] == 120
    done = swerve("fit", "--scenario", str(path), "--grid", "100", "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["grid"] == 100


def test_replace_takes_fields_and_file_keys_and_none_is_a_value():
    limited = PAPER.replace(**{"control.torque_limit": 60.0})
    assert limited.torque_limits() == (60.0, 60.0)
    assert limited.replace(**{"control.torque_limit": None}).torque_limits() is None
    assert PAPER.replace(control=Control(vmax=4.0)).control.vmax == 4.0
    assert PAPER.replace(**{"region.k": 1.5}).regions[0].k == 1.5
    with pytest.raises(ScenarioError, match="did you mean 'control.vmax'"):
        PAPER.replace(vmax=4.0)


@pytest.mark.parametrize(
    "change, key",
    [
        ({"obstacles": []}, "obstacles"),
        ({"obstacles": "x"}, "obstacles"),
        ({"obstacles": ["x"]}, r"obstacles\[0\]"),
        ({"control": 5}, "control"),
    ],
)
def test_a_bad_table_is_refused_by_name(change, key):
    with pytest.raises(ScenarioError, match=key):
        PAPER.replace(**change)


def test_the_scenario_has_one_spelling_per_obstacle_and_region():
    fields = {f.name for f in dataclasses.fields(Scenario)}
    assert fields == {
        "arm",
        "obstacles",
        "regions",
        "fit",
        "control",
        "sensor",
        "reference",
        "initial",
        "duration",
    }
    assert not any(name.startswith(("obstacle_", "more_")) for name in fields)


def test_swerves_controller_runs_around_the_users_own_plant():
    """The README's example: the user's builder, plant and connections; the
    run matches simulate's to integration accuracy."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from swerve.urdf import add_package

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    parser = Parser(plant)
    add_package(parser.package_map())
    parser.AddModelsFromUrl(PAPER.arm.urdf)
    plant.Finalize()
    controller = add_swerve_controller(builder, plant, scene_graph, PAPER, "governed")
    assert controller.geometry_query is None and controller.spec.governed
    builder.Connect(plant.get_state_output_port(), controller.estimated_state)
    builder.Connect(controller.actuation, plant.get_actuation_input_port())
    log = LogVectorOutput(plant.get_state_output_port(), builder)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), [0.0, 0.1])
    simulator.AdvanceTo(6.0)
    rates = log.FindLog(context).data()[2:]
    reference = simulate(PAPER, variant="governed").summary
    assert np.abs(rates).max(axis=1) == pytest.approx(reference.max_joint_rate, abs=0.02)
    assert np.abs(rates).max() < PAPER.control.vmax


def test_a_baseline_around_the_users_plant_needs_the_geometry_query():
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from swerve.diagrams.scene import add_plant_and_scene

    builder = DiagramBuilder()
    scene = add_plant_and_scene(builder, PAPER)
    controller = add_swerve_controller(builder, scene.plant, scene.scene_graph, PAPER, "cbf_qp")
    assert controller.geometry_query is not None
    assert set(controller.blocks) == {"reference", "clock", "controller"}  # nothing unused
    unfinalized_builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(unfinalized_builder, time_step=0.0)
    with pytest.raises(ScenarioError, match="finalized"):
        add_swerve_controller(unfinalized_builder, plant, scene_graph, PAPER)


def test_the_summary_json_table_and_docs_come_from_one_type():
    summary = simulate(PAPER, variant="full", duration=0.5).summary
    fields = dataclasses.fields(Summary)
    assert all(f.metadata["doc"] for f in fields)
    # The printed table: one line per labelled field, in the field's unit.
    labelled = [f for f in fields if f.metadata["label"]]
    lines = summary.table().splitlines()
    assert len(lines) == len(labelled)
    assert lines[4].startswith("rate above V_max (rad/s)")
    # The command line's --json help names every key, and its JSON is the type's.
    done = swerve("simulate", "--help")
    help_text = " ".join(done.stdout.split())
    assert all(f.name in help_text for f in fields), help_text
    done = swerve("simulate", "--duration", "0.5", "--json")
    assert Summary(**json.loads(done.stdout)).max_joint_rate == summary.max_joint_rate


def _functions():
    for folder in PACKAGE_DIRS:
        for path in sorted((REPO / folder).glob("*.py")):
            tree = ast.parse(path.read_text())
            for node in ast.walk(tree):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    yield path, node, tree


def test_no_function_in_the_package_is_longer_than_60_lines():
    long = [
        f"{path.relative_to(REPO)}:{node.lineno} {node.name} ({node.end_lineno - node.lineno + 1})"
        for path, node, _ in _functions()
        if node.end_lineno - node.lineno + 1 > 60
    ]
    assert not long, long


def test_no_variant_is_dispatched_by_comparing_strings_outside_the_variant_table():
    from swerve.diagrams.variants import METHODS

    names = set(METHODS)
    found = []
    for folder in PACKAGE_DIRS:
        for path in sorted((REPO / folder).glob("*.py")):
            if path.name == "variants.py":
                continue
            for node in ast.walk(ast.parse(path.read_text())):
                if not isinstance(node, ast.Compare):
                    continue
                for side in [node.left, *node.comparators]:
                    values = [side] + (list(side.elts) if isinstance(side, ast.Tuple) else [])
                    for value in values:
                        if isinstance(value, ast.Constant) and value.value in names:
                            found.append(f"{path.relative_to(REPO)}:{node.lineno}")
    assert not found, found


PACKAGE_NAMES = {
    "cli": "swerve",
    "cli/commands": "swerve.commands",
    "diagrams": "swerve.diagrams",
    "systems": "swerve.systems",
    "analysis": "swerve.analysis",
    "urdf": "swerve.urdf",
}


def _modules() -> dict:
    """swerve's module names -> their files."""
    out = {}
    for folder, package in PACKAGE_NAMES.items():
        for path in sorted((REPO / folder).glob("*.py")):
            out[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
    return out


def _imported(name: str, path: Path, modules: dict) -> set:
    """The swerve modules a module imports anywhere in it (inside functions
    too: an import deferred to a call is a dependency all the same)."""
    package = name if path.stem == "__init__" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name in modules}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            for alias in node.names:
                if f"{base}.{alias.name}" in modules:
                    out.add(f"{base}.{alias.name}")
                elif base in modules:
                    out.add(base)
    out.discard(name)
    return out


def _cycles(graph: dict) -> list:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_module_imports_one_that_imports_it_back():
    modules = _modules()
    graph = {name: _imported(name, path, modules) for name, path in modules.items()}
    assert "swerve.diagrams.planning" in graph["swerve.diagrams.plane_fit"]  # the finder reads
    assert not _cycles(graph), _cycles(graph)


def test_no_module_in_the_package_is_longer_than_500_lines():
    long = [
        f"{path.relative_to(REPO)} ({len(path.read_text().splitlines())})"
        for path in _modules().values()
        if len(path.read_text().splitlines()) >= 500
    ]
    assert not long, long


def test_every_sampler_returns_the_one_fit_record():
    from swerve.diagrams.fit_record import FitRecord
    from swerve.diagrams.joint_fit import JointRegionFit
    from swerve.diagrams.plane_fit import PlaneRegionFit
    from swerve.diagrams.region_fit import RegionFit

    records = (RegionFit, JointRegionFit, PlaneRegionFit)
    assert all(issubclass(r, FitRecord) for r in records)
    assert [r.kind for r in records] == ["torus", "box", "plane"]
    for record in records:  # each gives every view of the record itself
        assert all(
            getattr(record, view) is not getattr(FitRecord, view)
            for view in ("toml", "notes", "as_dict")
        )


JOINT_COUNT_NAMES = {"num_joints", "n_joints"}

_CACHE_SIZE = "a cache's size, not a joint count"
_FEW_POINTS = "too few points to fit or refine, not a joint count"
_INPUT_SHAPE = "the shape of an input that is a pair by definition"
_KERNEL = "a 2 x 2 kernel, chosen by the shape of what it is given"
_DOMAIN = "a strategy stating its own domain, by name"
JOINT_COUNT_ALLOWED = {
    ("diagrams/arm_model.py", "load_model"): _CACHE_SIZE,
    ("diagrams/box_coverage.py", "joint_coverage"): _CACHE_SIZE,
    ("diagrams/planning.py", "planning"): _CACHE_SIZE,
    ("diagrams/run_figures.py", "reference_min_clearance"): _CACHE_SIZE,
    ("diagrams/region_fit.py", "fit_ellipses"): _FEW_POINTS,
    ("diagrams/run_figures.py", "refined_min_clearance"): _FEW_POINTS,
    ("systems/fit.py", "fit_ellipse"): _FEW_POINTS,
    (
        "diagrams/scenario_parts.py",
        "Obstacle.position",
    ): "an obstacle's centre: (x, y) or (x, y, z)",
    ("diagrams/scenario_parts.py", "Obstacle.is_planar"): "a box's size: (x, y) or (x, y, z)",
    ("diagrams/scenario_parts.py", "_point"): "a point: (x, y) or (x, y, z)",
    ("systems/checks.py", "pair"): _INPUT_SHAPE,
    ("systems/time_scaling.py", "FeedbackTimeScalingTerms.__init__"): (
        "gamma: the paper's two gains"
    ),
    ("analysis/sweep.py", "reference_scenario"): "a reference's times: held, then moved",
    ("analysis/output_checks.py", "check_name_lengths"): "a file name's length",
    ("analysis/output_checks.py", "check_report_folder"): "a folder's listing",
    ("analysis/plots.py", "_feedback_scales"): "a label abbreviated past four names",
    ("diagrams/swerve_diagram.py", "arm_reach"): "a planar arm's reach in closed form over theta2",
    ("systems/control.py", "linearized_acceleration"): _KERNEL,
    ("systems/scaling.py", "governed_wire_terms"): _KERNEL,
    ("systems/ellipsoid.py", "_ellipse_of"): "a region is the paper's ellipse where L is 2 x 2",
    ("diagrams/region_fit.py", "torus_fit_applies"): _DOMAIN + ": the torus grid's",
    ("systems/plane.py", "is_plane_region"): _DOMAIN + ": a plane region is of rank 2",
    ("analysis/arm_figures.py", "has_plane"): _DOMAIN + ": a plane needs two joints",
    ("analysis/arm_figures.py", "principal_plane"): _DOMAIN + ": a plane, and its axes",
    ("analysis/arm_figures.py", "reference_plane"): _DOMAIN + ": a plane needs two directions",
}
"""Every comparison of a length or a joint count with a whole number of 2 or
more (or with a *_JOINTS or *_RANK domain), and why it is not a branch of
the method on the number of joints. The 2 x 2 kernels of psi itself choose
by the regions' shape (composition.Transform, region.ellipse) and compare no
count; the polar map states its domain as its coordinates
(PolarMap.applies). A new comparison needs an entry here, with its reason."""


def _joint_count(node, counted: set) -> bool:
    """Whether an expression may be a joint count: num_joints, a length, a
    plant's or joint's num_positions, an array's shape, or a name assigned
    from one of these."""
    if isinstance(node, ast.Name):
        return node.id in JOINT_COUNT_NAMES or node.id in counted
    if isinstance(node, ast.Attribute):
        return node.attr in JOINT_COUNT_NAMES or node.attr == "shape"
    if isinstance(node, ast.IfExp):
        return _joint_count(node.body, counted) or _joint_count(node.orelse, counted)
    if isinstance(node, ast.NamedExpr):
        return _joint_count(node.value, counted)
    if isinstance(node, ast.Call):
        name = getattr(node.func, "id", None) or getattr(node.func, "attr", None)
        return name in ("len", "num_positions", "num_velocities", "_num_joints")
    if isinstance(node, ast.Subscript):
        return isinstance(node.value, ast.Attribute) and node.value.attr == "shape"
    return False


def _a_number(node) -> bool:
    """A whole number of 2 or more, a collection holding one, or a domain
    constant (*_JOINTS, *_RANK)."""
    if isinstance(node, ast.Constant):
        return type(node.value) is int and node.value >= 2
    if isinstance(node, ast.Tuple | ast.List | ast.Set):
        return any(_a_number(e) for e in node.elts)
    name = getattr(node, "id", None) or getattr(node, "attr", None) or ""
    return isinstance(node, ast.Name | ast.Attribute) and name.endswith(("_JOINTS", "_RANK"))


def _counted_names(scope, counted: set) -> set:
    """The names a scope assigns from a joint count (=, :=, annotated, +=)."""
    counted = set(counted)
    for node in ast.walk(scope):
        if isinstance(node, ast.Assign):
            pairs = [(t, node.value) for t in node.targets]
        elif isinstance(node, ast.AnnAssign | ast.AugAssign | ast.NamedExpr):
            pairs = [(node.target, node.value)] if node.value is not None else []
        else:
            continue
        for target, value in list(pairs):
            if isinstance(target, ast.Tuple) and isinstance(value, ast.Tuple):
                pairs += list(zip(target.elts, value.elts, strict=False))
        for target, value in pairs:
            if isinstance(target, ast.Name) and _joint_count(value, counted):
                counted.add(target.id)
    return counted


def _joint_count_branches(tree) -> list[tuple[int, str, str]]:
    """(line, function, comparison) of every comparison of a possible joint
    count with a number (_a_number), and every match on one."""
    found = []

    def visit(node, where, counted):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef | ast.Module):
            where = where if isinstance(node, ast.Module) else [*where, node.name]
            counted = _counted_names(node, counted)
        if isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            if any(_a_number(s) for s in sides) and any(_joint_count(s, counted) for s in sides):
                found.append((node.lineno, ".".join(where), ast.unparse(node)))
        if isinstance(node, ast.Match) and _joint_count(node.subject, counted):
            found.append((node.lineno, ".".join(where), f"match {ast.unparse(node.subject)}"))
        for child in ast.iter_child_nodes(node):
            visit(child, where, counted)

    visit(tree, [], set())
    return found


def test_the_joint_count_finder_finds_a_branch():
    planted = ast.parse(
        "def f(scenario, plant, arm, q):\n"
        "    if scenario.num_joints == 2:\n        pass\n"
        "    n = plant.num_positions(arm)\n"
        "    x = 1 if n != 2 else 0\n"
        "    if scenario.num_joints in (2, 3):\n        pass\n"
        "    if len(q) == 2 or q.shape == (2, 2) or plant.num_positions() == 2:\n        pass\n"
        "    if (m := len(q)) > TWO_JOINTS:\n        pass\n"
        "    match scenario.num_joints:\n        case 2:\n            pass\n"
        "    return plant.num_positions() > 0\n"
    )
    lines = sorted({line for line, _, _ in _joint_count_branches(planted)})
    assert lines == [2, 5, 6, 8, 10, 12]


def test_no_branch_on_the_joint_count_outside_the_kernels():
    found = []
    for folder in PACKAGE_DIRS:
        for path in sorted((REPO / folder).glob("*.py")):
            module = str(path.relative_to(REPO))
            for line, where, text in _joint_count_branches(ast.parse(path.read_text())):
                if (module, where) not in JOINT_COUNT_ALLOWED:
                    found.append(f"{module}:{line} {where}: {text}")
    assert not found, found
