"""Static balance: the whole-body CoM against the support polygon of the floor contacts.

The support polygon is the convex hull of the floor contact points of the feet and the sticks
in contact; the CoM margin is the signed distance of the whole-body CoM's ground projection to
its boundary, positive inside. Fewer than three contacts, or contacts on one line (e.g. the two
toes only), span no area: the margin is then minus the distance to that point or segment, so it
is never positive.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from arrl.model.params import HIND_LEGS, LEG_NAMES

_AREA_EPS = 1e-8  # m^2: a hull of less area is taken as a line


def _distance_to_segments(point: np.ndarray, ends_a: np.ndarray, ends_b: np.ndarray) -> float:
    edge = ends_b - ends_a
    length2 = np.einsum("ij,ij->i", edge, edge)
    t = np.clip(np.einsum("ij,ij->i", point - ends_a, edge) / np.maximum(length2, 1e-300), 0.0, 1.0)
    nearest = ends_a + t[:, None] * edge
    return float(np.min(np.linalg.norm(point - nearest, axis=1)))


def polygon_margin(point, contacts) -> float:
    """Signed distance (m) of a ground point (2,) to the convex hull of contact points (n, 2), + inside."""
    point = np.asarray(point, float)[:2]
    pts = np.asarray(contacts, float).reshape(-1, 2)
    if len(pts) == 0:
        return -np.inf
    if len(pts) >= 3:
        try:
            hull = ConvexHull(pts)
        except QhullError:  # all on one line
            hull = None
        if hull is not None and hull.volume > _AREA_EPS:  # a 2-D hull's volume is its area
            vertices = pts[hull.vertices]  # counter-clockwise
            distance = _distance_to_segments(point, vertices, np.roll(vertices, -1, axis=0))
            inside = np.all(hull.equations[:, :2] @ point + hull.equations[:, 2] <= 0.0)
            return distance if inside else -distance
    # a point or a segment: the extreme points along the contacts' main direction
    centred = pts - pts.mean(axis=0)
    along = centred @ np.linalg.svd(centred)[2][0] if len(pts) > 1 else np.zeros(1)
    ends = pts[[np.argmin(along), np.argmax(along)]]
    return -_distance_to_segments(point, ends[:1], ends[1:])


class SupportPolygon:
    """Reads the floor contacts of feet and sticks from a simulator and the CoM margin over them.

    Args:
        sim: the :class:`~arrl.sim.simulator.Simulator` to read.
    """

    def __init__(self, sim):
        model = sim.model
        self._sim = sim
        self._floor = model.geom("floor").id
        sticks = [model.geom(f"{leg}_stick").id for leg in sim.params.sticks_on]
        self._all = np.zeros(model.ngeom, bool)
        self._all[[model.geom(f"{leg}_foot").id for leg in LEG_NAMES] + sticks] = True
        self._hind = np.zeros(model.ngeom, bool)
        self._hind[[model.geom(f"{leg}_foot").id for leg in HIND_LEGS] + sticks] = True
        self._trunk = model.body("trunk").id

    def contact_points(self, hind_only: bool = False) -> np.ndarray:
        """(n, 2) ground points of the floor contacts of feet and sticks (``hind_only``: hind legs')."""
        d = self._sim.data
        if d.ncon == 0:
            return np.zeros((0, 2))
        pairs = d.contact.geom[: d.ncon]
        other = np.where(pairs[:, 0] == self._floor, pairs[:, 1], np.where(pairs[:, 1] == self._floor, pairs[:, 0], -1))
        keep = other >= 0
        keep[keep] = (self._hind if hind_only else self._all)[other[keep]]
        return d.contact.pos[: d.ncon][keep, :2].copy()

    def com(self) -> np.ndarray:
        """Whole-body CoM (3,), world frame (MuJoCo's subtree CoM of the trunk)."""
        return self._sim.data.subtree_com[self._trunk].copy()

    def margin(self, hind_only: bool = False) -> float:
        """Signed distance (m) of the CoM's ground projection to the support polygon, + inside.

        ``hind_only`` takes the hind toes and sticks alone: whether the robot could stand on them.
        """
        return polygon_margin(self.com()[:2], self.contact_points(hind_only))
