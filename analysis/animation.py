"""The report's animation: the featured run replayed in Meshcat and saved as a
self-contained HTML file, the obstacles' padded regions drawn, the camera
from above for an arm that moves in a plane, in 3-D otherwise.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from swerve.diagrams.scenario import Scenario
from swerve.diagrams.scene import link_radius
from swerve.diagrams.swerve_diagram import make_swerve_diagram


def draw_padded_regions(meshcat, scenario: Scenario) -> list[str]:
    """Draws each obstacle's padded region (34) in Meshcat, an outline on top
    of the obstacles (z = 0.5 m); returns the paths."""
    from pydrake.geometry import Rgba

    from swerve.analysis.plots import obstacle_outline

    paths = []
    for i, obstacle in enumerate(scenario.obstacles):
        ring = obstacle_outline(obstacle, link_radius(scenario), n=180)
        paths.append(f"padded_region/{i}")
        meshcat.SetLine(
            paths[-1],
            np.vstack([ring.T, np.full(len(ring), 0.5)]),
            line_width=2.0,
            rgba=Rgba(0.2, 0.2, 0.2, 1.0),
        )
    return paths


def _moves_in_plane(scenario: Scenario, swerve, samples: int = 49) -> bool:
    """Whether the arm's links stay in the plane z = 0 along the reference
    (sampled) and every obstacle is a vertical prism on it: then the replay
    is seen from above, with the padded regions (34) in the plane."""
    from swerve.analysis.plots import link_segments_3d

    if not all(obstacle.is_planar for obstacle in scenario.obstacles):
        return False
    path = scenario.path()
    poses = [path.value(t) for t in np.linspace(0.0, path.end_time, samples)]
    return bool(np.all(np.abs(link_segments_3d(swerve, poses)[..., 2]) < 1e-9))


def _view_from_above(meshcat, scenario: Scenario, swerve) -> None:
    """Looks down on the arm's plane (+x right, +y up), framing the arm's
    reach and the padded obstacles, read from the model; draws the padded
    regions (34)."""
    from pydrake.math import RigidTransform, RotationMatrix

    from swerve.analysis.plots import padded_outlines
    from swerve.diagrams.swerve_diagram import arm_reach

    reach = arm_reach(swerve)
    outline = padded_outlines(scenario)
    draw_padded_regions(meshcat, scenario)
    lo = np.minimum(outline.min(axis=0), -reach) - 0.05
    hi = np.maximum(outline.max(axis=0), reach) + 0.05
    meshcat.Set2dRenderMode(
        X_WC=RigidTransform(RotationMatrix.MakeXRotation(-np.pi / 2), [0.0, 0.0, 2.0]),
        xmin=float(lo[0]),
        xmax=float(hi[0]),
        ymin=float(lo[1]),
        ymax=float(hi[1]),
    )


def _view_in_3d(meshcat, scenario: Scenario, swerve) -> None:
    """An oblique camera on an arm that leaves the plane: from the front
    right, above, aimed between the base and the obstacles."""
    from swerve.diagrams.swerve_diagram import arm_reach

    reach = arm_reach(swerve)
    target = 0.5 * np.mean([obstacle.position for obstacle in scenario.obstacles], axis=0)
    camera = target + reach * np.array([1.2, -1.8, 1.2])
    meshcat.SetCameraPose(camera_in_world=camera, target_in_world=target)


def write_animation(path: Path, scenario: Scenario, run, variant: str = "full") -> Path:
    """Replays ``run`` (the SimulationResult of ``variant``) in Meshcat and
    saves it as one offline HTML file: the arm and every obstacle; an arm in
    the plane z = 0 (the paper's) seen from above, each obstacle's padded
    region (34) a dashed outline in the plane; an arm that leaves the plane
    in 3-D, from an oblique camera. The run's own logged poses are replayed,
    so the animation is the run itself, not a second simulation of it."""
    from pydrake.geometry import StartMeshcat

    # Drake logs "Meshcat listening for connections at ..." at INFO: a server
    # nobody connects to (the replay is saved as a file), so not in the progress.
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.WARNING)
    try:
        meshcat = StartMeshcat()
    finally:
        drake_log.setLevel(level)
    try:
        swerve = make_swerve_diagram(scenario, variant=variant, meshcat=meshcat, log_period=None)
        if scenario.polar or _moves_in_plane(scenario, swerve):
            _view_from_above(meshcat, scenario, swerve)
        else:
            _view_in_3d(meshcat, scenario, swerve)
        _replay(swerve, run.traces["t"], run.traces["theta"])
        path.write_text(meshcat.StaticHtml())
    finally:
        del meshcat
    return path


def _replay(swerve, times, thetas) -> None:
    """Records the arm posed at each logged time in the diagram's Meshcat
    visualizers, and publishes the recording."""
    context = swerve.diagram.CreateDefaultContext()
    plant_context = swerve.plant.GetMyMutableContextFromRoot(context)
    for visualizer in swerve.visualizers:
        visualizer.StartRecording()
    for t, theta in zip(times, thetas, strict=True):
        context.SetTime(float(t))
        swerve.plant.SetPositions(plant_context, swerve.arm, theta)
        for visualizer in swerve.visualizers:
            visualizer.ForcedPublish(visualizer.GetMyContextFromRoot(context))
    for visualizer in swerve.visualizers:
        visualizer.StopRecording()
        visualizer.PublishRecording()
