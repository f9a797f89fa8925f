"""The one cache folder of the region fits: fitted regions and the fits'
refusals as JSON here, and the folder of the torus fit's clearance grids
beside them (swerve.diagrams.torus_grid reads and writes those).

Swerve's cache folder is $SWERVE_CACHE_DIR where it is set, else
$XDG_CACHE_HOME/swerve, else ~/.cache/swerve; the fits are in its ``fits``
folder, the grids in ``grids``. A cached fit is keyed by the arm's model file,
the geometry, the start and the fit's settings; a fit read back is checked as a
fresh one is (the callers' concern), and a cache that cannot be written is no
error.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from swerve.diagrams.planning import geometry_key
from swerve.diagrams.scenario import Scenario
from swerve.systems.checks import ScenarioError


def cache_folder() -> Path:
    """Swerve's cache folder: $SWERVE_CACHE_DIR where it is set, else
    $XDG_CACHE_HOME/swerve, else ~/.cache/swerve."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(os.environ.get("SWERVE_CACHE_DIR") or os.path.join(base, "swerve"))


def grids_folder() -> Path:
    """The folder of the torus fit's clearance grids (swerve.diagrams.torus_grid)."""
    return cache_folder() / "grids"


FIT_CACHE_VERSION = 2
"""Part of every cached fit's key: raise it when the fit or the oracle changes."""


def fit_file_key(scenario: Scenario, *settings) -> str:
    from swerve.urdf.robots import model_path

    h = hashlib.sha256(Path(model_path(scenario.arm.urdf)).read_bytes())
    # The start matters too: the fit refuses one that collides, and k keeps it outside S2.
    start = tuple(scenario.theta_initial().tolist())
    h.update(repr((FIT_CACHE_VERSION, geometry_key(scenario), start, settings)).encode())
    return h.hexdigest()[:24]


def fit_path(key: str) -> Path:
    return cache_folder() / "fits" / f"{key}.json"


def read_cache(key: str):
    """The JSON cached under ``key`` in the fits' cache, or None where there is
    none or it is not JSON (the caller checks what it holds)."""
    try:
        return json.loads(fit_path(key).read_text())
    except (OSError, ValueError, RecursionError):
        return None


def write_cache(key: str, data) -> None:
    """Writes a fit's JSON under ``key`` in the fits' cache, whole or not at
    all; a cache that cannot be written is no error."""
    path = fit_path(key)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}")
        tmp.write_text(json.dumps(data))
        os.replace(tmp, path)
    except OSError:
        pass


def cached_or_refused(key: str, fit):
    """``fit()``, with its refusal cached under ``key`` beside the fits: a fit
    the same inputs refused is refused again at once, with the same message
    (a fit takes seconds to refuse, a read of its refusal none). Only the
    fit's own ScenarioError is kept; any other error is raised as it is."""
    data = read_cache(f"{key}-refused")
    if isinstance(data, dict) and {"key", "value", "accepted"} <= set(data):
        raise ScenarioError(str(data["key"]), data["value"], str(data["accepted"]))
    try:
        return fit()
    except ScenarioError as err:
        value = err.value.tolist() if isinstance(err.value, np.ndarray) else err.value
        try:
            json.dumps(value)
        except (TypeError, ValueError):
            value = str(value)
        write_cache(f"{key}-refused", {"key": err.key, "value": value, "accepted": err.accepted})
        raise
