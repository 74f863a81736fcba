"""Contact candidates: plain arrays that every search consumes.

Conventions
-----------
* ``points``  (n, d) contact positions in the object frame, d = 2 (planar) or 3 (spatial).
* ``normals`` (n, d) unit **outward** surface normals, as meshes store them. Contact forces push
  *into* the object, i.e. along ``-normals`` (the inward normal).
* ``mu``      (n,)  Coulomb friction coefficient of each candidate (>= 0; point and soft contacts
  need ``mu >= MU_MIN = 1e-3``, which :class:`~rexfs.problem.grasp_problem.GraspProblem` checks where
  the contact model is known: :mod:`rexfs.problem.contacts.point`).
* ``labels``  (n,)  integer face / edge / surface id the candidate was sampled on (-1 if unknown).

Normals are checked to point out of the object (:func:`check_outward`, an area-weighted vote on
``n_i . (p_i - c)``) where candidates are read from a file or sampled, unless the config says
``[candidates] normals = "outward"`` (trust them) or ``"inward"`` (flip them on load). Arrays from
Python get the same check: ``Candidates(points, normals, mu, orientation=...)`` takes the same three
choices, ``"auto"`` by default (:meth:`Candidates.from_arrays` is the same with keyword names). The
copies rexfs makes of checked candidates (subsets, moves, the search's scaled problems, a few
contacts of a grasp) say ``orientation="outward"``: a handful of contacts is no closed surface to
vote on.

Rows keep their order: index 0 is the first candidate (the first data row of a CSV file).
The arrays are read-only; a :class:`Candidates` is immutable.
"""

from __future__ import annotations

import csv
import hashlib
import io
import re
import reprlib
from dataclasses import InitVar, dataclass, field
from pathlib import Path

import numpy as np

from ..arrays import frozen as _frozen
from ..errors import InputError
from ..validate import MAX_ABS, check_array

#: ``score`` of :func:`orientation_score` below which normals count as pointing into the object
INWARD_SCORE = -0.2
_INTEGER = re.compile(r"[+-]?\d+")
_TEXT = reprlib.Repr()  # a repr shows a long source path as its start and end
_TEXT.maxstring = 60


def orientation_score(points, normals) -> float:
    """How outward the normals point, in [-1, 1]: ``sum_i s_i / sum_i |s_i|`` with
    ``s_i = n_i . (p_i - c)`` and ``c`` the centroid of the points.

    For candidates spread over a closed surface (uniform by area) ``sum_i s_i`` estimates the flux of
    ``p - c`` through the surface, ``d`` times the enclosed volume (area in 2D) whatever ``c`` is:
    positive for outward normals, negative for inward ones, also on non-convex objects (the YCB
    banana scores +0.89, its flipped normals -0.89). Terms below 1e-9 ``|p_i - c|`` count as 0, so
    candidates on one flat face score 0 (undecided)."""
    p = np.asarray(points, float)
    n = np.asarray(normals, float)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    r = p - p.mean(axis=0)
    s = (r * n).sum(axis=1)
    s[np.abs(s) <= 1e-9 * np.linalg.norm(r, axis=1)] = 0.0
    total = np.abs(s).sum()
    return float(s.sum() / total) if total > 0 else 0.0


ORIENTATIONS = ("auto", "outward", "inward")  # [candidates] normals, Candidates.from_arrays(orientation=)
_CONFIG_FIX = "set [candidates] normals = \"inward\" to flip them on load (\"outward\" skips this check)"
_API_FIX = "pass orientation=\"inward\" to flip them (\"outward\" skips this check)"


def check_outward(points, normals, *, source: str | None, field: str = "candidates.normals",
                  fix: str = _CONFIG_FIX) -> None:
    """InputError when the normals clearly point into the object (:func:`orientation_score` below
    :data:`INWARD_SCORE`): fingers would push from inside and the search would certify nonsense.
    ``fix`` ends the message: how to say which way they point."""
    score = orientation_score(points, normals)
    if score < INWARD_SCORE:
        r = np.asarray(points, float) - np.asarray(points, float).mean(axis=0)
        frac = float(((r * np.asarray(normals, float)).sum(axis=1) < 0).mean())
        raise InputError(f"the normals point into the object (orientation score {score:.2f}; n . (p - c) < 0 for "
                         f"{frac:.0%} of the candidates, c their centroid); normals must be outward: fix them, or "
                         f"{fix}", source=source, field=field)


def mu_text(mu) -> str:
    """``mu=0.3`` for one friction coefficient, ``mu=0.2..0.5`` for a range (the reprs' text)."""
    lo, hi = float(np.min(mu)), float(np.max(mu))
    return f"mu={lo:.4g}" if lo == hi else f"mu={lo:.4g}..{hi:.4g}"


def _check_orientation(orientation, *, source, field: str) -> None:
    if not isinstance(orientation, str) or orientation not in ORIENTATIONS:
        raise InputError(f"must be auto, outward or inward, got {orientation!r}", source=source, field=field)


def _as_array(value, name: str, source) -> np.ndarray:
    """``value`` as a float array; TypeError naming the argument for things that are not numbers."""
    if isinstance(value, (str, bytes)) or value is None:
        raise TypeError(f"{source}: {name} must be an array of numbers, got {type(value).__name__}")
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{source}: {name} must be an array of numbers, got {type(value).__name__}") from None
    return a


@dataclass(frozen=True, eq=False)
class Candidates:
    """Immutable set of contact candidates: ``points`` (n, d) in the object frame (m, by convention),
    unit **outward** ``normals`` (n, d) (forces push along ``-normals``), friction ``mu`` (n,) and
    integer ``labels`` (n,) (face id, -1: unknown); index i is row i. See the module docstring.

    The constructor checks shapes and values (finite, non-zero normals, ``mu >= 0``) and, with
    ``orientation`` ``"auto"`` (the default), refuses normals that point into the object
    (:func:`check_outward`), as a config does; ``"outward"`` trusts them, ``"inward"`` flips them."""

    points: np.ndarray
    normals: np.ndarray
    mu: np.ndarray
    labels: np.ndarray = field(default=None)
    source: str = "candidates"
    orientation: InitVar[str] = "auto"

    def __post_init__(self, orientation):
        src = self.source
        _check_orientation(orientation, source=src, field="orientation")
        pts = _as_array(self.points, "points", src)
        nrm = _as_array(self.normals, "normals", src)
        if pts.ndim != 2 or pts.shape[1] not in (2, 3):
            raise InputError(f"points must be an (n, 2) or (n, 3) array, got shape {pts.shape}",
                             source=src, field="points")
        if nrm.shape != pts.shape:
            raise InputError(f"normals shape {nrm.shape} differs from points shape {pts.shape}",
                             source=src, field="normals")
        if len(pts) == 0:
            raise InputError("no candidates", source=src, field="points")
        for name, arr in (("points", pts), ("normals", nrm)):
            check_array(arr, source=src, field=name)
        norms = np.linalg.norm(nrm, axis=1)
        if (norms < 1e-12).any():
            raise InputError(f"zero normal in row {int(np.argmax(norms < 1e-12))}", source=src, field="normals")
        mu = _as_array(self.mu, "mu", src)
        if mu.ndim > 1 or (mu.ndim == 1 and len(mu) not in (1, len(pts))):
            raise InputError(f"mu must be a number or one per candidate ({len(pts)}), got shape {mu.shape}",
                             source=src, field="mu")
        mu = np.broadcast_to(mu, (len(pts),))
        check_array(mu, source=src, field="mu")
        if (mu < 0).any():
            raise InputError(f"negative friction coefficient in row {int(np.argmax(mu < 0))}", source=src, field="mu")
        labels = np.full(len(pts), -1) if self.labels is None else np.asarray(self.labels)
        if labels.shape not in ((), (len(pts),)) or not (labels.dtype.kind in "iu" or labels.size == 0):
            raise InputError(f"labels must be integers, one per candidate ({len(pts)}), got {labels.dtype} array "
                             f"of shape {labels.shape}", source=src, field="labels")
        labels = np.broadcast_to(labels, (len(pts),))
        if orientation == "inward":
            nrm = -nrm
        elif orientation == "auto":
            check_outward(pts, nrm, source=src, field="normals", fix=_API_FIX)
        object.__setattr__(self, "points", _frozen(pts))
        object.__setattr__(self, "normals", _frozen(nrm / norms[:, None]))
        object.__setattr__(self, "mu", _frozen(mu))
        object.__setattr__(self, "labels", _frozen(labels, dtype=int))

    def __repr__(self) -> str:  # the counts and ranges, never the arrays
        return f"Candidates(n={self.n}, dim={self.dim}, {mu_text(self.mu)}, source={_TEXT.repr(self.source)})"

    @property
    def n(self) -> int:
        return len(self.points)

    @property
    def dim(self) -> int:
        return self.points.shape[1]

    def __len__(self) -> int:
        return self.n

    def subset(self, index) -> "Candidates":
        index = np.asarray(index)
        return Candidates(self.points[index], self.normals[index], self.mu[index], self.labels[index], self.source,
                          "outward")

    def transformed(self, rotation, translation) -> "Candidates":
        """Rigidly move the candidates: p -> R p + t, n -> R n."""
        R = np.asarray(rotation, dtype=float)
        t = np.asarray(translation, dtype=float)
        return Candidates(self.points @ R.T + t, self.normals @ R.T, self.mu, self.labels, self.source, "outward")

    def with_mu(self, mu) -> "Candidates":
        return Candidates(self.points, self.normals, mu, self.labels, self.source, "outward")

    @classmethod
    def from_arrays(cls, points, normals, mu, labels=None, *, orientation: str = "auto",
                    source: str = "candidates") -> "Candidates":
        """Candidates from arrays, checked as a config's are: ``points`` (n, d) (m), ``normals`` (n, d)
        (normalized here; zero or non-finite ones refused), ``mu`` (a number or one per candidate,
        >= 0; point and soft contacts need ``mu >= 1e-3``, checked by ``GraspProblem``), ``labels``.

        ``orientation`` is ``[candidates] normals`` of a config: ``"auto"`` (the default) refuses
        normals that point into the object (:func:`check_outward`: ``n . (p - c) < 0`` on the
        majority, ``c`` the points' centroid), ``"outward"`` trusts them, ``"inward"`` flips them."""
        return cls(points, normals, mu, labels, source, orientation)

    def digest(self) -> str:
        """SHA-256 of the candidate arrays (points, normals, mu), for certificates and run ids."""
        h = hashlib.sha256()
        for a in (self.points, self.normals, self.mu):
            h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
        return h.hexdigest()

    def to_csv(self, path) -> None:
        cols = ["x", "y", "z"][: self.dim] + ["nx", "ny", "nz"][: self.dim] + ["mu"]
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for p, nv, m in zip(self.points, self.normals, self.mu):
                w.writerow([repr(float(v)) for v in (*p, *nv, m)])

    @classmethod
    def from_csv(cls, path, default_mu: float | None = None, normals: str = "auto") -> "Candidates":
        """Read a UTF-8 CSV (a byte-order mark is allowed) with header ``x,y,nx,ny`` (2D) or
        ``x,y,z,nx,ny,nz`` (3D), optional ``mu`` (a number per row) and ``label`` (an integer per row)
        columns; each column once. Normals are normalized on load; rows keep their order.

        ``normals``: ``"auto"`` refuses normals that point into the object (:func:`check_outward`),
        ``"outward"`` trusts them, ``"inward"`` flips them."""
        path = Path(path)
        src = str(path)
        _check_orientation(normals, source=src, field="candidates.normals")
        if not path.is_file():
            raise InputError("file not found", source=src, field="candidates.file")
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise InputError(f"cannot read: {exc.strerror or exc}", source=src, field="candidates.file") from None
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as e:
            raise InputError(f"not UTF-8 text (byte 0x{raw[e.start]:02x} at offset {e.start})", source=src,
                             field="candidates.file") from None
        try:
            # no quoting: split lines directly; else the csv module
            lines = (line.split(",") for line in text.splitlines()) if '"' not in text and "\r" not in text \
                else csv.reader(io.StringIO(text, newline=""))
            rows = [(k, r) for k, r in enumerate(lines, start=1) if r and (len(r) > 1 or r[0].strip())]
        except csv.Error as exc:
            raise InputError(f"not a readable CSV: {exc}", source=src, field="candidates.file") from None
        if not rows:
            raise InputError("empty file", source=src, field="candidates.file")
        header = [h.strip().lower() for h in rows[0][1]]
        if header[:2] != ["x", "y"]:
            raise InputError(f"header must start with x,y (got {','.join(header)[:80]})", source=src, field="header")
        dup = sorted({c for c in header if header.count(c) > 1})
        if dup:
            raise InputError(f"column(s) {','.join(dup)} given more than once", source=src, field="header")
        dim = 3 if "z" in header else 2
        need = ["x", "y", "z", "nx", "ny", "nz"] if dim == 3 else ["x", "y", "nx", "ny"]
        allowed = set(need) | {"mu", "label"}
        missing = [c for c in need if c not in header]
        if missing:
            raise InputError(f"missing column(s) {','.join(missing)}", source=src, field="header")
        unknown = [c for c in header if c not in allowed]
        if unknown:
            raise InputError(f"unknown column(s) {','.join(unknown)[:80]}", source=src, field="header")
        data, labels = _fast_numbers(rows[1:], header, "_" in text)
        if data is None:  # something is off: the careful reader names the first bad cell
            data, labels = _careful_numbers(rows[1:], header, src)
        if not len(data):
            raise InputError("no data rows", source=src, field="candidates.file")
        a = np.array(data)
        cols = [c for c in header if c != "label"]
        col = {c: a[:, cols.index(c)] for c in cols}
        lines = [k for k, _ in rows[1:]]
        pts = np.column_stack([col[c] for c in need[:dim]])
        nrm = np.column_stack([col[c] for c in need[dim:]])
        zero = np.linalg.norm(nrm, axis=1) < 1e-12
        if zero.any():
            raise InputError(f"line {lines[int(np.argmax(zero))]}: zero normal", source=src, field="normal")
        if "mu" in col:
            mu = col["mu"]
        elif default_mu is not None:
            mu = np.full(len(a), float(default_mu))
        else:
            raise InputError("no mu column and no grasp.mu given", source=src, field="mu")
        if (np.asarray(mu) < 0).any():
            raise InputError(f"line {lines[int(np.argmax(np.asarray(mu) < 0))]}: negative mu", source=src, field="mu")
        if normals == "auto":
            check_outward(pts, nrm, source=src, field="normals")
        return cls(pts, nrm, mu, np.array(labels, dtype=int) if labels else None, src,
                   "inward" if normals == "inward" else "outward")


def _fast_numbers(rows, header, underscores: bool):
    """(values (rows, numeric columns), labels) of well-formed CSV rows at numpy speed, or (None, None)
    when any row is not (then :func:`_careful_numbers` reports it)."""
    width = len(header)
    if underscores or any(len(r) != width for _, r in rows):
        return None, None
    numeric = [i for i, c in enumerate(header) if c != "label"]
    try:
        a = np.array([[r[i] for i in numeric] for _, r in rows], dtype=float)
    except ValueError:
        return None, None
    if a.size and (not np.isfinite(a).all() or np.abs(a).max() > MAX_ABS):
        return None, None
    labels = []
    if "label" in header:
        k = header.index("label")
        cells = [r[k].strip() for _, r in rows]
        if not all(_INTEGER.fullmatch(c) for c in cells):
            return None, None
        labels = [int(c) for c in cells]
        if labels and max(map(abs, labels)) > MAX_ABS:
            return None, None
    return a.reshape(len(rows), len(numeric)), labels


def _careful_numbers(rows, header, src):
    """The same as :func:`_fast_numbers`, cell by cell, raising InputError at the first bad one."""
    data, labels = [], []
    for lineno, r in rows:
        if len(r) != len(header):
            raise InputError(f"line {lineno}: expected {len(header)} values, got {len(r)}", source=src, field="row")
        row = []
        for name, cell in zip(header, r):
            c = cell.strip()
            if name == "label":
                if not _INTEGER.fullmatch(c) or abs(int(c)) > MAX_ABS:
                    raise InputError(f"line {lineno}: label must be an integer, got {c[:40]!r}", source=src,
                                     field="label")
                labels.append(int(c))
                continue
            try:
                if "_" in c:  # float() accepts 1_0
                    raise ValueError
                v = float(c)
            except ValueError:
                raise InputError(f"line {lineno}: not a number: {c[:40]!r}", source=src, field=name) from None
            if not np.isfinite(v):
                raise InputError(f"line {lineno}: non-finite value {c[:40]!r}", source=src, field=name)
            if abs(v) > MAX_ABS:
                raise InputError(f"line {lineno}: magnitude {v:.3g} exceeds the limit {MAX_ABS:g} (rescale the "
                                 "units)", source=src, field=name)
            row.append(v)
        data.append(row)
    return np.array(data, dtype=float).reshape(len(data), len(header) - ("label" in header)), labels
