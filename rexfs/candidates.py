"""Contact candidates: plain arrays that every search consumes.

Conventions
-----------
* ``points``  (n, d) contact positions in the object frame, d = 2 (planar) or 3 (spatial).
* ``normals`` (n, d) unit **outward** surface normals, as meshes store them. Contact forces push
  *into* the object, i.e. along ``-normals`` (the inward normal).
* ``mu``      (n,)  Coulomb friction coefficient of each candidate (>= 0).
* ``labels``  (n,)  integer face / edge / surface id the candidate was sampled on (-1 if unknown).

Rows keep their order: index 0 is the first candidate (the first data row of a CSV file).
The arrays are read-only; a :class:`Candidates` is immutable.
"""

from __future__ import annotations

import csv
import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .arrays import frozen as _frozen
from .errors import InputError


@dataclass(frozen=True, eq=False)
class Candidates:
    """Immutable set of contact candidates (see module docstring for conventions)."""

    points: np.ndarray
    normals: np.ndarray
    mu: np.ndarray
    labels: np.ndarray = field(default=None)
    source: str = "candidates"

    def __post_init__(self):
        pts = np.asarray(self.points, dtype=float)
        nrm = np.asarray(self.normals, dtype=float)
        src = self.source
        if pts.ndim != 2 or pts.shape[1] not in (2, 3):
            raise InputError(f"points must be an (n, 2) or (n, 3) array, got shape {pts.shape}",
                             source=src, field="points")
        if nrm.shape != pts.shape:
            raise InputError(f"normals shape {nrm.shape} differs from points shape {pts.shape}",
                             source=src, field="normals")
        if len(pts) == 0:
            raise InputError("no candidates", source=src, field="points")
        for name, arr in (("points", pts), ("normals", nrm)):
            bad = ~np.isfinite(arr).all(axis=1)
            if bad.any():
                raise InputError(f"non-finite value in row {int(np.argmax(bad))}", source=src, field=name)
        norms = np.linalg.norm(nrm, axis=1)
        if (norms < 1e-12).any():
            raise InputError(f"zero normal in row {int(np.argmax(norms < 1e-12))}", source=src, field="normals")
        mu = np.broadcast_to(np.asarray(self.mu, dtype=float), (len(pts),))
        if not np.isfinite(mu).all():
            raise InputError(f"non-finite friction in row {int(np.argmax(~np.isfinite(mu)))}", source=src, field="mu")
        if (mu < 0).any():
            raise InputError(f"negative friction coefficient in row {int(np.argmax(mu < 0))}", source=src, field="mu")
        labels = np.full(len(pts), -1) if self.labels is None else np.broadcast_to(np.asarray(self.labels), (len(pts),))
        object.__setattr__(self, "points", _frozen(pts))
        object.__setattr__(self, "normals", _frozen(nrm / norms[:, None]))
        object.__setattr__(self, "mu", _frozen(mu))
        object.__setattr__(self, "labels", _frozen(labels, dtype=int))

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
        return Candidates(self.points[index], self.normals[index], self.mu[index], self.labels[index], self.source)

    def transformed(self, rotation, translation) -> "Candidates":
        """Rigidly move the candidates: p -> R p + t, n -> R n."""
        R = np.asarray(rotation, dtype=float)
        t = np.asarray(translation, dtype=float)
        return Candidates(self.points @ R.T + t, self.normals @ R.T, self.mu, self.labels, self.source)

    def with_mu(self, mu) -> "Candidates":
        return Candidates(self.points, self.normals, mu, self.labels, self.source)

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
    def from_csv(cls, path, default_mu: float | None = None) -> "Candidates":
        """Read a CSV with header ``x,y,nx,ny`` (2D) or ``x,y,z,nx,ny,nz`` (3D), optional ``mu`` and
        ``label`` columns. Normals are normalized on load; rows keep their order."""
        path = Path(path)
        src = str(path)
        if not path.is_file():
            raise InputError("file not found", source=src, field="candidates.file")
        try:
            with open(path, newline="") as fh:
                rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"cannot read: {exc}", source=src, field="candidates.file") from None
        if not rows:
            raise InputError("empty file", source=src, field="candidates.file")
        header = [h.strip().lower() for h in rows[0]]
        if header[:2] != ["x", "y"]:
            raise InputError(f"header must start with x,y (got {','.join(header)})", source=src, field="header")
        dim = 3 if "z" in header else 2
        need = ["x", "y", "z", "nx", "ny", "nz"] if dim == 3 else ["x", "y", "nx", "ny"]
        allowed = set(need) | {"mu", "label"}
        missing = [c for c in need if c not in header]
        if missing:
            raise InputError(f"missing column(s) {','.join(missing)}", source=src, field="header")
        unknown = [c for c in header if c not in allowed]
        if unknown:
            raise InputError(f"unknown column(s) {','.join(unknown)}", source=src, field="header")
        data = []
        for lineno, r in enumerate(rows[1:], start=2):
            if len(r) != len(header):
                raise InputError(f"line {lineno}: expected {len(header)} values, got {len(r)}", source=src, field="row")
            try:
                data.append([float(c) for c in r])
            except ValueError:
                raise InputError(f"line {lineno}: not a number", source=src, field="row") from None
        if not data:
            raise InputError("no data rows", source=src, field="candidates.file")
        a = np.array(data)
        col = {c: a[:, header.index(c)] for c in header}
        for lineno, row in enumerate(a, start=2):
            if not np.isfinite(row).all():
                bad = header[int(np.argmax(~np.isfinite(row)))]
                raise InputError(f"line {lineno}: non-finite value", source=src, field=bad)
        pts = np.column_stack([col[c] for c in need[:dim]])
        nrm = np.column_stack([col[c] for c in need[dim:]])
        zero = np.linalg.norm(nrm, axis=1) < 1e-12
        if zero.any():
            raise InputError(f"line {int(np.argmax(zero)) + 2}: zero normal", source=src, field="normal")
        if "mu" in col:
            mu = col["mu"]
        elif default_mu is not None:
            mu = np.full(len(a), float(default_mu))
        else:
            raise InputError("no mu column and no grasp.mu given", source=src, field="mu")
        if (np.asarray(mu) < 0).any():
            raise InputError(f"line {int(np.argmax(np.asarray(mu) < 0)) + 2}: negative mu", source=src, field="mu")
        labels = col["label"].astype(int) if "label" in col else None
        return cls(pts, nrm, mu, labels, source=src)
