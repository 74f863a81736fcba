"""The robot against its scene in pinocchio's geometry module, with coal (the FCL successor) for the
distances: the URDF's collision elements (:func:`~.shapes.urdf_collision_shapes`, meshes as their
convex hulls) placed by pinocchio's forward kinematics, against the object's convex pieces, the
table and the obstacles, and against each other (self-collision, adjacent links excluded).

Every pair carries the gap it must keep (:class:`~.scene.Rules`): ``clearance`` for a link against
the scene, ``-tip_depth`` for a fingertip's element against the object's pieces (coal's
signed distance of two convex bodies is minus their penetration depth, the least translation that
parts them; no point of the element can lie deeper than that inside the piece), 0 for two links. Self-collision excludes, as an SRDF does, pairs on one rigid body (links joined by fixed
joints), pairs on bodies joined by one moving joint, and pairs that already overlap at the URDF's
zero posture (clipped into the limits): the hand's designed overlaps (:attr:`CollisionModel.excluded`).
Pairs that can never meet are left out as well: each element's bounding ball swept up to the two
links' deepest common ancestor over the joints' ranges (:func:`swept_ball`) apart from the other's.

:meth:`CollisionModel.evaluate` gives the signed distance of every pair (coal's GJK/EPA: negative
inside) and, on request, its gradient in the free joints: for witness points ``p1`` (on the link)
and ``p2`` with ``p2 - p1 = d n``, ``dd/dq = n' (J(p2) - J(p1))`` (point Jacobians from pinocchio).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scene import Rules, Scene, mounted_links, tip_links
from .shapes import coal_geometry, urdf_collision_shapes

__all__ = ["Pair", "CollisionModel", "swept_ball"]


def _arc_ball(c, a, lo: float, hi: float) -> tuple[np.ndarray, float]:
    """The least ball holding the arc of the point ``c`` turned about the unit axis ``a`` (through the
    origin) by every angle in ``[lo, hi]``: for a span ``s <= pi`` centred on the chord's midpoint with
    radius ``rho sin(s/2)``, else the circle's centre and radius."""
    from ..spatial import axis_angle

    along = (c @ a) * a
    v = c - along
    rho, span = float(np.linalg.norm(v)), hi - lo
    if span >= np.pi:
        return along, rho
    return along + axis_angle(a, (lo + hi) / 2) @ v * np.cos(span / 2), rho * np.sin(span / 2)


def swept_ball(chain, link: str, centre, radius: float, ancestor: str) -> tuple[np.ndarray, float]:
    """A ball in ``ancestor``'s frame holding the ball ``(centre, radius)`` of ``link``'s frame in every
    posture within the joint limits (revolute joints sweep its centre's arc, :func:`_arc_ball`;
    prismatic joints its stroke)."""
    by_child = {j.child: j for j in chain.joints}
    c, r = np.asarray(centre, float), float(radius)
    while link != ancestor:
        j = by_child[link]
        if j.kind == "revolute":
            c, extra = _arc_ball(c, j.axis / np.linalg.norm(j.axis), j.lower, j.upper)
            r += extra
        elif j.kind == "prismatic":
            c, r = c + j.axis * (j.lower + j.upper) / 2, r + float(np.linalg.norm(j.axis)) * (j.upper - j.lower) / 2
        c = j.origin_R @ c + j.origin_p
        link = j.parent
    return c, r


@dataclass(frozen=True)
class Pair:
    """Geometry ``first`` (a link's element) against ``second`` (a scene body, the table or another
    link's element) must keep ``gap`` (m); ``kind``: "object", "obstacle", "table" or "self"."""

    first: str
    second: str
    gap: float
    kind: str


class CollisionModel:
    """The pinocchio model and geometry model of ``chain``'s URDF with ``scene`` added to the world,
    the pairs and their gaps (module docstring). ``free``: the joints a posture varies (actuated,
    mimics excluded), in the chain's order."""

    def __init__(self, chain, scene: Scene, rules: Rules, *, self_collision: bool = True):
        import pinocchio as pin

        self.chain, self.scene, self.rules = chain, scene, rules
        model = pin.buildModelFromUrdf(str(chain.urdf))
        gm = pin.GeometryModel()
        self.shapes = urdf_collision_shapes(chain.urdf)
        links = {}
        for ls in self.shapes:
            fid = model.getFrameId(ls.link, pin.BODY)
            frame = model.frames[fid]
            links[ls.name] = (frame.parentJoint, fid, frame.placement * pin.SE3(ls.shape.R, ls.shape.p))
            gm.addGeometryObject(pin.GeometryObject(ls.name, frame.parentJoint, fid, links[ls.name][2],
                                                    coal_geometry(ls.shape)))
        tips = set(tip_links(chain, rules.tips, {ls.link for ls in self.shapes}, rules.tip_body))
        for name, shape in scene.bodies:
            gm.addGeometryObject(pin.GeometryObject(name, 0, 0, pin.SE3(shape.R, shape.p), coal_geometry(shape)))
        if scene.table is not None:
            import coal

            gm.addGeometryObject(pin.GeometryObject("table", 0, 0, pin.SE3.Identity(),
                                                    coal.Halfspace(np.asarray(scene.table.normal, float),
                                                                   float(scene.table.height))))
        pairs, mounted = [], set(mounted_links(chain))
        for ls in self.shapes:
            for name, _ in scene.bodies:
                if name.startswith("piece"):
                    pairs.append(Pair(ls.name, name, -rules.tip_depth if ls.link in tips else rules.clearance,
                                      "object"))
                else:
                    pairs.append(Pair(ls.name, name, rules.clearance, "obstacle"))
            if scene.table is not None and ls.link not in mounted:
                pairs.append(Pair(ls.name, "table", rules.clearance, "table"))
        self.model, self.data = model, model.createData()
        self._mimics = [(j.name, *j.mimic) for j in chain.joints if j.mimic is not None]
        self.excluded = ()
        if self_collision:
            self_pairs, self.excluded = self._self_pairs()
            pairs += self_pairs
        for p in pairs:
            gm.addCollisionPair(pin.CollisionPair(gm.getGeometryId(p.first), gm.getGeometryId(p.second)))
        self.geometry, self.pairs = gm, tuple(pairs)
        self.geometry_data = pin.GeometryData(gm)
        # coal's results, one Python handle each, made once: computeDistances rewrites them in place,
        # and indexing the bound vector anew costs more than the distances themselves
        self._results = list(self.geometry_data.distanceResults)
        self._active = np.ones(len(pairs), bool)  # the pairs coal measures (:meth:`_compute`)
        self.gaps = np.array([p.gap for p in pairs])
        by_name = {j.name: j for j in chain.joints}
        self.free = tuple(n for n in chain.actuated if by_name[n].mimic is None)
        self._v = {n: model.joints[model.getJointId(n)].idx_v for n in chain.actuated}
        self._support = np.zeros((model.njoints, model.nv))  # joint id -> the columns that move it
        for jid in range(1, model.njoints):
            for k in model.supports[jid]:
                if k > 0:
                    jm = model.joints[k]
                    self._support[jid, jm.idx_v:jm.idx_v + jm.nv] = 1.0
        self._parent = np.array([gm.geometryObjects[gm.getGeometryId(p.first)].parentJoint for p in pairs])
        self._parent2 = np.array([gm.geometryObjects[gm.getGeometryId(p.second)].parentJoint for p in pairs])

    def _self_pairs(self):
        """Pairs of link elements that may meet, and the ``(a, b)`` names excluded (module docstring;
        :func:`~.certificate.self_pairs`, the certificate's own list, less the pairs whose swept balls
        never meet)."""
        from .certificate import self_pairs

        chain = self.chain
        keep, excluded = self_pairs(chain, self.shapes)
        above = {link: [link] + [j.parent for j in reversed(chain.path_to(link))] for link in chain.links}
        shape = {ls.name: ls for ls in self.shapes}
        pairs = []
        for a, b in keep:
            A, B = shape[a], shape[b]
            common = next(x for x in above[A.link] if x in above[B.link])
            (ca, ra), (cb, rb) = (swept_ball(chain, S.link, *S.shape.ball(), common) for S in (A, B))
            if np.linalg.norm(ca - cb) <= ra + rb:  # else they never meet
                pairs.append(Pair(a, b, 0.0, "self"))
        return pairs, tuple(excluded)

    def configuration(self, angles: dict) -> np.ndarray:
        """pinocchio's configuration vector for joint values ``angles`` (by name; mimics follow their source)."""
        import pinocchio as pin

        angles = dict(angles)
        for name, source, mult, offset in self._mimics:
            angles[name] = mult * float(angles.get(source, 0.0)) + offset
        q = pin.neutral(self.model)
        for name, value in angles.items():
            joint = self.model.joints[self.model.getJointId(name)]
            if joint.nq == 2:  # continuous: (cos, sin)
                q[joint.idx_q:joint.idx_q + 2] = np.cos(value), np.sin(value)
            else:
                q[joint.idx_q] = value
        return q

    def _free_columns(self, J: np.ndarray) -> np.ndarray:
        """Columns of a ``(..., nv)`` Jacobian for the free joints (a mimic's column added to its source's)."""
        out = J[..., [self._v[n] for n in self.free]].copy()
        index = {n: k for k, n in enumerate(self.free)}
        for name, source, mult, _ in self._mimics:
            out[..., index[source]] += mult * J[..., self._v[name]]
        return out

    def point_jacobians(self, joints, points) -> np.ndarray:
        """``(k, 3, n_free)``: d(point)/d(free joints) of world ``points`` (k, 3) rigidly attached to
        ``joints`` (pinocchio joint ids; 0 = the world, a zero Jacobian). Call after :meth:`evaluate`
        (``data.J``: every joint's motion in the world frame, so ``v_p = v_O + w x p`` over the columns
        of the joints that support the point's joint)."""
        J = self.data.J
        P = np.asarray(points, float).reshape(-1, 3)
        v, w = J[:3], J[3:]
        x, y, z = (P[:, i, None] for i in range(3))
        out = np.empty((len(P), 3, J.shape[1]))  # v - p x w, the cross product written out (np.cross: 3x slower)
        out[:, 0] = v[0] - (y * w[2] - z * w[1])
        out[:, 1] = v[1] - (z * w[0] - x * w[2])
        out[:, 2] = v[2] - (x * w[1] - y * w[0])
        out *= self._support[np.asarray(joints, int)][:, None, :]
        return self._free_columns(out)

    def _compute(self, angles: dict, rows) -> np.ndarray:
        """pinocchio's placements and coal's distances at ``angles`` for the pairs ``rows`` only (None: all;
        the others are switched off in coal, so they cost nothing); returns the configuration."""
        import pinocchio as pin

        want = np.ones(len(self.pairs), bool)
        if rows is not None:
            want[:] = False
            want[rows] = True
        gd = self.geometry_data
        for k in np.flatnonzero(want != self._active):
            (gd.activateCollisionPair if want[k] else gd.deactivateCollisionPair)(int(k))
        self._active = want
        q = self.configuration(angles)
        pin.computeDistances(self.model, self.data, self.geometry, gd, q)
        return q

    def distances(self, angles: dict) -> np.ndarray:
        """The signed distance of every pair at joint values ``angles`` (m; coal's GJK/EPA, negative inside)."""
        self._compute(angles, None)
        return np.array([r.min_distance for r in self._results])

    def evaluate(self, angles: dict, jacobian: bool = False, rows=None, below=None):
        """``(d, grad, witnesses)`` at joint values ``angles`` for the pairs ``rows`` (indices; None: all):
        signed distances ``d`` (m), ``grad`` ``(rows, n_free)`` (None unless asked) and the witness
        points ``(p1, p2)`` (world). Only ``rows`` are measured and read back (reading coal's answers
        is what costs). ``below`` (per row, m): the gradient and witnesses only of the rows closer than
        it, zero and NaN for the others (a hinge's Jacobian needs no more)."""
        import pinocchio as pin

        rows = np.arange(len(self.pairs)) if rows is None else np.asarray(rows, int)
        q = self._compute(angles, rows)
        results = self._results
        picked = [results[k] for k in rows.tolist()]
        d = np.array([r.min_distance for r in picked])
        near = np.arange(len(rows)) if below is None else np.flatnonzero(d < np.asarray(below, float))
        close = [picked[i] for i in near]
        p1 = np.full((len(rows), 3), np.nan)
        p2 = np.full((len(rows), 3), np.nan)
        p1[near] = np.array([r.getNearestPoint1() for r in close]).reshape(-1, 3)
        p2[near] = np.array([r.getNearestPoint2() for r in close]).reshape(-1, 3)
        if not jacobian:
            return d, None, (p1, p2)
        grad = np.zeros((len(rows), len(self.free)))
        pin.computeJointJacobians(self.model, self.data, q)
        if len(near):
            n = np.array([r.normal for r in close]).reshape(-1, 3)
            J1 = self.point_jacobians(self._parent[rows[near]], p1[near])
            J2 = self.point_jacobians(self._parent2[rows[near]], p2[near])
            grad[near] = np.einsum("kd,kdn->kn", n, J2 - J1)
        return d, grad, (p1, p2)
