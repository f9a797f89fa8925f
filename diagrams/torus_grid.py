"""The torus sampler's measurement: the arm posed on an N x N grid over the
joint-space torus of two joints and measured with the diagram's own
SceneGraph query (ClearanceMonitor's), one grid per obstacle.

Each grid is cached per geometry, in memory and on disk (in the grids folder
of Swerve's cache, swerve.diagrams.fit_cache), so a repeated fit does not pay
for it again; a cached grid that does not hold finite clearances of the
grid's shape is measured anew.
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

import numpy as np

from swerve.diagrams.fit_cache import grids_folder
from swerve.diagrams.scenario import REGION_GRID, Scenario
from swerve.systems.ellipsoid import nowhere

DEFAULT_GRID = REGION_GRID


_GRIDS: dict = {}


GRID_CACHE_VERSION = 2
"""Part of every cached grid's key: raise it when the clearance or the grid's
layout changes, so no grid measured by older code is read back."""


def _geometry_key(scenario: Scenario, obstacle, n: int) -> str:
    from swerve.urdf.robots import model_path

    content = Path(model_path(scenario.arm.urdf)).read_bytes()
    h = hashlib.sha256(content)
    h.update(f"v{GRID_CACHE_VERSION}".encode())
    h.update(repr((scenario.arm.link_radius, *obstacle.key(), n)).encode())
    arm = scenario.arm
    if (arm.joints, arm.welded, arm.base) != (None, None, None):
        h.update(repr(arm.key()[2:]).encode())
    return h.hexdigest()[:24]


MAX_CLEARANCE = 1e3
"""m: no clearance of an arm within the scenario's bounds reaches 1 km; a
cached grid beyond it is not one Swerve measured."""


def _read_grid(path: Path, n: int) -> np.ndarray | None:
    """A cached clearance grid: an n x n array of finite clearances in
    metres, or None for a file that does not hold one (it is measured anew
    and rewritten)."""
    try:
        clearance = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError):
        return None
    if not isinstance(clearance, np.ndarray) or clearance.shape != (n, n):
        return None
    if clearance.dtype.kind != "f" or not np.all(np.isfinite(clearance)):
        return None
    if np.abs(clearance).max() > MAX_CLEARANCE:
        return None
    return clearance.astype(float)


def obstacle_clearances(scenario: Scenario, n: int = DEFAULT_GRID) -> tuple[np.ndarray, list]:
    """(axis, [clearance]): the grid axis (cell centres (i + 1/2) 2 pi / n,
    rad, for both joints) and, per obstacle, the signed distance, m, from the
    arm at every (theta1, theta2) to that obstacle alone, shape (n, n). Each
    is cached per geometry (the arm and that obstacle)."""
    from swerve.diagrams.arm_model import check_model
    from swerve.diagrams.swerve_diagram import clearance_along, make_swerve_diagram

    check_model(scenario)  # a cached grid is no licence to skip the model's checks
    axis = (np.arange(n) + 0.5) * (2 * math.pi / n)
    grids = []
    for obstacle in scenario.obstacles:
        key = _geometry_key(scenario, obstacle, n)
        if key not in _GRIDS:
            path = grids_folder() / f"{key}.npy"
            cached = _read_grid(path, n)
            if cached is not None:
                _GRIDS[key] = cached
        if key not in _GRIDS:
            alone = scenario.replace(
                obstacles=[obstacle],
                regions=[nowhere()],
                **{"control.output_map": "polar", "control.variant": "none"},
            )
            swerve = make_swerve_diagram(alone, log_period=None)
            grid = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
            clearance = clearance_along(swerve, grid).reshape(n, n)
            _GRIDS[key] = clearance
            try:  # a cache that cannot be written is no error
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(f".{path.name}.{os.getpid()}.npy")
                np.save(tmp, clearance)
                os.replace(tmp, path)
            except OSError:
                pass
        grids.append(_GRIDS[key])
    return axis, grids


def torus_clearance(scenario: Scenario, n: int = DEFAULT_GRID) -> tuple[np.ndarray, np.ndarray]:
    """(axis, clearance): the grid axis and the signed distance from the arm
    to the nearest obstacle, m, at every (theta1, theta2), shape (n, n)
    (see obstacle_clearances)."""
    axis, grids = obstacle_clearances(scenario, n)
    return axis, np.minimum.reduce(grids)
