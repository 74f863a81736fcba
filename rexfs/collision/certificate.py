"""A collision-free certificate: one separating plane per close pair, checked by support functions.

For a link's collision element L (placed by the posture) and a convex scene body P (a piece of the
object, an obstacle), a unit ``a`` and offset ``b`` prove that L keeps ``gap`` from P when

    h_P(a) <= b   and   -h_L(-a) >= b + gap

(every vertex of P on one side, every point of L at least ``gap`` beyond). The gap is the rules'
clearance (:class:`~.scene.Rules`), or ``-tip_depth`` for a fingertip's element against a
piece: P lies in the half-space ``a'y <= b``, so a point x of L is no deeper inside P than
``b - a'x <= tip_depth``. A pair whose bounding
balls are already ``gap`` apart needs no plane. Since the pieces cover the object (the hulls of a
partition of its mesh, :mod:`.decompose`), planes for every piece prove that no link enters the
object deeper than the rules allow; the table is its own plane (``normal' x >= height + clearance``
for every link not mounted on it). With ``self_collision``, two link elements that may meet
(:func:`self_pairs`: on different rigid bodies, not joined by one moving joint, not overlapping by
design at the URDF's zero posture) need a plane too, with gap 0.

:func:`verify_planes` trusts nothing the optimizer computed: it reads the URDF's collision elements
itself (:func:`~.shapes.urdf_collision_shapes`), places them by our forward kinematics
(:meth:`rexfs.robots.chain.Chain.fk`), re-derives which links are fingertips (:func:`~.scene.tip_links`) and which are
mounted on the table from the kinematic tree, and takes the scene as rebuilt by its caller. What it
assumes: the pieces cover the object (true of the hulls of a partition; the tests check it on the
bundled meshes), and the URDF's collision geometry is the robot.
"""

from __future__ import annotations

import numpy as np

from .scene import Rules, Scene, mounted_links, tip_links

__all__ = ["PLANE_TOL", "mounted_links", "tip_links", "self_pairs", "separating_planes", "verify_planes"]

PLANE_TOL = 1e-9  # m: rounding allowed in the two support inequalities


def _placed_elements(chain, shapes, angles, rules: Rules):
    """``[(element name, link, placed shape, gap against the object's pieces)]``."""
    poses = chain.fk(angles)
    tips = set(tip_links(chain, rules.tips, {ls.link for ls in shapes}, rules.tip_body))
    return [(ls.name, ls.link, ls.shape.placed(*poses[ls.link]),
             -rules.tip_depth if ls.link in tips else rules.clearance) for ls in shapes]


def self_pairs(chain, shapes) -> tuple[list, list]:
    """``(pairs, excluded)``: the pairs of link elements (names) that must stay apart, as an SRDF
    would list them -- elements on different rigid bodies that no single moving joint joins -- and
    those of them excluded because they already overlap at the URDF's zero posture (clipped into the
    limits; the hand's designed overlaps), measured by coal on the placed shapes."""
    import coal

    from .shapes import coal_geometry

    body = chain.rigid_bodies()
    adjacent = {frozenset((body[j.parent], body[j.child])) for j in chain.joints if j.kind != "fixed"}
    zero = {j.name: float(np.clip(0.0, j.lower, j.upper)) for j in chain.joints if j.kind != "fixed"}
    poses = chain.fk(zero)
    placed = [(ls, ls.shape.placed(*poses[ls.link])) for ls in shapes]
    geometry = {ls.name: (coal_geometry(S), coal.Transform3s(S.R, S.p)) for ls, S in placed}
    keep, excluded = [], []
    for a in range(len(placed)):
        for b in range(a + 1, len(placed)):
            A, B = placed[a][0], placed[b][0]
            if body[A.link] == body[B.link] or frozenset((body[A.link], body[B.link])) in adjacent:
                continue
            ga, gb = geometry[A.name], geometry[B.name]
            d = coal.distance(ga[0], ga[1], gb[0], gb[1], coal.DistanceRequest(), coal.DistanceResult())
            (excluded if d < 0 else keep).append((A.name, B.name))
    return keep, excluded


def _balls_apart(A, B, gap: float) -> bool:
    (ca, ra), (cb, rb) = A.ball(), B.ball()
    return float(np.linalg.norm(ca - cb)) - ra - rb >= gap


def _plane(A, B, a, gap: float) -> tuple[np.ndarray, float, float]:
    """The plane of normal ``a`` (from B toward A) with the slack beyond ``gap`` split evenly on its two
    sides (``b = h_B(a) + (lo_A - h_B(a) - gap) / 2``), and A's distance from B along it."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    hi_b, lo_a = float(B.support(a)), float(-A.support(-a))
    return a, hi_b + (lo_a - hi_b - gap) / 2, lo_a - hi_b


def _witness_direction(A, B) -> np.ndarray:
    """The direction from B toward A that separates them best among coal's GJK/EPA normal of the pair,
    its opposite (a pair that just touches has no reliable sign) and the line between their centres."""
    import coal

    from .shapes import coal_geometry

    res = coal.DistanceResult()
    coal.distance(coal_geometry(A), coal.Transform3s(A.R, A.p), coal_geometry(B), coal.Transform3s(B.R, B.p),
                  coal.DistanceRequest(), res)
    n = -np.asarray(res.normal, float)  # coal's normal points from A toward B
    options = [a for a in (n, -n, A.ball()[0] - B.ball()[0]) if np.all(np.isfinite(a)) and np.linalg.norm(a) > 1e-12]
    return max(options, key=lambda a: _plane(A, B, a, 0.0)[2])


def separating_planes(chain, shapes, angles, scene: Scene, rules: Rules, self_collision: bool = True) -> list[dict]:
    """The planes of the module docstring for every close pair at ``angles``: ``{"element", "body",
    "normal", "offset", "gap"}`` (``body`` a scene body or, for self-collision, another element),
    each normal from coal's nearest points of the pair."""
    out = []
    bodies = scene.bodies
    placed = _placed_elements(chain, shapes, angles, rules)
    if self_collision:
        by_name = {name: A for name, _, A, _ in placed}
        for a, b in self_pairs(chain, shapes)[0]:
            A, B = by_name[a], by_name[b]
            if not _balls_apart(A, B, 0.0):
                n, off, g = _plane(A, B, _witness_direction(A, B), 0.0)
                out.append({"element": a, "body": b, "normal": [float(v) for v in n], "offset": off, "gap": g})
    for name, link, A, piece_gap in placed:
        for body, B in bodies:
            gap = piece_gap if body.startswith("piece") else rules.clearance
            if _balls_apart(A, B, gap):
                continue
            a, b, g = _plane(A, B, _witness_direction(A, B), gap)
            out.append({"element": name, "body": body, "normal": [float(v) for v in a], "offset": b, "gap": g})
    return out


def verify_planes(chain, shapes, angles, scene: Scene, rules: Rules, planes, self_collision: bool = True) -> dict:
    """Check ``planes`` (module docstring) for the posture ``angles``: ``{"ok", "message", "pairs",
    "planes_used", "min_gap", "worst", "table_gap", "self_pairs"}``; every close pair needs a valid
    plane, the pairs of links among them with ``self_collision`` (:func:`self_pairs`, re-derived here)."""
    by_pair = {}
    for k, pl in enumerate(planes or ()):
        try:
            a = np.asarray(pl["normal"], float)
            key = (str(pl["element"]), str(pl["body"]))
            b = float(pl["offset"])
        except (KeyError, TypeError, ValueError):
            return {"ok": False, "message": f"plane {k}: needs element, body, normal (3) and offset"}
        if a.shape != (3,) or not np.isfinite(a).all() or abs(np.linalg.norm(a) - 1) > 1e-6 or not np.isfinite(b):
            return {"ok": False, "message": f"plane {k} ({key[0]} / {key[1]}): the normal must be a finite unit vector"}
        by_pair[key] = (a, b)
    bodies = scene.bodies
    problems, used, pairs = [], 0, 0
    min_gap, worst = np.inf, None
    table_gap = np.inf
    mounted = set(mounted_links(chain))
    placed = _placed_elements(chain, shapes, angles, rules)
    self_required = self_pairs(chain, shapes)[0] if self_collision else []
    by_name = {name: A for name, _, A, _ in placed}
    close = [(a, b, by_name[a], by_name[b], 0.0) for a, b in self_required]  # the links' pairs, then the scene's
    close += [(name, body, A, B, piece_gap if body.startswith("piece") else rules.clearance)
              for name, _, A, piece_gap in placed for body, B in bodies]
    for name, body, A, B, gap in close:
        pairs += 1
        if _balls_apart(A, B, gap):
            continue
        if (name, body) not in by_pair:
            problems.append(f"{name} / {body}: close, and no separating plane")
            continue
        used += 1
        a, b = by_pair[(name, body)]
        hi_b, lo_a = float(B.support(a)), float(-A.support(-a))
        if hi_b > b + PLANE_TOL or lo_a < b + gap - PLANE_TOL:
            problems.append(f"{name} / {body}: the plane does not keep them {gap * 1e3:g} mm apart "
                            f"(body's side {hi_b - b:+.2e} m, element's side {lo_a - b - gap:+.2e} m)")
        if lo_a - hi_b - gap < min_gap:
            min_gap, worst = lo_a - hi_b - gap, f"{name} / {body}"
    for name, link, A, _ in placed:
        if scene.table is not None and link not in mounted:
            g = scene.table.gap(A)
            table_gap = min(table_gap, g)
            if g < rules.clearance - PLANE_TOL:
                problems.append(f"{name}: {(rules.clearance - g) * 1e3:.2f} mm too close to the table")
    ok = not problems
    return {"ok": ok, "message": ("every close pair separated by a plane, every link above the table" if ok else
                                  f"{len(problems)} problem(s); first: {problems[0]}"),
            "pairs": pairs, "planes_used": used, "min_gap": None if worst is None else float(min_gap),
            "worst": worst, "table_gap": None if scene.table is None else float(table_gap),
            "self_pairs": len(self_required),
            "problems": problems[:20]}
