"""The clearance monitor: the arm's signed distance to the obstacle."""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject
from pydrake.systems.framework import LeafSystem


class ClearanceMonitor(LeafSystem):
    """The minimum signed distance between the arm's and the obstacle's
    collision geometry, from SceneGraph's geometry query.

    Negative when they overlap (the penetration depth). The pairs are queried
    one by one, so collision filters (e.g. between a link and the body it is
    jointed to) do not hide any of them. With the paper's capsules (radius
    0.21 m) and cylinder (0.09 m) it equals the distance from the links'
    centre lines to the cylinder's axis minus 0.30 m (SPEC section 2), to
    round-off: for an arm of in-plane capsules and spheres the diagram gives
    each vertical cylinder the proximity shape of a sphere of its radius in
    the plane, at the same distance and computed in closed form by Drake,
    where FCL's capsule-cylinder GJK errs by up to 3.3 mm
    (swerve_diagram.exact_cylinder_distances). Other shapes go to FCL's GJK/EPA;
    where it fails on shapes that touch to within round-off, the clearance
    is 0.

    .. pydrake_system::

        name: ClearanceMonitor
        input_ports:
        - geometry_query
        output_ports:
        - clearance

    - ``geometry_query``: SceneGraph's QueryObject.
    - ``clearance`` (1): metres.
    """

    def __init__(self, arm_geometries, obstacle_geometries):
        super().__init__()
        self._pairs = [(a, o) for a in arm_geometries for o in obstacle_geometries]
        if not self._pairs:
            raise ValueError("ClearanceMonitor needs at least one arm and one obstacle geometry")
        self._query = self.DeclareAbstractInputPort(
            "geometry_query", AbstractValue.Make(QueryObject())
        )
        self.DeclareVectorOutputPort(
            "clearance", 1, self._calc_clearance, prerequisites_of_calc={self._query.ticket()}
        )

    def _calc_clearance(self, context, output):
        query = self._query.Eval(context)
        output.SetAtIndex(0, min(pair_distance(query, a, o) for a, o in self._pairs))


# FCL's GJK/EPA gives up on shapes that touch to within round-off, with this in
# its message ("The origin is outside of the polytope by 1.7e-15, exceeding the
# threshold 4.4e-16"): the distance is zero to that precision.
_TOUCHING = "validateNearestFeatureOfPolytopeBeingEdge"


def closest_pair(query, a, b):
    """SceneGraph's signed distance pair of geometries a and b (distance,
    witness points, normal), or None where FCL reports the shapes touching to
    within round-off."""
    try:
        return query.ComputeSignedDistancePairClosestPoints(a, b)
    except RuntimeError as err:
        if _TOUCHING in str(err):
            return None
        raise


def pair_distance(query, a, b) -> float:
    """The signed distance of one pair, 0 where FCL reports the shapes touching."""
    pair = closest_pair(query, a, b)
    return 0.0 if pair is None else pair.distance
