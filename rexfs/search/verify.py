"""``rexfs verify DIR``: check a fast search's claim with independent code.

What defines the claim is never taken from the certificate. The verifier rebuilds the problem from
the run folder's ``config.toml`` (+ ``candidates.csv``; see :mod:`rexfs.problem.resolved`, read by
:class:`rexfs.problem.run_folder.RunFolder`) -- or from the
user's own config with ``--config`` -- and requires its digest to equal the one ``result.json``
names (the config records the nominal problem and its margins: loading it re-derives the robust
problem searched with the same :func:`rexfs.problem.margins.robust`, so a certificate of another
problem -- margins edited away -- names another digest; a position tolerance's claim also needs ``rho <= R``, its recorded force bound); it reads the claim (status, rho, contacts,
the ranked top K) from ``result.json``; the tolerance is its own (``--tol``, default the ``search.tol`` of that config). ``certificate.json``
supplies evidence only (duals, per-vertex forces, solver-decided combinations), parsed strictly:
any NaN, infinity, wrong shape or type rejects it.

Nothing here imports the search, the support-value code or the Subproblem 2 builder; what a contact
model allows is its ``verifier_*`` methods (:mod:`rexfs.problem.contacts`: object-frame forces,
sharing no code with the search's rows and support values). The checks:

1. every claimed combination: at every vertex of W_R (one entry each, in order) the stored forces
   balance the vertex inside the friction cones (so rho is an *upper* bound), the stored dual gives
   the matching *lower* bound through the verifier's own support values (soft fingers: its own
   SOCP), and a fresh SOCP written here (solved through :func:`rexfs.solvers.solve_conic`) gives the
   same value (to ``VALUE_TOL``);
2. every other combination: an enumeration over the verifier's own cluster tree, bounding tuples of
   clusters with its own support values of the certificate's duals, proves
   ``rho_N >= rho_K (1 - tol)`` (for an infeasible claim, ``rho_N > INFEASIBLE_RATIO F``, F the task's
   scale of :mod:`rexfs.problem.scaling`, computed here); a combination left unproved passes only if the
   certificate lists it as decided by the solver at one vertex and the SOCP here agrees. The first
   combination that is neither proved nor so listed ends the check (work bounded by the evidence);
3. everything else ``result.json`` states about the problem and the grasp must be what the rebuilt
   config gives, the first difference named by its path: the claimed grasp's per-vertex values and
   its worst vertex's forces (:func:`_per_vertex_claim`, in step 1), then, once the certificate holds,
   the ``problem`` block, ``margins``, ``units``, the contacts' points, normals and mu, and the config
   echo (``config.document``, the config as the user wrote it: its fingers, contact model, margins,
   tolerance, criterion, the mu of sampled candidates and the W_R its ``[task]`` builds;
   :func:`_check_statements`). How the candidates were made (``[object]``, ``[sampling]``) is not
   re-derived: the folder holds the candidates themselves.

Every JSON file is read by the tools' one strict reader (:func:`rexfs.io.read_json`); one it refuses
(a key twice, NaN, nested too deep, not JSON) is bad input (``Report.bad_input``, the CLI's exit 2).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numba import njit

from .certificate import FORMAT
from ..errors import InputError
from ..problem.resolved import problem_digest
from ..problem.run_folder import RESULT, RunFolder
from ..problem.scaling import INFEASIBLE_RATIO
from ..solvers import solve_conic
from ..solvers.conic import NAMED_CONES, ConicProblem, SecondOrder, Zero
from ..solvers.status import INEXACT, INFEASIBLE, OPTIMAL
from ..spatial import skew

VALUE_TOL = 1e-6  # relative accuracy of a claimed combination's value (the solvers' accuracy is ~1e-8)
FEAS_TOL = 1e-6  # residual of balance and cones, relative to the task's scale
SAFETY = 1e-9  # relative margin on the float64 sums of the enumeration
BATCH = 4096


@dataclass
class Report:
    """Outcome of a verification: ``ok``, the violations, what was checked, ``not_applicable``
    (why a folder has nothing to verify: another job, an unfinished or uncertified search) and
    ``bad_input`` (a file of the folder that is not one unambiguous JSON document)."""

    ok: bool = True
    problems: list = field(default_factory=list)
    checked: dict = field(default_factory=dict)
    not_applicable: str | None = None
    bad_input: str | None = None  # a file no JSON reader may trust (rexfs.io.read_json): the CLI's exit 2

    def fail(self, msg: str) -> "Report":
        self.ok = False
        self.problems.append(msg)
        return self


class Rejected(ValueError):
    """Malformed evidence or claim; the message names the file and the field."""


# ---- strict reading ----------------------------------------------------------------------------------


def _read(folder: RunFolder, name: str):
    """The file ``name`` of ``folder`` through the tools' one strict JSON reader (:func:`rexfs.io.read_json`:
    a key twice, NaN, nesting too deep ... is an InputError, bad input); a missing file is a :class:`Rejected`."""
    if not folder.has(name):
        raise Rejected(f"{name}: missing")
    return folder.read_json(name, source=name)


def _array(value, shape, where: str) -> np.ndarray:
    """A finite float array of the given shape (None: any length) from JSON lists of numbers."""
    def numeric(x):
        return isinstance(x, (int, float)) and not isinstance(x, bool)

    def ok(x, dims):
        if not dims:
            return numeric(x)
        return isinstance(x, list) and (dims[0] is None or len(x) == dims[0]) and all(ok(e, dims[1:]) for e in x)

    if not ok(value, list(shape)):
        raise Rejected(f"{where}: must be an array of numbers of shape {tuple('n' if s is None else s for s in shape)}")
    a = np.array(value, dtype=float) if len(value) or not shape else np.zeros((0, *shape[1:]))
    if not np.isfinite(a).all():
        raise Rejected(f"{where}: non-finite value")
    return a


def _int_list(value, where: str, n: int, m: int) -> tuple:
    if (not isinstance(value, list) or len(value) != m
            or not all(isinstance(i, int) and not isinstance(i, bool) and 0 <= i < n for i in value)
            or len(set(value)) != m):
        raise Rejected(f"{where}: must be {m} distinct candidate indices in [0, {n})")
    return tuple(sorted(value))


def _number(value, where: str, *, allow_none=False):
    if value is None and allow_none:
        return None
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value < 0:
        raise Rejected(f"{where}: must be a finite number >= 0, got {value!r}")
    return float(value)


def _table(value, where: str) -> dict:
    if not isinstance(value, dict):
        raise Rejected(f"{where}: must be a JSON object, got {type(value).__name__}")
    return value


# ---- independent physics --------------------------------------------------------------------------


def _scales(points, origin, vertices):
    """(L, F): the task's length and force scales (rexfs.problem.scaling's definition, computed afresh)."""
    r = points - origin
    L = float(np.linalg.norm(r, axis=1).max())
    L = L if L > 0 else 1.0
    d = points.shape[1]
    F = float(max(np.abs(vertices[:, :d]).max(), np.abs(vertices[:, d:]).max() / L))
    return L, (F if F > 0 else 1.0)




def _grasp_wrench(points, origin, forces, normals=None, torsions=None):
    """sum_i (f_i, (p_i - o) x f_i [+ tau_i n_in]) with the REFS sign convention (balance: = -w)."""
    r = points - origin
    if points.shape[1] == 2:
        m = r[:, 0] * forces[:, 1] - r[:, 1] * forces[:, 0]
        return np.concatenate([forces.sum(0), [m.sum()]])
    m = np.cross(r, forces).sum(0)
    if torsions is not None:
        m = m - (torsions[:, None] * normals).sum(0)  # tau about the inward normal -n
    return np.concatenate([forces.sum(0), m])


def _sigma(points, normals, mu, origin, Y, model):
    """sigma_i(y) = max (G_i^T y).f over the cone and the unit ball (the model's own formula)."""
    r = points - origin
    d = points.shape[1]
    out = np.empty((len(points), len(Y)))
    for i in range(len(points)):
        if d == 2:
            g = np.column_stack([Y[:, 0] - r[i, 1] * Y[:, 2], Y[:, 1] + r[i, 0] * Y[:, 2]])
        else:
            g = Y[:, :3] + np.cross(Y[:, 3:], r[i])
        out[i] = model.verifier_support(g, -normals[i], mu[i], Y[:, d:])
    return out


def _socp_value(points, normals, mu, origin, w, model):
    """Subproblem 2 written afresh: variables (phi, f_1..f_m [, tau_1 / L..tau_m / L]) in the task's
    units (positions / L about the origin, wrench / its largest component)."""
    m, d = points.shape
    L = max(float(np.linalg.norm(points - origin, axis=1).max()), 1e-300)
    P = (points - origin) / L
    Dw = 3 if d == 2 else 6
    wn = np.array(w, float)
    wn[d:] /= L
    scale = float(np.abs(wn).max()) or 1.0
    wn /= scale
    torsion = model.torsion
    nv = 1 + m * d + (m if torsion else 0)
    rows, b, cones = [], [], []
    A = np.zeros((Dw, nv))
    for i in range(m):
        Gi = np.zeros((Dw, d))
        Gi[:d, :d] = np.eye(d)
        ri = P[i]
        if d == 2:
            Gi[2] = [-ri[1], ri[0]]
        else:
            Gi[3:] = skew(ri)
        A[:, 1 + i * d: 1 + (i + 1) * d] = Gi
        if torsion:
            A[3:, 1 + m * d + i] = -normals[i]
    rows.append(A)
    b.append(-wn)
    cones.append(Zero(Dw))
    for i in range(m):
        fcols = slice(1 + i * d, 1 + (i + 1) * d)
        R = np.zeros((1 + d, nv))  # ||f|| <= phi
        R[0, 0] = -1
        R[1:, fcols] = -np.eye(d)
        rows.append(R)
        b.append(np.zeros(1 + d))
        cones.append(SecondOrder(1 + d))
        for cone, Fc, Tc in model.verifier_cones(-normals[i], mu[i]):  # s = F f + T tau in the cone
            C = np.zeros((len(Fc), nv))
            C[:, fcols] = -Fc
            if torsion:
                C[:, 1 + m * d + i] = -Tc * L  # the variable is tau / L
            rows.append(C)
            b.append(np.zeros(len(Fc)))
            cones.append(NAMED_CONES[cone](len(Fc)))
    q = np.zeros(nv)
    q[0] = 1
    sol = solve_conic(ConicProblem(q, np.vstack(rows), np.concatenate(b), cones))
    return sol.status, sol.value * scale


# ---- independent enumeration ----------------------------------------------------------------------


class _Tree:
    """Binary tree by recursive median split of (positions, normals); node v holds members[v]."""

    def __init__(self, points, normals):
        scale = max(np.ptp(points, axis=0).max(), 1e-300)
        X = np.hstack([(points - points.mean(0)) / scale, normals])
        self.members, self.left, self.right = [], [], []
        stack = [(np.arange(len(points)), -1, 0)]
        while stack:
            idx, parent, side = stack.pop()
            v = len(self.members)
            self.members.append(idx)
            self.left.append(-1)
            self.right.append(-1)
            if parent >= 0:
                (self.left if side == 0 else self.right)[parent] = v
            if len(idx) > 1:
                axis = int(np.argmax(np.ptp(X[idx], axis=0)))
                idx = idx[np.argsort(X[idx, axis], kind="mergesort")]
                half = len(idx) // 2
                stack += [(idx[half:], v, 1), (idx[:half], v, 0)]
        self.left, self.right = np.array(self.left), np.array(self.right)
        self.size = np.array([len(x) for x in self.members])
        self.leaf_candidate = np.array([x[0] if len(x) == 1 else -1 for x in self.members])

    def node_max(self, sig: np.ndarray) -> np.ndarray:
        """(nodes, K): the largest support of a node's members."""
        out = np.empty((len(self.members), sig.shape[1]))
        for v in range(len(self.members) - 1, -1, -1):  # children come after their parent
            if self.left[v] < 0:
                out[v] = sig[self.leaf_candidate[v]]
            else:
                out[v] = np.maximum(out[self.left[v]], out[self.right[v]])
        return out


def _split(tree: _Tree, T: np.ndarray, m: int) -> np.ndarray:
    """Every tuple's largest node split: a of its q copies to the left child, q - a to the right."""
    size = tree.size[T]
    rows = np.arange(len(T))
    node = T[rows, size.argmax(axis=1)]
    same = T == node[:, None]
    q = same.sum(axis=1)
    L, R = tree.left[node], tree.right[node]
    rank = np.cumsum(same, axis=1) - 1
    out = []
    for a in range(m + 1):
        ok = (a <= q) & (a <= tree.size[L]) & (q - a <= tree.size[R])
        if ok.any():
            Tc = T[ok].copy()
            repl = np.where(rank[ok] < a, L[ok][:, None], R[ok][:, None])
            Tc[same[ok]] = repl[same[ok]]
            out.append(Tc)
    return np.vstack(out) if out else np.zeros((0, m), np.int64)


_BLOCK = 64  # duals per early-exit test of _unproved


@njit(cache=True, nogil=True, boundscheck=False)
def _unproved(nodemax, T, t):  # pragma: no cover - compiled
    """For tuples ``T`` (B, m): True where no dual proves the tuple, i.e. ``S_k = sum_f nodemax[T_f, k]``
    (float64, summed in finger order) is ``< t_k`` for no k. A tuple's duals are taken in blocks of
    :data:`_BLOCK` (the block's sums, then a count of ``S_k < t_k``: loops of fixed length, which the
    compiler vectorizes), stopping at the first block that proves it. (The verifier's own loop: it
    shares no code with the search's kernels.)"""
    B, m = T.shape
    K = nodemax.shape[1]
    keep = np.ones(B, np.bool_)
    S = np.empty(_BLOCK)
    for b in range(B):
        for k0 in range(0, K - K % _BLOCK, _BLOCK):
            row = nodemax[T[b, 0], k0:k0 + _BLOCK]
            for i in range(_BLOCK):
                S[i] = row[i]
            for f in range(1, m):
                row = nodemax[T[b, f], k0:k0 + _BLOCK]
                for i in range(_BLOCK):
                    S[i] += row[i]
            tb = t[k0:k0 + _BLOCK]
            proved = 0
            for i in range(_BLOCK):
                proved += S[i] < tb[i]
            if proved:
                keep[b] = False
                break
        if keep[b]:
            for k in range(K - K % _BLOCK, K):
                s = nodemax[T[b, 0], k]
                for f in range(1, m):
                    s += nodemax[T[b, f], k]
                if s < t[k]:
                    keep[b] = False
                    break
    return keep


def _enumerate(tree: _Tree, nodemax, h, m, threshold, covered):
    """Depth-first over tuples of clusters. A tuple is proved when some dual gives
    ``S * threshold < h``. Yields the leaf combinations left unproved, in order; ``covered(combo)``
    says whether the caller accepts one (a claimed or solver-decided combination) -- the first it
    does not accept stops the enumeration. Returns the number of tuples visited."""
    visited = 0
    stack = [np.zeros((1, m), np.int64)]
    t = h / (threshold * (1 + SAFETY))
    while stack:
        T = stack.pop()
        if len(T) > BATCH:
            stack += np.array_split(T, -(-len(T) // BATCH))
            continue
        visited += len(T)
        if len(h):
            T = T[_unproved(nodemax, T, t)]
        leaf = (tree.left[T] < 0).all(axis=1)
        for tup in T[leaf]:
            if not covered(tuple(sorted(int(tree.leaf_candidate[v]) for v in tup))):
                return visited, False
        if (~leaf).any():
            stack.append(_split(tree, T[~leaf], m))
    return visited, True


# ---- the check --------------------------------------------------------------------------------


def _claims(result: dict, top_k: int, n: int, m: int, tol: float) -> tuple[str, list]:
    """(status, [(rho, combo)] ranked) from result.json, checked for shape and order."""
    status = result.get("status")
    if status not in ("optimal", "infeasible"):
        raise Rejected(f"result.json: status: {status!r} carries no certificate")
    if status == "infeasible":
        if result.get("rho") is not None or result.get("contacts") not in ([], None):
            raise Rejected("result.json: an infeasible claim with a rho or contacts")
        return status, []
    rho = _number(result.get("rho"), "result.json: rho")
    contacts = _int_list(result.get("contacts"), "result.json: contacts", n, m)
    top = result.get("top")
    if top is None:
        if top_k > 1:
            raise Rejected(f"result.json: top: the ranked list of top = {top_k} is missing")
        ranked = [(rho, contacts)]
    else:
        if not isinstance(top, list) or not top:
            raise Rejected("result.json: top: must be a non-empty list")
        if len(top) > min(top_k, math.comb(n, m)):
            raise Rejected(f"result.json: top: {len(top)} entries, but the config asks for top = {top_k}")
        ranked = []
        for k, e in enumerate(top):
            e = _table(e, f"result.json: top[{k}]")
            ranked.append((_number(e.get("rho"), f"result.json: top[{k}].rho"),
                           _int_list(e.get("contacts"), f"result.json: top[{k}].contacts", n, m)))
    if ranked[0] != (rho, contacts) and (ranked[0][1] != contacts or abs(ranked[0][0] - rho) > VALUE_TOL * rho):
        raise Rejected("result.json: top[0] differs from rho / contacts")
    if len({c for _, c in ranked}) != len(ranked):
        raise Rejected("result.json: top: a combination is listed twice")
    for k in range(1, len(ranked)):
        if ranked[k][0] < ranked[k - 1][0] * (1 - tol):
            raise Rejected(f"result.json: top[{k}] has a lower rho than top[{k - 1}]")
    return status, ranked


def _evidence(cert, l: int, D: int, m: int, d: int, n: int, torsion: bool) -> tuple:
    cert = _table(cert, "certificate.json")
    if cert.get("format") != FORMAT:
        raise Rejected(f"certificate.json: format: {cert.get('format')!r}, expected {FORMAT!r}")
    duals = cert.get("duals")
    Y = np.zeros((0, D)) if duals == [] else _array(duals, (None, D), "certificate.json: duals")
    incumbents = {}
    inc = cert.get("incumbents")
    if not isinstance(inc, list):
        raise Rejected("certificate.json: incumbents: must be a list")
    for k, e in enumerate(inc):
        where = f"certificate.json: incumbents[{k}]"
        e = _table(e, where)
        combo = _int_list(e.get("contacts"), f"{where}.contacts", n, m)
        per = e.get("per_vertex")
        if not isinstance(per, list) or len(per) != l:
            raise Rejected(f"{where}.per_vertex: needs one entry for each of the {l} vertices of W_R")
        rows = []
        for j, pv in enumerate(per):
            pv = _table(pv, f"{where}.per_vertex[{j}]")
            rows.append((_array(pv.get("forces"), (m, d), f"{where}.per_vertex[{j}].forces"),
                         _array(pv.get("dual"), (D,), f"{where}.per_vertex[{j}].dual"),
                         _array(pv.get("torsions"), (m,), f"{where}.per_vertex[{j}].torsions") if torsion else None))
        incumbents[combo] = rows
    decided = {}
    sd = cert.get("solver_decided")
    if not isinstance(sd, list):
        raise Rejected("certificate.json: solver_decided: must be a list")
    for k, e in enumerate(sd):
        e = _table(e, f"certificate.json: solver_decided[{k}]")
        j = e.get("vertex")
        if not isinstance(j, int) or isinstance(j, bool) or not 0 <= j < l:
            raise Rejected(f"certificate.json: solver_decided[{k}].vertex: must be a vertex index in [0, {l})")
        decided[_int_list(e.get("contacts"), f"certificate.json: solver_decided[{k}].contacts", n, m)] = j
    return Y, incumbents, decided


def verify(result: dict, cert, problem, *, tol: float = 1e-6, top: int = 1, solve_socp: bool = True) -> Report:
    """Check ``result`` (result.json's content) with the evidence ``cert`` (certificate.json's)
    against ``problem`` (rebuilt by the caller) for the ``top`` K claim, to relative ``tol``."""
    rep = Report()
    prob = problem
    C = prob.candidates
    P, Nrm, mu = np.asarray(C.points), np.asarray(C.normals), np.asarray(C.mu)
    V, O = np.asarray(prob.wrench_set.vertices), np.asarray(prob.wrench_set.origin)
    n, d = P.shape
    m, l, D = prob.fingers, len(V), V.shape[1]
    model = prob.contact
    rp = _table(result.get("problem"), "result.json: problem")
    if rp.get("digest") != problem_digest(prob):
        return rep.fail("result.json: problem.digest: the run names another problem than the config rebuilt here")
    status, ranked = _claims(result, top, n, m, tol)
    Y, incumbents, decided = _evidence(cert, l, D, m, d, n, model.torsion)
    L, F = _scales(P, O, V)
    factors = np.concatenate([np.full(d, 1 / F), np.full(D - d, 1 / (F * L))])
    # 1. the claimed combinations: evidence first, the verifier's own SOCPs last (after step 2)
    for rho, combo in ranked:
        rows = incumbents.get(combo)
        if rows is None:
            rep.fail(f"certificate.json: incumbents: no forces and duals for claimed combination {list(combo)}")
            continue
        idx = np.array(combo)
        uppers, lowers = [], []
        for j, (f, y, tau) in enumerate(rows):
            fmax = float(np.linalg.norm(f, axis=1).max())
            why = _not_holding(f, tau, P[idx], Nrm[idx], mu[idx], O, V[j], model, factors, F)
            if why:
                rep.fail(f"{list(combo)} vertex {j}: {why}")
            uppers.append(fmax)
            s = _sigma(P[idx], Nrm[idx], mu[idx], O, y[None, :], model)[:, 0].sum()
            hy = float(-V[j] @ y)
            lowers.append(hy / s if s > 0 else (np.inf if hy > 0 else 0.0))
        up, lo = max(uppers), max(lowers)
        if up > rho * (1 + VALUE_TOL):
            rep.fail(f"{list(combo)}: its forces need {up:.8g} > claimed rho {rho:.8g}")
        if lo < rho * (1 - VALUE_TOL) and model.exact_support:  # else the bound is loose, the SOCP decides
            rep.fail(f"{list(combo)}: its duals prove only {lo:.8g} < claimed rho {rho:.8g}")
    rep.checked.update({"claimed": len(ranked), "duals": len(Y), "tol": tol})
    if not rep.ok:
        return rep
    # 2. every other combination
    if status == "optimal" and len(ranked) == min(top, math.comb(n, m)):
        threshold = ranked[-1][0] * (1 - tol)
    else:  # infeasible, or fewer feasible combinations than asked for: all others are infeasible
        threshold = INFEASIBLE_RATIO * F
    claimed = {c for _, c in ranked}
    # 3. (last, once the rest holds) the claimed grasp's values at each vertex, as result.json states them
    per_vertex = (result, ranked, incumbents, P, Nrm, mu, O, V, model, factors, F)
    if threshold <= 0:  # rho = 0 claimed (the forces above are zero): no combination can do better
        rep.checked["tuples"] = 0
        return _per_vertex_claim(rep, *per_vertex)
    h = (-Y @ V.T).max(axis=1) if len(Y) else np.zeros(0)
    keep = h > 0
    Y, h = Y[keep], h[keep]
    tree = _Tree(P, Nrm)
    nodemax = tree.node_max(_sigma(P, Nrm, mu, O, Y, model)) if len(Y) else np.zeros((len(tree.size), 0))
    rechecked = [0]

    def covered(combo) -> bool:
        if combo in claimed:
            return True
        j = decided.get(combo)
        if j is None:
            rep.fail(f"combination {list(combo)} is not proved worse than the claim by the certificate's duals"
                     + (" and is not listed as decided by the solver" if decided else ""))
            return False
        idx = np.array(combo)
        st, val = _socp_value(P[idx], Nrm[idx], mu[idx], O, V[j], model)
        rechecked[0] += 1
        if st == INFEASIBLE or (st == OPTIMAL and val >= threshold):
            return True
        rep.fail(f"combination {list(combo)}: listed as decided by the solver at vertex {j}, but the verifier's "
                 f"SOCP gives {val:.8g} ({st}) < {threshold:.8g}")
        return False

    visited, _ = _enumerate(tree, nodemax, h, m, threshold, covered)
    rep.checked.update({"tuples": visited, "solver_rechecked": rechecked[0]})
    if rep.ok and solve_socp:
        _resolve_claimed(rep, ranked, incumbents, P, Nrm, mu, O, V, model, F)
    return _per_vertex_claim(rep, *per_vertex)


def _not_holding(f, tau, P, Nrm, mu, O, w, model, factors, F) -> str | None:
    """Why the forces ``f`` (torsions ``tau``) at the contacts ``P, Nrm, mu`` do not balance the wrench ``w``
    inside the friction cones (None: they do), to :data:`FEAS_TOL` of the task's scales."""
    fmax = float(np.linalg.norm(f, axis=1).max())
    res = (_grasp_wrench(P, O, f, Nrm, tau) + w) * factors
    if np.abs(res).max() > FEAS_TOL * max(1.0, fmax / F):
        return f"forces do not balance the wrench (relative residual {np.abs(res).max():.3g})"
    violation = model.verifier_violation(f, tau, Nrm, mu).max()
    if violation > FEAS_TOL * max(fmax, F):
        return f"a force leaves its friction cone by {violation:.3g}"
    return None


def _per_vertex_claim(rep, result, ranked, incumbents, P, Nrm, mu, O, V, model, factors, F) -> Report:
    """result.json's values of the claimed grasp (``ranked[0]``) at each W_R vertex: ``rho_per_vertex`` (one
    per vertex, each the largest force of the certificate's forces there, which step 1 and the SOCPs
    check, to ``VALUE_TOL`` of rho), ``worst_vertex`` (where the largest is reached) and ``worst_forces``
    (+ ``worst_torsions``: forces that hold that vertex within its value). An infeasible claim has none
    of them. Checked only once everything else holds (``rep.ok``)."""
    if not rep.ok:
        return rep
    if not ranked:
        if (result.get("rho_per_vertex"), result.get("worst_vertex"), result.get("worst_forces")) != ([], -1, None):
            rep.fail("result.json: rho_per_vertex, worst_vertex, worst_forces: an infeasible claim has no values "
                     "(an empty list, -1, null)")
        return rep
    rho, combo = ranked[0]
    idx = np.array(combo)
    P, Nrm, mu = P[idx], Nrm[idx], mu[idx]
    uppers = [float(np.linalg.norm(f, axis=1).max()) for f, _, _ in incumbents[combo]]
    values = _array(result.get("rho_per_vertex"), (len(V),), "result.json: rho_per_vertex")
    off = [j for j, (value, upper) in enumerate(zip(values, uppers)) if abs(value - upper) > VALUE_TOL * rho]
    if off:
        return rep.fail(f"result.json: rho_per_vertex[{off[0]}]: states {values[off[0]]:.8g}, the certificate's "
                        f"forces there need {uppers[off[0]]:.8g}")
    j = result.get("worst_vertex")
    vertex = isinstance(j, int) and not isinstance(j, bool) and 0 <= j < len(V)
    if not vertex or values[j] < values.max() - VALUE_TOL * rho:
        return rep.fail(f"result.json: worst_vertex: {j!r} is not a vertex where the largest rho_per_vertex is reached")
    f = _array(result.get("worst_forces"), P.shape, "result.json: worst_forces")
    tau = _array(result.get("worst_torsions"), (len(P),), "result.json: worst_torsions") if model.torsion else None
    why = _not_holding(f, tau, P, Nrm, mu, O, V[j], model, factors, F)
    need = float(np.linalg.norm(f, axis=1).max())
    if why is None and need > values[j] * (1 + VALUE_TOL):
        why = f"they need {need:.8g} > rho_per_vertex[{j}] {values[j]:.8g}"
    return rep.fail(f"result.json: worst_forces: at worst_vertex {j}: {why}") if why else rep


def _resolve_claimed(rep, ranked, incumbents, P, Nrm, mu, O, V, model, F) -> None:
    """Each claimed combination's value at every vertex by the verifier's own SOCP."""
    for rho, combo in ranked:
        idx = np.array(combo)
        vals = []
        for j, (f, _, _) in enumerate(incumbents[combo]):
            fmax = float(np.linalg.norm(f, axis=1).max())
            st, val = _socp_value(P[idx], Nrm[idx], mu[idx], O, V[j], model)
            # reduced accuracy is a cross-check, not a proof: it will do beside the exact support
            # bounds proved above, never as the only lower bound (an inexact support: the soft finger's)
            usable = st == OPTIMAL or (st == INEXACT and model.exact_support)
            if not usable or abs(val - fmax) > VALUE_TOL * max(fmax, F * 1e-12):
                rep.fail(f"{list(combo)} vertex {j}: the verifier's SOCP gives {val:.8g} ({st}), "
                         f"the certificate's forces {fmax:.8g}")
            vals.append(val)
        if rep.ok and abs(max(vals) - rho) > VALUE_TOL * rho:
            rep.fail(f"{list(combo)}: the verifier's SOCPs give rho {max(vals):.8g}, claimed {rho:.8g}")


def _within_force_bound(rep: Report, result: dict, margins) -> Report:
    """A position tolerance holds only for ``rho (1 + BOUND_TOL) <= R``, the force bound its moment box
    was built with (:mod:`rexfs.problem.margins`), for the claim and every ranked combination."""
    from ..problem.margins import BOUND_TOL

    if margins.position_tolerance == 0 or result.get("status") != "optimal":
        return rep
    R = margins.force_bound
    rep.checked["position_force_bound"] = R
    claims = [("rho", result.get("rho"))] + [(f"top[{k}].rho", _table(e, f"result.json: top[{k}]").get("rho"))
                                            for k, e in enumerate(result.get("top") or [])]
    for where, value in claims:
        rho = _number(value, f"result.json: {where}")
        if not rho * (1 + BOUND_TOL) <= R:
            rep.fail(f"result.json: {where} {rho!r} exceeds the force bound {R!r} of the position tolerance: its "
                     "moment box does not cover the landing error")
    return rep


# ---- what result.json states about the problem ---------------------------------------------------


STATED_MATCH = 1e-12  # relative agreement of a stated number with the rebuilt one (CSV normals are re-normalized)


class _Marker:
    """An expected value that is a kind of value, not one: :data:`TEXT`, :data:`DIGEST` or :data:`ABSENT`
    (the rebuilt problem has no such entry)."""

    def __init__(self, name: str, accepts=lambda value: False):
        self.name, self.accepts = name, accepts

    def __repr__(self) -> str:
        return self.name


HEX = set("0123456789abcdef")
TEXT = _Marker("text", lambda v: isinstance(v, str))  # provenance the folder keeps no record of
# the candidates' digest as the run held them: their normals are re-normalized when candidates.csv is read
# back, which may change a last bit (problem.digest is of the problem as read back, and names it)
DIGEST = _Marker("a SHA-256 digest", lambda v: isinstance(v, str) and len(v) == 64 and set(v) <= HEX)
ABSENT = _Marker("no entry")


def _short(value) -> str:
    text = json.dumps(value) if isinstance(value, (dict, list)) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _first_difference(stated, expected, where: str, *, more_keys: bool = False) -> str | None:
    """Where (``a.b[2]``) and how ``stated`` first differs from ``expected``, None if nowhere: tables key by
    key (a key missing, or one more unless ``more_keys``, is a difference), lists entry by entry, numbers
    to :data:`STATED_MATCH` (relative, at least 1; counts exactly), text and booleans exactly."""
    if isinstance(expected, _Marker):
        return None if expected.accepts(stated) else f"{where}: must be {expected!r}, got {_short(stated)}"
    if isinstance(expected, dict):
        if not isinstance(stated, dict):
            return f"{where}: must be a table, got {_short(stated)}"
        dot = f"{where}." if where else ""
        for key, value in expected.items():
            if value is ABSENT:
                if key in stated:
                    return f"{dot}{key}: stated, but the problem verified has no such entry"
            elif key not in stated:
                return f"{dot}{key}: missing"
            elif (found := _first_difference(stated[key], value, f"{dot}{key}")) is not None:
                return found
        extra = [k for k in stated if k not in expected]
        return f"{dot}{extra[0]}: not an entry the problem verified has" if extra and not more_keys else None
    if isinstance(expected, list):
        if not isinstance(stated, list) or len(stated) != len(expected):
            return f"{where}: states {_short(stated)}, the problem verified has {_short(expected)}"
        for k, (a, b) in enumerate(zip(stated, expected)):
            if (found := _first_difference(a, b, f"{where}[{k}]")) is not None:
                return found
        return None
    if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (stated, expected)):
        slack = 0 if isinstance(expected, int) else STATED_MATCH * max(1.0, abs(expected))  # counts exactly
        if abs(stated - expected) <= slack:
            return None
    elif type(stated) is type(expected) and stated == expected:
        return None
    return f"{where}: states {_short(stated)}, the problem verified has {_short(expected)}"


def _stated_problem(result: dict, cfg, own_config: bool) -> dict:
    """What ``result.json`` must state about the problem of ``cfg`` (the RunConfig rebuilt from the folder)
    and the claimed contacts, by its keys: the ``problem`` block (sizes, digests, W_R searched), the
    margins, the units, the contacts' points, normals and mu -- all recomputed here.
    The W_R description and the candidates' source are provenance the folder keeps no record of:
    text (the description is compared in :func:`_stated_echo` where the echo determines it); the
    candidates' digest: :data:`DIGEST`."""
    from ..result import UNITS

    p, c, W = cfg.problem, cfg.problem.candidates, cfg.problem.wrench_set
    contacts = list(result["contacts"]) if result.get("status") == "optimal" else []
    expected = {
        "problem": {"digest": problem_digest(p), "dim": p.dim, "candidates": c.n, "candidates_source": TEXT,
                    "fingers": p.fingers, "contact_model": p.contact.kind, "combinations": p.combinations,
                    "wrench_set": {"description": TEXT, "origin": W.origin.tolist(), "vertices": W.vertices.tolist()},
                    "candidates_digest": DIGEST},
        "margins": ABSENT if cfg.margins.zero else cfg.margins.to_dict(p),
        "units": UNITS,
        "contact_points": c.points[contacts].tolist(),
        "contact_normals": c.normals[contacts].tolist(),
        "contact_mu": c.mu[contacts].tolist() if contacts else ABSENT,
    }
    if not own_config:  # the folder's config.toml records the run's name; a user's own config may differ
        expected["name"] = cfg.name
    return expected


def _stated_echo(echo, cfg) -> tuple[dict, dict, str | None]:
    """(stated, expected, the W_R description) of the config echo, ``result.json``'s ``config``: the
    config as the user wrote it, ``{path, document}``. Stated: its document read by the search config's
    schema (defaults filled in); expected: what the rebuilt ``cfg`` requires of it -- the fingers, the
    contact model, the margins (the derived position spreads and force bound where the echo records
    them), the tolerance and criterion of the claim, the mu every sampled candidate carries (a
    candidate file may carry its own), and the W_R its ``[task]`` builds, whose robust description
    is returned (None when the task needs the size of an object read from a file, which is not read
    here: then only the folder's W_R counts). How the candidates were made (``[object]``,
    ``[sampling]``, ``[candidates]``) is not re-derived: the folder holds them."""
    from ..config.common import Problems, validate
    from ..config.search import SearchConfig, _wrench_set
    from ..problem.contacts import ContactModel
    from ..problem.margins import robust

    where = "result.json: config.document"
    echo = _table(echo, "result.json: config")
    doc = _table(echo.get("document"), where)
    if echo.get("path") is not None and not isinstance(echo.get("path"), str):
        raise Rejected(f"result.json: config.path: must be text, got {_short(echo.get('path'))}")
    try:
        m = validate(SearchConfig, doc, where)
        g = m.grasp
        contact = ContactModel(g.contact, g.torsional_mu, g.cone_edges).to_config()
    except InputError as e:
        raise _echo_rejected(e) from None
    nominal, mg = cfg.nominal, cfg.margins
    stated = {"grasp": {"fingers": g.fingers, **contact, "friction_margin": g.friction_margin,
                        "normal_tolerance_deg": g.normal_tolerance_deg, "position_tolerance": g.position_tolerance},
              "task": {"load_margin": m.task.load_margin},
              "search": {"tol": m.search.tol, "criterion": m.search.criterion}}
    expected = {"grasp": {"fingers": nominal.fingers, **nominal.contact.to_config(), "friction_margin": mg.friction,
                          "normal_tolerance_deg": mg.normal_tolerance_deg, "position_tolerance": mg.position_tolerance},
                "task": {"load_margin": mg.load},
                "search": {"tol": cfg.tol, "criterion": cfg.criterion}}
    if g.position_normal_spread_deg is not None:
        stated["grasp"]["position_normal_spread_deg"] = g.position_normal_spread_deg
        expected["grasp"]["position_normal_spread_deg"] = list(mg.normal_spread_deg)
    if g.position_force_bound is not None:
        stated["grasp"]["position_force_bound"] = g.position_force_bound
        expected["grasp"]["position_force_bound"] = mg.force_bound
    mu = nominal.candidates.mu
    if m.candidates.file is None:  # sampled on the object: every candidate carries grasp.mu
        stated["grasp"]["mu"] = g.mu
        expected["grasp"]["mu"] = float(mu[0]) if (mu == mu[0]).all() else f"mu from {mu.min():g} to {mu.max():g}"
    # W_R as the echo's [task] builds it
    task, geometry, obj = m.task, None, doc.get("object")
    needs_object = task.kind(nominal.dim) in ("paper_planar", "paper_box") and (task.s is None or task.gamma is None)
    if needs_object and isinstance(obj, dict) and "file" in obj:
        return stated, expected, None  # its size is the mesh's: the folder's W_R alone counts
    problems = Problems(where)
    if needs_object and isinstance(obj, dict):
        from ..geometry import build_object

        geometry = problems.attempt(build_object, obj, base_dir=Path("."), source=where,
                                    normals=m.candidates.normals)
    W = None if problems.found else _wrench_set(task, nominal.dim, geometry, problems)
    if W is None:
        raise _echo_rejected(problems.found[0] if problems.found else InputError("builds no W_R", field="task"))
    stated["task's W_R"] = {"origin": W.origin.tolist(), "vertices": W.vertices.tolist()}
    expected["task's W_R"] = {"origin": nominal.wrench_set.origin.tolist(),
                              "vertices": nominal.wrench_set.vertices.tolist()}
    return stated, expected, robust(replace(nominal, wrench_set=W), mg).wrench_set.description


def _echo_rejected(e: InputError) -> Rejected:
    """The first problem of the config echo's document, named by its path in result.json."""
    first = e.problems[0]
    return Rejected(f"result.json: config.document{'.' + first.field if first.field else ''}: {first.detail}")


def _check_statements(rep: Report, result: dict, cfg, *, own_config: bool) -> Report:
    """Everything ``result.json`` states about the problem (:func:`_stated_problem`, :func:`_stated_echo`)
    must be what the rebuilt ``cfg`` gives: the first difference fails, naming its path. (The claim
    itself -- status, rho, contacts, top, the per-vertex values -- is :func:`verify`'s.)"""
    stated_echo, expected_echo, description = _stated_echo(result.get("config"), cfg)
    found = _first_difference(stated_echo, expected_echo, "config.document")
    if found is not None:
        return rep.fail(f"result.json: {found} (the config echo must describe the problem verified)")
    expected = _stated_problem(result, cfg, own_config)
    if description is not None:
        expected["problem"]["wrench_set"]["description"] = description
    found = _first_difference(result, expected, "", more_keys=True)  # result.json holds the claim too
    if found is not None:
        return rep.fail(f"result.json: {found}")
    return rep


def check_tol(tol, field: str = "tol") -> float | None:
    """``tol`` of :func:`verify_dir`: None (the config's ``search.tol``) or a relative tolerance in
    [TOL_MIN, TOL_MAX] of :mod:`rexfs.search.arguments` (below, the solvers cannot certify it; above,
    "optimal" stops meaning the optimum); an InputError naming ``field`` otherwise."""
    from .arguments import TOL_MAX, TOL_MIN

    if tol is None:
        return None
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not TOL_MIN <= tol <= TOL_MAX:
        raise InputError(f"must be a number in [{TOL_MIN:g}, {TOL_MAX:g}] (relative), got {tol!r}", field=field)
    return float(tol)


def verify_dir(path, *, tol: float | None = None, config=None) -> Report:
    """Verify a result folder (see the module docstring); ``config`` rebuilds the problem from the
    user's own config instead of the folder's ``config.toml``; ``tol``: :func:`check_tol`."""
    tol = check_tol(tol)
    path = Path(path)
    folder = RunFolder(path)
    rep = Report()
    if not path.is_dir():
        return rep.fail(f"{path}: not a result folder")
    try:
        result = _table(_read(folder, RESULT), RESULT)
        job = result.get("job", "search")
        if job != "search":
            rep.not_applicable = (f"result.json: job: a {job} result (status {result.get('status')!r}): rexfs verify checks the "
                                  "certificates of search results; a closure or reach answer is re-checked "
                                  "when it is made (see its result.json)")
            return rep.fail(rep.not_applicable)
        if result.get("status") not in ("optimal", "infeasible"):
            rep.not_applicable = (f"result.json: status: a search that ended {result.get('status')!r}: only finished searches "
                                  "(optimal, infeasible) carry a certificate")
            return rep.fail(rep.not_applicable)
        from .methods import METHODS

        method = result.get("method")
        if not getattr(METHODS.get(method) if isinstance(method, str) else None, "certificates", False):
            rep.not_applicable = (f"result.json: method: {result.get('method')!r} writes no certificate: rerun with "
                                  f"one that does ({', '.join(k for k, m in METHODS.items() if m.certificates)})")
            return rep.fail(rep.not_applicable)
        cert = _read(folder, "certificate.json")
    except InputError as e:  # a file no reader may trust: bad input, not a violation
        rep.bad_input = str(e)
        return rep.fail(rep.bad_input)
    except Rejected as e:
        return rep.fail(str(e))
    try:
        cfg = folder.config(config)
        rep = verify(result, cert, cfg.problem, tol=cfg.tol if tol is None else tol, top=cfg.top)
        rep = _within_force_bound(rep, result, cfg.margins)
        return _check_statements(rep, result, cfg, own_config=config is not None) if rep.ok else rep
    except InputError as e:
        return rep.fail(f"cannot rebuild the problem: {e}")
    except Rejected as e:
        return rep.fail(str(e))
