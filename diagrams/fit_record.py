"""The one record type of the region fits: what every sampler of
swerve.diagrams.fitting returns for each region it fits.

A record holds the region and what bounds its k, says which sampler fitted it
(``kind``: "torus", "box" or "plane") and what it guarantees, and gives the
three views every caller uses: ``toml()`` (the scenario file's table),
``notes()`` (the comment lines `swerve fit` prints) and ``as_dict()`` (its
figures, for ``swerve fit --json``). Each sampler's record adds its own
figures (the torus grid's coverage, the box sample's bound, the plane and its
certified clearance).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

from swerve.systems.plane import guarantee


@dataclasses.dataclass(frozen=True)
class FitRecord:
    """One fitted region and what bounds its k (see the module)."""

    region: object
    k_bound: str
    kind: ClassVar[str] = ""

    @property
    def guarantee(self) -> str:
        """What the region promises: "every reference", or "references in the plane"."""
        return guarantee([self.region])

    def toml(self, table: str = "[region]") -> str:
        """The region as a scenario file's table."""
        raise NotImplementedError

    def notes(self, which: str = "") -> str:
        """The fit's figures as comment lines (`swerve fit` prints them)."""
        raise NotImplementedError

    def as_dict(self) -> dict:
        """The fit's figures (`swerve fit --json`)."""
        raise NotImplementedError
