"""Robot models from the optional collection ``example-robot-data`` (PyPI).

The collection is a cmeel wheel: it installs no Python module, only data
files under ``<site-packages>/cmeel.prefix/share/example-robot-data/``, whose
model files name their meshes ``package://example-robot-data/robots/...``.
This module finds that folder from the installed distribution's metadata
(nothing heavy is imported) and registers it with a Drake PackageMap, so that
e.g. :data:`PANDA_URL` resolves::

    parser = Parser(plant)
    if not add_robot_packages(parser.package_map()):
        raise RuntimeError(missing_robot_message(PANDA_URL))
    parser.AddModelsFromUrl(PANDA_URL)

Install it with ``pip install "swerve[robots]"`` or ``pip install
example-robot-data`` (about 130 MB to download, 410 MB installed).
"""

from __future__ import annotations

import importlib.metadata
import os
import sysconfig
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pydrake.multibody.parsing import PackageMap

EXAMPLE_ROBOT_DATA = "example-robot-data"
"""The collection's PyPI distribution, and the package name its files use."""

ROBOTS_EXTRA = "robots"
"""Swerve's optional-dependency extra that installs the collection."""

PANDA_URL = f"package://{EXAMPLE_ROBOT_DATA}/robots/panda_description/urdf/panda_collision.urdf"
"""The Franka Panda (arm, hand and fingers) with collision geometry made of
spheres and cylinders, reachable once add_robot_packages has run."""

_SHARE = f"cmeel.prefix/share/{EXAMPLE_ROBOT_DATA}"

# package:// names other than the collection's own that its model files use,
# with their folders inside the collection.
_OTHER_PACKAGES = {"b1_description": "robots/b1_description"}


def example_robot_data_dir() -> str | None:
    """Finds the installed collection.

    Returns:
        The absolute path of the collection's root folder (the one holding
        ``robots/``), or None when the collection is not installed.
    """
    candidates = []
    try:
        dist = importlib.metadata.distribution(EXAMPLE_ROBOT_DATA)
    except importlib.metadata.PackageNotFoundError:
        pass
    else:
        candidates.append(str(dist.locate_file(_SHARE)))
    for key in ("purelib", "platlib"):
        candidates.append(os.path.join(sysconfig.get_paths()[key], _SHARE))
    for folder in candidates:
        if os.path.isdir(os.path.join(folder, "robots")):
            return os.path.abspath(folder)
    return None


def add_robot_packages(package_map: PackageMap) -> bool:
    """Registers the packages that the collection's model files refer to.

    Each name is added only when the collection is installed and the map
    does not hold it yet.

    Args:
        package_map: the Drake PackageMap to add to (e.g. a Parser's).

    Returns:
        Whether the collection is installed (and so its packages registered).
    """
    root = example_robot_data_dir()
    if root is None:
        return False
    packages = {EXAMPLE_ROBOT_DATA: root}
    packages.update({name: os.path.join(root, sub) for name, sub in _OTHER_PACKAGES.items()})
    for name, folder in packages.items():
        if not package_map.Contains(name) and os.path.isdir(folder):
            package_map.Add(name, folder)
    return True


def missing_robot_message(url: str) -> str:
    """The message for a model of the collection that cannot be loaded.

    Args:
        url: the model's package:// URL.

    Returns:
        A sentence naming the model and how to install the collection.
    """
    return (
        f"the model {url} needs the optional robot collection {EXAMPLE_ROBOT_DATA!r}, "
        f'which is not installed: install it with pip install "swerve[{ROBOTS_EXTRA}]" '
        f"(or pip install {EXAMPLE_ROBOT_DATA})"
    )


def model_path(url: str) -> str:
    """The file of a model URL: package://swerve/..., package://example-robot-data/...
    (when installed), or a path as it is."""
    from swerve import urdf

    if not url.startswith("package://"):
        return url
    package, _, rest = url[len("package://") :].partition("/")
    if package == urdf.PACKAGE_NAME:
        return os.path.join(urdf.MODELS_DIR, rest)
    root = example_robot_data_dir() if package == EXAMPLE_ROBOT_DATA else None
    if root is None:
        raise FileNotFoundError(missing_robot_message(url))
    return os.path.join(root, rest)
