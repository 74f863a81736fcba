"""The REFS paper's example objects and candidate sets.

* :func:`paper_prism` -- the 3D example: a right isosceles triangular prism (legs 4, height 2,
  volume 16) centred at its centroid, vertices (-4/3,-4/3), (8/3,-4/3), (-4/3,8/3), z in [-1, 1].
  Candidates: ``along x across`` cell centres on each of the 3 side faces, and on the top (z = +1)
  and bottom (z = -1) triangles the centres of a square grid of pitch 4/along anchored at the
  right-angle corner that lie strictly inside: ((i + 0.5)h, (j + 0.5)h) from the corner with
  i + j <= along - 2, i.e. along·(along - 1)/2 per cap. n = 3·along·across + along·(along - 1).
  Order: side faces (leg y = -4/3, hypotenuse, leg x = -4/3), top, bottom; along index outer.
  γ = distance to the hypotenuse = (4/3)/√2 ≈ 0.9428.
* :func:`paper_case1`, :func:`paper_case2` -- planar examples in the spirit of the paper's Case I
  (convex, 56 candidates) and Case II (non-convex, 86 candidates). The paper does not publish its
  outlines; these are our own: an irregular convex hexagon and a T shape, a few units across,
  with candidates spread uniformly along the edges (``method="count"``) keeping a corner margin.
"""

from __future__ import annotations

from .outline import Outline
from .primitives import Prism
from ..problem.candidates import Candidates

PAPER_PRISM_VERTICES = ((-4 / 3, -4 / 3), (8 / 3, -4 / 3), (-4 / 3, 8 / 3))
PAPER_PRISM_HEIGHT = 2.0

#: Case I: an irregular convex hexagon whose top and bottom edges are parallel (so that two
#: fingers can hold it even with little friction, as in the paper's Table I)
CASE1_VERTICES = ((-2.5, -1.5), (2.0, -1.5), (3.0, 0.0), (2.0, 1.5), (-2.0, 1.5), (-3.0, 0.2))
#: Case II: an asymmetric T shape (non-convex; area 11.25 unit², perimeter 18; its centroid
#: (1/12, 31/12) before centring lies inside the bar)
CASE2_VERTICES = ((-0.5, 0.0), (1.0, 0.0), (1.0, 2.5), (2.5, 2.5), (2.5, 4.0), (-2.5, 4.0), (-2.5, 2.5),
                  (-0.5, 2.5))
CASE_CORNER_MARGIN = 0.1

#: (along, across, n) for the paper's resolution study (its n: 105, 217, 285, 341, 429). The
#: scheme yields 105 = (7, 3), 341 = (11, 7) and 429 = (13, 7) exactly; 217 and 285 are not
#: reachable with roughly square side cells (4/along ≈ 2/across), we use the nearest such:
#: (9, 5) -> 207 and (11, 5) -> 275 (an odd number of rows keeps a row at mid-height, z = 0, where the
#: paper's optimum lies; (10, 4) -> 210 would have none).
PAPER_PRISM_SAMPLING = ((7, 3), (9, 5), (11, 5), (11, 7), (13, 7))


def paper_prism_count(along: int, across: int) -> int:
    """Number of candidates of :func:`paper_prism`: 3·along·across + along·(along - 1)."""
    return 3 * along * across + along * (along - 1)


def paper_prism_sampling_counts() -> list[tuple[int, int, int]]:
    """``[(along, across, n), ...]`` for the paper's study: (7,3,105), (9,5,207), (11,5,275),
    (11,7,341), (13,7,429)."""
    return [(a, c, paper_prism_count(a, c)) for a, c in PAPER_PRISM_SAMPLING]


def paper_prism_object(along: int = 13, across: int = 7, *, source: str = "paper_prism") -> Prism:
    """The paper prism whose default sampling is the paper grid ``cells = [along, across]``."""
    outline = Outline(PAPER_PRISM_VERTICES, centre=False, source=source)  # centroid is the origin
    return Prism(outline, PAPER_PRISM_HEIGHT, default_sampling={"method": "grid", "cells": [along, across]},
                 source=source)


def paper_prism(along: int = 13, across: int = 7, mu: float = 0.3) -> tuple[Prism, Candidates]:
    """The paper's 3D example and its grid candidates (n = 429 with the defaults)."""
    prism = paper_prism_object(along, across)
    return prism, prism.candidates({}, mu, source="paper_prism")


def paper_case1_object(*, source: str = "paper_case1") -> Outline:
    return Outline(CASE1_VERTICES, default_sampling={"method": "count", "count": 56,
                                                     "corner_margin": CASE_CORNER_MARGIN}, source=source)


def paper_case2_object(*, source: str = "paper_case2") -> Outline:
    return Outline(CASE2_VERTICES, default_sampling={"method": "count", "count": 86,
                                                     "corner_margin": CASE_CORNER_MARGIN}, source=source)


def paper_case1(mu: float = 0.3) -> tuple[Outline, Candidates]:
    """Convex hexagon (centred) with 56 edge candidates."""
    o = paper_case1_object()
    return o, o.candidates({}, mu, source="paper_case1")


def paper_case2(mu: float = 0.3) -> tuple[Outline, Candidates]:
    """Non-convex T shape (centred) with 86 edge candidates."""
    o = paper_case2_object()
    return o, o.candidates({}, mu, source="paper_case2")
