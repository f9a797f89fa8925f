"""The clearance monitor: the arm's signed distance to the obstacle."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, Capsule, Cylinder, QueryObject, Sphere
from pydrake.systems.framework import LeafSystem


class ClearanceMonitor(LeafSystem):
    """The minimum signed distance between the arm's and the obstacle's
    collision geometry, from SceneGraph's geometry query.

    Negative when they overlap (the penetration depth). The pairs are queried
    one by one, so collision filters (e.g. between a link and the body it is
    jointed to) do not hide any of them. With the paper's capsules (radius
    0.21 m) and cylinder (0.09 m) it equals the distance from the links'
    centre lines to the cylinder's axis minus 0.30 m (docs/reading.md, section 2), to
    round-off: for an arm of in-plane capsules and spheres the diagram gives
    each vertical cylinder the proximity shape of a sphere of its radius in
    the plane, at the same distance and computed in closed form by Drake,
    where FCL's capsule-cylinder GJK errs by up to 3.3 mm
    (swerve.diagrams.scene.exact_cylinder_distances). Other shapes go to FCL's GJK/EPA;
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


def core_feature(shape, p_G):
    """The core of a convex shape near its surface witness point ``p_G`` (in
    the shape's frame G): the shape is its core swept by a ball, and the
    distance's curvature is the core's.

    Returns (kind, point, axis): ``kind`` "point" (a sphere's centre, a
    capsule's axis end, a cylinder's axis or a box's vertical edge, in the
    plane, radius 0 for the edge), "segment" (a capsule's axis, the witness
    between its ends: it slides along ``axis``), "plane" (a box's face: the
    normal does not turn) or None for other shapes; ``point`` is the core's
    point nearest the witness, in G. Shapes are taken as Drake defines them:
    a Capsule and a Cylinder along G's z, a Box centred on G."""
    p = np.asarray(p_G, dtype=float)
    if isinstance(shape, Sphere):
        return "point", np.zeros(3), None
    if isinstance(shape, (Capsule, Cylinder)):
        half = 0.5 * shape.length()
        z = float(np.clip(p[2], -half, half))
        if isinstance(shape, Capsule) and abs(z) < half * (1.0 - 1e-9):
            return "segment", np.array([0.0, 0.0, z]), np.array([0.0, 0.0, 1.0])
        return "point", np.array([0.0, 0.0, z]), None
    if isinstance(shape, Box):
        half = 0.5 * np.array([shape.width(), shape.depth(), shape.height()])
        on_x, on_y = (abs(abs(p[i]) - half[i]) <= 1e-9 * max(half[i], 1e-12) for i in (0, 1))
        if on_x and on_y:
            return "point", np.array([np.sign(p[0]) * half[0], np.sign(p[1]) * half[1], p[2]]), None
        return "plane", p, None
    return None, p, None


def distance_curvature(n, v, D=None, u=None, u_dot=None) -> float:
    """The part of the signed distance's second derivative that the arm's
    acceleration does not give: d'' = n . a_P + distance_curvature(...).

    P is the arm's core point nearest the obstacle's core (see core_feature),
    moving with the arm (velocity ``v``, acceleration a_P, both of the point
    fixed in the link), ``n`` the unit normal from the obstacle to the arm,
    and the obstacle is fixed. With the obstacle's core a point at distance
    ``D`` from P, d = D - radii and

        d'' = n . a_P + (|v|^2 - (n . v)^2) / D                 (P fixed on the arm),
        d'' = n . a_P + (|v|^2 - (n . v)^2 - (v . u + D n . u_dot)^2) / D

    where P slides along the arm's core segment of unit direction ``u``
    (turning at ``u_dot``): the envelope theorem's second order term,
    f_tt - f_st^2 / f_ss, of D = min_s |A + s u - c|. With the obstacle's core
    a plane (``D`` None) the normal does not turn and the term is 0, as it
    is where the cores meet (D = 0: no normal to turn). The
    first is the curvature of the distance to a point; the second is lower:
    a link that turns towards the obstacle brings its nearest point closer
    faster than the point fixed on it comes (by D omega^2 for a link turning
    about its own end, the term a fixed-point model n . (J a + Jdot v) misses).
    """
    if D is None or D <= 1e-9:
        return 0.0
    n, v = np.asarray(n, dtype=float), np.asarray(v, dtype=float)
    nv = float(n @ v)
    term = float(v @ v) - nv * nv
    if u is not None:
        u, u_dot = np.asarray(u, dtype=float), np.asarray(u_dot, dtype=float)
        slide = float(v @ u) + D * float(n @ u_dot)
        term -= slide * slide
    return term / D
