"""Swerve: online obstacle avoidance for manipulators with joint-rate constraints.

An implementation, as a Drake systems-framework diagram, of "Obstacle Avoidance
of Manipulators with Rate Constraints": exact linearization through a
coordinate transformation psi that squeezes the joint-space obstacle into a
point, with state-dependent time scaling that keeps joint rates under V_max.

Subpackages: ``swerve.systems`` (the math and one LeafSystem per block of the
paper's Figure 2), ``swerve.diagrams`` (the diagram factory and runner),
``swerve.analysis`` (figures and reports) and ``swerve.urdf`` (models).
"""

__version__ = "0.1.0"
