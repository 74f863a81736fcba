"""``rexfs verify DIR``: re-check a fast search's certificate with independent code.

Nothing here imports the search, the support-value code or the Subproblem 2 builder; it re-derives
from the certificate's raw data (candidates, W_R, duals, forces):

1. the claim: ``result.json``'s status, rho and contacts equal the certificate's claim, and the
   candidates' SHA-256 and W_R equal those ``result.json`` names;
2. every claimed combination (the optimum, or each of the top K): at every vertex of W_R the stored
   forces balance the vertex inside the friction cones (so rho is an *upper* bound), the stored dual
   gives the matching *lower* bound through its own support values, and a fresh clarabel SOCP
   written here in object coordinates gives the same value;
3. every other combination: an enumeration over its own cluster tree, bounding tuples of clusters
   with its own support values of the certificate's duals, proves ``rho_N >= rho_K (1 - tol)`` (or,
   for an infeasible claim, ``rho_N > rho_cap max|w|``); a combination left unproved passes only if
   the certificate lists it as decided by the solver at some vertex and the SOCP here agrees.

Any violation is reported; the command exits 1 when there is one.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import clarabel
import numpy as np
import scipy.sparse as sp

VALUE_TOL = 1e-5  # relative agreement of values
FEAS_TOL = 1e-6  # relative residual of balance and cones


@dataclass
class Report:
    ok: bool = True
    problems: list = field(default_factory=list)
    checked: dict = field(default_factory=dict)

    def fail(self, msg: str) -> None:
        self.ok = False
        self.problems.append(msg)


# ---- independent physics --------------------------------------------------------------------------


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


def _sigma(points, normals, mu, origin, Y, kind, torsional_mu):
    """sigma_i(y) = max (G_i^T y).f over the cone and the unit ball, from the angle to the axis."""
    r = points - origin
    d = points.shape[1]
    out = np.empty((len(points), len(Y)))
    for i in range(len(points)):
        if d == 2:
            g = np.column_stack([Y[:, 0] - r[i, 1] * Y[:, 2], Y[:, 1] + r[i, 0] * Y[:, 2]])
        else:
            g = Y[:, :3] + np.cross(Y[:, 3:], r[i])
        axis = -normals[i]
        gl = np.linalg.norm(g, axis=1)
        cosang = np.clip((g @ axis) / np.where(gl > 0, gl, 1.0), -1.0, 1.0)
        if kind == "frictionless":
            out[i] = np.maximum(g @ axis, 0.0)
            continue
        excess = np.arccos(cosang) - np.arctan(mu[i])
        out[i] = gl * np.maximum(np.cos(np.maximum(excess, 0.0)), 0.0)
        if kind == "soft":
            out[i] += np.abs(Y[:, 3:] @ axis) * torsional_mu
    return out


def _socp_value(points, normals, mu, origin, w, kind, torsional_mu):
    """Subproblem 2 written afresh: variables (phi, f_1..f_m [, tau_1..tau_m]) in object coordinates."""
    m, d = points.shape
    D = 3 if d == 2 else 6
    soft = kind == "soft"
    nv = 1 + m * d + (m if soft else 0)
    rows, b, cones = [], [], []
    A = np.zeros((D, nv))
    for i in range(m):
        Gi = np.zeros((D, d))
        Gi[:d, :d] = np.eye(d)
        ri = points[i] - origin
        if d == 2:
            Gi[2] = [-ri[1], ri[0]]
        else:
            Gi[3:] = np.array([[0, -ri[2], ri[1]], [ri[2], 0, -ri[0]], [-ri[1], ri[0], 0]])
        A[:, 1 + i * d: 1 + (i + 1) * d] = Gi
        if soft:
            A[3:, 1 + m * d + i] = -normals[i]
    rows.append(A)
    b.append(-w)
    cones.append(clarabel.ZeroConeT(D))
    for i in range(m):
        fcols = slice(1 + i * d, 1 + (i + 1) * d)
        n_in = -normals[i]
        P = np.eye(d) - np.outer(n_in, n_in)
        R = np.zeros((1 + d, nv))  # ||f|| <= phi
        R[0, 0] = -1
        R[1:, fcols] = -np.eye(d)
        rows.append(R)
        b.append(np.zeros(1 + d))
        cones.append(clarabel.SecondOrderConeT(1 + d))
        if kind == "frictionless":
            Z = np.zeros((d, nv))
            Z[:, fcols] = P  # tangential part zero
            rows.append(Z)
            b.append(np.zeros(d))
            cones.append(clarabel.ZeroConeT(d))
            N = np.zeros((1, nv))
            N[0, fcols] = -n_in
            rows.append(N)
            b.append(np.zeros(1))
            cones.append(clarabel.NonnegativeConeT(1))
        else:  # ||(P f [, mu/mu_t tau])|| <= mu n_in.f
            k = 1 + d + (1 if soft else 0)
            C = np.zeros((k, nv))
            C[0, fcols] = -mu[i] * n_in
            C[1:1 + d, fcols] = -P
            if soft:
                C[1 + d, 1 + m * d + i] = -mu[i] / torsional_mu
            rows.append(C)
            b.append(np.zeros(k))
            cones.append(clarabel.SecondOrderConeT(k))
    q = np.zeros(nv)
    q[0] = 1
    st = clarabel.DefaultSettings()
    st.verbose = False
    scale = float(np.abs(w).max()) or 1.0  # the value is linear in w; unit scale for the tolerances
    rhs = np.concatenate(b) / scale
    sol = clarabel.DefaultSolver(sp.csc_matrix((nv, nv)), q, sp.csc_matrix(np.vstack(rows)), rhs, cones, st).solve()
    return str(sol.status), float(sol.obj_val) * scale


# ---- independent enumeration ----------------------------------------------------------------------


class _Tree:
    """k-d tree by recursive median split of (positions, normals); nodes are index arrays."""

    def __init__(self, points, normals):
        scale = max(np.ptp(points, axis=0).max(), 1e-12)
        X = np.hstack([points / scale, normals])
        self.members, self.children = [], []
        todo = [(np.arange(len(points)), -1, 0)]
        parent_of = []
        while todo:
            idx, parent, side = todo.pop(0)
            v = len(self.members)
            self.members.append(idx)
            self.children.append(None)
            parent_of.append(parent)
            if parent >= 0:
                ch = self.children[parent] or [None, None]
                ch[side] = v
                self.children[parent] = ch
            if len(idx) > 1:
                axis = int(np.argmax(np.ptp(X[idx], axis=0)))
                idx = idx[np.argsort(X[idx, axis], kind="mergesort")]
                half = len(idx) // 2
                todo += [(idx[:half], v, 0), (idx[half:], v, 1)]
        self.size = np.array([len(x) for x in self.members])
        self.first = np.array([x.min() for x in self.members])  # a canonical order key
        self.leaf_candidate = np.array([x[0] if len(x) == 1 else -1 for x in self.members])


def _enumerate_and_bound(tree, sig, h, m, threshold, claimed):
    """Yields nothing; returns (unproved combos, tuples visited). A tuple of clusters is proved when
    some dual gives sum_f max_{a in A_f} sigma_a(y) < h(y) / threshold."""
    nodemax = np.array([sig[idx].max(axis=0) for idx in tree.members])  # (N, K)
    t = h / threshold
    unproved, visited = [], 0
    stack = [tuple([0] * m)]
    while stack:
        batch = [stack.pop() for _ in range(min(len(stack), 4096))]
        T = np.array(batch)
        visited += len(T)
        S = nodemax[T].sum(axis=1)
        open_ = ~(S < t).any(axis=1)
        for tup in T[open_]:
            tup = tuple(int(x) for x in tup)
            if all(tree.size[v] == 1 for v in tup):
                combo = tuple(sorted(int(tree.leaf_candidate[v]) for v in tup))
                if len(set(combo)) == m and combo not in claimed:
                    unproved.append(combo)
                continue
            # split the largest cluster; its q copies go a to the first child and q - a to the second
            v = max(tup, key=lambda x: (tree.size[x], -x))
            q = tup.count(v)
            rest = [x for x in tup if x != v]
            c0, c1 = tree.children[v]
            for a in range(q + 1):
                if a <= tree.size[c0] and q - a <= tree.size[c1]:
                    stack.append(tuple(sorted(rest + [c0] * a + [c1] * (q - a), key=lambda x: tree.first[x])))
    return unproved, visited


# ---- the check --------------------------------------------------------------------------------


def verify(result: dict, cert: dict, *, solve_socp: bool = True) -> Report:
    rep = Report()
    if cert.get("format") != "rexfs-certificate/1":
        rep.fail(f"unknown certificate format {cert.get('format')!r}")
        return rep
    claim, prob = cert["claim"], cert["problem"]
    # 1. the claim
    if result.get("status") != claim["status"]:
        rep.fail(f"result status {result.get('status')!r} differs from the certificate's {claim['status']!r}")
    if list(result.get("contacts", [])) != list(claim["contacts"]):
        rep.fail(f"result contacts {result.get('contacts')} differ from the certificate's {claim['contacts']}")
    rr, cr = result.get("rho"), claim["rho"]
    if (rr is None) != (cr is None) or (rr is not None and abs(rr - cr) > 1e-9 * max(abs(cr), 1e-300)):
        rep.fail(f"result rho {rr} differs from the certificate's {cr}")
    P = np.array(prob["points"], float)
    Nrm = np.array(prob["normals"], float)
    mu = np.array(prob["mu"], float)
    h_ = hashlib.sha256()
    for a in (P, Nrm, mu):
        h_.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    digest = h_.hexdigest()
    if digest != prob["candidates_digest"]:
        rep.fail("candidates in the certificate do not match their SHA-256")
    rp = result.get("problem", {})
    if rp.get("candidates_digest") not in (None, digest):
        rep.fail("result.json names other candidates (SHA-256 mismatch)")
    V = np.array(prob["wrench_vertices"], float)
    O = np.array(prob["origin"], float)
    ws = rp.get("wrench_set")
    if ws is not None and (np.shape(ws["vertices"]) != V.shape or not np.allclose(ws["vertices"], V, rtol=0, atol=0)):
        rep.fail("result.json's W_R differs from the certificate's")
    m, kind, tmu = int(prob["fingers"]), prob["contact_model"], float(prob.get("torsional_mu", 0.0))
    tol = max(float(claim.get("tolerance", 1e-6)), VALUE_TOL)
    scale = float(np.abs(V).max()) or 1.0
    Y = np.array(cert["duals"], float).reshape(-1, V.shape[1])
    H = -Y @ V.T
    h = H.max(axis=1) if len(Y) else np.zeros(0)
    sig = _sigma(P, Nrm, mu, O, Y, kind, tmu) if len(Y) else np.zeros((len(P), 0))
    # 2. the claimed combinations
    inc = {tuple(b["contacts"]): b for b in cert.get("incumbents", [])}
    top = claim.get("top", [])
    if claim["status"] == "optimal" and not top:
        rep.fail("an optimal claim without its combination")
    for entry in top:
        combo = tuple(entry["contacts"])
        b = inc.get(combo)
        if b is None:
            rep.fail(f"no primal/dual data for claimed combination {list(combo)}")
            continue
        idx = np.array(combo)
        uppers, lowers = [], []
        for j, pv in enumerate(b["per_vertex"]):
            f = np.array(pv["forces"], float)
            tau = np.array(pv["torsions"], float) if "torsions" in pv else None
            res = _grasp_wrench(P[idx], O, f, Nrm[idx], tau) + V[j]
            fscale = max(scale, np.abs(f).max())
            if np.abs(res).max() > FEAS_TOL * fscale * 10:
                rep.fail(f"{list(combo)} vertex {j}: forces do not balance the wrench (residual {np.abs(res).max():.3g})")
            n_in = -Nrm[idx]
            fn = (f * n_in).sum(1)
            ft = np.linalg.norm(f - fn[:, None] * n_in, axis=1)
            if kind == "frictionless":
                cone_violation = max(ft.max(), -fn.min())
            elif kind == "soft":
                cone_violation = (np.sqrt(ft ** 2 + (mu[idx] / tmu * tau) ** 2) - mu[idx] * fn).max()
            else:
                cone_violation = (ft - mu[idx] * fn).max()
            if cone_violation > FEAS_TOL * fscale * 10:
                rep.fail(f"{list(combo)} vertex {j}: a force leaves its friction cone by {cone_violation:.3g}")
            uppers.append(np.linalg.norm(f, axis=1).max())
            y = np.array(pv["dual"], float)
            s = _sigma(P[idx], Nrm[idx], mu[idx], O, y[None, :], kind, tmu)[:, 0].sum()
            if kind == "soft":  # the soft finger's support is an upper bound: the SOCP decides
                lowers.append(pv["rho"])
            else:
                lowers.append((-V[j] @ y) / s if s > 0 else (np.inf if -V[j] @ y > 0 else 0.0))
            if solve_socp:
                status, val = _socp_value(P[idx], Nrm[idx], mu[idx], O, V[j], kind, tmu)
                if status != "Solved" or abs(val - pv["rho"]) > tol * max(abs(val), 1e-300):
                    rep.fail(f"{list(combo)} vertex {j}: independent SOCP gives {val:.8g} ({status}), "
                             f"certificate {pv['rho']:.8g}")
        up, lo = max(uppers), max(lowers)
        if up > entry["rho"] * (1 + tol):
            rep.fail(f"{list(combo)}: its forces need {up:.8g} > claimed rho {entry['rho']:.8g}")
        if lo < entry["rho"] * (1 - tol):
            rep.fail(f"{list(combo)}: its duals prove only {lo:.8g} < claimed rho {entry['rho']:.8g}")
    rep.checked["claimed"] = len(top)
    # 3. every other combination
    if claim["status"] == "optimal":
        threshold = max(e["rho"] for e in top) * (1 - tol)
    elif claim["status"] == "infeasible":
        threshold = float(cert["rho_cap"]) * float(np.linalg.norm(V, axis=1).max())
    else:
        rep.fail(f"status {claim['status']!r} carries no certificate")
        return rep
    tree = _Tree(P, Nrm)
    unproved, visited = _enumerate_and_bound(tree, sig, h, m, threshold, {tuple(e["contacts"]) for e in top})
    rep.checked.update({"tuples": visited, "duals": len(Y)})
    # combinations ruled out by a solver verdict rather than the bound: re-solve them here
    by_solver = {tuple(e["contacts"]): int(e["vertex"]) for e in cert.get("solver_decided", [])}
    rechecked = 0
    left = []
    for combo in unproved:
        j = by_solver.get(combo)
        if j is not None:
            idx = np.array(combo)
            status, val = _socp_value(P[idx], Nrm[idx], mu[idx], O, V[j], kind, tmu)
            rechecked += 1
            if status == "PrimalInfeasible" or (status == "Solved" and val >= threshold):
                continue
        left.append(combo)
    rep.checked["solver_rechecked"] = rechecked
    if left:
        rep.fail(f"{len(left)} combination(s) not proved worse than the claim, e.g. {list(left[0])}")
    return rep


def verify_dir(path) -> Report:
    path = Path(path)
    rep = Report()
    try:
        result = json.loads((path / "result.json").read_text())
        cert = json.loads((path / "certificate.json").read_text())
    except (OSError, json.JSONDecodeError) as e:
        rep.fail(f"cannot read result.json / certificate.json in {path}: {e}")
        return rep
    try:
        return verify(result, cert)
    except (KeyError, TypeError, ValueError, IndexError) as e:
        rep.fail(f"malformed certificate: {type(e).__name__}: {e}")
        return rep
