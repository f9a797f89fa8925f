"""The controllers a Swerve diagram can run, as data: one frozen VariantSpec each.

The diagram factory, the runner and the summary read what a variant does from
its spec (which blocks it builds, which ports it connects, which figures it
reports), so a variant is one row of ``CONTROLLERS``, not a branch in every stage.
"""

from __future__ import annotations

import dataclasses

from swerve.systems.checks import ScenarioError
from swerve.systems.composition import OUTPUT_MAPS, PolarMap


@dataclasses.dataclass(frozen=True)
class VariantSpec:
    """What one controller is made of.

    Attributes:
        name: its name, as ``--variant`` and ``control.variant`` take it.
        help: one line for the command line's help and the docs.
        eta: the reference runs on the feedforward time scaling eta's clock
            (16)-(19), s = max(1, V / V_max); otherwise tau = t.
        paper_scales: the paper's feedback time scales s1, s2 of (28)-(32);
            defined for one region with the polar output map only.
        governed: the rate-governed feedback time scale (docs/governed.md),
            with its coupled reference clock and the PD's acceleration
            feedforward.
        baseline: the BaselineController method of a baseline (computed
            torque on theta_r, without psi or time scaling), or None for
            Swerve's own controller (psi, PD and the linearizing torque).
        diffik: the baseline tracks the joint reference that Drake's
            differential IK makes of theta_r (swerve.systems.diffik), not
            theta_r itself.
        paper: one of the paper's three variants (Section 4.3).
    """

    name: str
    help: str
    eta: bool = False
    paper_scales: bool = False
    governed: bool = False
    baseline: str | None = None
    diffik: bool = False
    paper: bool = False

    @property
    def any_psi(self) -> bool:
        """Runs any psi = P o D (several regions, the identity output map):
        everything but the paper's feedback scales."""
        return not self.paper_scales


CONTROLLERS = {
    spec.name: spec
    for spec in (
        VariantSpec("none", "no time scaling", paper=True),
        VariantSpec("feedforward", "the reference's time scaling eta only", eta=True, paper=True),
        VariantSpec(
            "full",
            "eta and the paper's feedback time scales s1, s2",
            eta=True,
            paper_scales=True,
            paper=True,
        ),
        VariantSpec(
            "governed",
            "eta and a feedback time scale that keeps every joint rate under V_max",
            eta=True,
            governed=True,
        ),
        VariantSpec(
            "tracking", "baseline: computed-torque tracking of theta_r", baseline="tracking"
        ),
        VariantSpec(
            "potential_field",
            "baseline: tracking with Khatib's potential field",
            baseline="potential_field",
        ),
        VariantSpec(
            "cbf_qp", "baseline: tracking through a CBF-QP safety filter", baseline="cbf_qp"
        ),
        VariantSpec(
            "diffik",
            "baseline: Drake's differential IK (the tip along the reference, its collision and "
            "V_max constraints), tracked by computed torque",
            baseline="tracking",
            diffik=True,
        ),
    )
}
"""Every controller by name: Swerve's four, then the baselines."""

METHODS = tuple(CONTROLLERS)
"""Everything ``--variant`` (and ``swerve bench --methods``) takes."""

VARIANTS = tuple(name for name, spec in CONTROLLERS.items() if spec.baseline is None)
"""Swerve's own controllers: the paper's three and ``governed``."""

BASELINES = tuple(name for name, spec in CONTROLLERS.items() if spec.baseline is not None)
"""The baselines to compare with (docs/baselines.md)."""

PAPER_VARIANTS = tuple(name for name, spec in CONTROLLERS.items() if spec.paper)
"""The paper's three variants (Section 4.3), which its figures compare."""

ANY_PSI_VARIANTS = tuple(name for name in VARIANTS if CONTROLLERS[name].any_psi)
"""Swerve's variants that run any psi = P o D: eta needs only psi^-1, the
governed scale only J and h (docs/reading.md, section 9)."""

ANY_ARM_METHODS = tuple(name for name in METHODS if CONTROLLERS[name].any_psi or name in BASELINES)
"""The methods that run an arm of any number of joints: Swerve's variants
that need only psi^-1, J and h, and every baseline (docs/reading.md,
section 11); full's polar map and feedback scales are two-dimensional."""


def _polar_map_applies(arm) -> bool:
    """Whether psi's polar output map applies to ``arm`` (a Scenario, whose
    reference's joints are its arm's, or None for the paper's arm): the
    polar map says (PolarMap.applies)."""
    return arm is None or PolarMap.applies(arm.num_joints)


def methods_for(arm) -> tuple[str, ...]:
    """The methods an arm runs, whatever its obstacles and regions, for
    ``arm`` a Scenario (its arm) or None (the paper's arm): every one (METHODS)
    on an arm of two joints; on any other, ANY_ARM_METHODS, for full's
    feedback time scales (28)-(32) and the polar output map they need are
    defined in the plane of two joints (docs/reading.md, section 11). What a
    scenario's own regions allow as well is diagrams.scenario.supported_variants."""
    return METHODS if _polar_map_applies(arm) else ANY_ARM_METHODS


def output_maps_for(arm) -> tuple[str, ...]:
    """psi's output maps P an arm runs, its default first, for ``arm`` as in
    methods_for: polar and identity (OUTPUT_MAPS) on an arm of two joints;
    identity alone on any other, for the polar map psi0 (the angle and the
    radius about theta0) is defined in the plane of two joints."""
    return OUTPUT_MAPS if _polar_map_applies(arm) else ("identity",)


def spec_of(variant, key: str = "control.variant") -> VariantSpec:
    """The VariantSpec of a variant's name; raises ScenarioError naming ``key``."""
    if isinstance(variant, VariantSpec):
        return variant
    if not isinstance(variant, str) or variant not in CONTROLLERS:
        raise ScenarioError(key, variant, f"must be one of {', '.join(METHODS)}")
    return CONTROLLERS[variant]


def variants_help() -> str:
    """The variants, one clause each, for the command line's help."""
    return "; ".join(f"{spec.name}: {spec.help}" for spec in CONTROLLERS.values())
