"""Direct solves of a track's dynamic stiffness Z cut into identical bays (substructuring).

A track of identical sleeper bays, its dofs numbered along the track, is cut at planes
between the bays (``system.info["bay_cuts"]`` [m], e.g. mid-gap): the dofs on a cut form
an interface, the others the interiors of the bays.  Each distinct bay is factorised
once (sparse LU of its interior dofs) and condensed onto its two faces (dense Schur
complement); identical bays share these; the interface system, block tridiagonal, is
solved by block LU.  Exact up to round-off: the same linear system as one sparse LU of Z,
solved in a different order.  Method, sizes and timings: ``docs/results_model5.md``.

    structure = bay_structure(system)            # None: not periodic (use sparse_lu)
    solve = structure.factorize(z)               # z: the full n x n matrix
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..linalg import sparse_lu
from ..parameters import NumericalError
from ..system import SecondOrderSystem

__all__ = ["BayStructure", "bay_structure", "BACKWARD_ERROR_LIMIT", "MIN_SHARED_FRACTION"]

#: A factorisation is checked by one solve; its normwise backward error
#: |Z x - b| / (|Z| |x| + |b|) (max norms) must be below this, else NumericalError.
BACKWARD_ERROR_LIMIT = 1e-10
#: The bays are called periodic when the most common kind covers at least this fraction
#: of them (free ends: all but the two end bays; absorbing zones: fewer).
MIN_SHARED_FRACTION = 0.5
#: Entries of two bays' matrices are equal when they differ by at most this fraction of
#: the largest entry of that matrix (assembly round-off; a physical difference is larger).
_EQUAL_RTOL = 1e-13


@dataclass(frozen=True)
class BayStructure:
    """A banded system's dofs cut into bays: interface c is dofs ``iface[c, 0] ..
    iface[c, 1] - 1`` (between bay c and bay c + 1), bay b's interior is ``inner[b, 0]
    .. inner[b, 1] - 1``; ``kind[b]``: index of the bay whose matrices bay b shares
    (equal entries of every operator); n: dofs."""

    n: int
    inner: np.ndarray
    iface: np.ndarray
    kind: np.ndarray

    @property
    def n_bays(self) -> int:
        return self.inner.shape[0]

    @property
    def n_kinds(self) -> int:
        return np.unique(self.kind).size

    def span(self, b) -> tuple[int, int]:
        """First and one-past-last dof of bay b with its faces."""
        lo = self.iface[b - 1, 0] if b > 0 else self.inner[b, 0]
        hi = self.iface[b, 1] if b < self.n_bays - 1 else self.inner[b, 1]
        return int(lo), int(hi)

    def factorize(self, matrix) -> "BaySolver":
        """Factorise the n x n (complex) ``matrix`` (the dynamic stiffness, whose bays
        of one kind are equal); returns ``solve(rhs)`` for (n,) or (n, k) right-hand
        sides.  NumericalError when the check solve's backward error exceeds
        :data:`BACKWARD_ERROR_LIMIT`."""
        return BaySolver(self, matrix)


def _same(a: sp.csr_matrix, b: sp.csr_matrix) -> bool:
    if a.shape != b.shape:
        return False
    if a.nnz == b.nnz and np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices):
        scale = max(np.abs(a.data).max(initial=0.0), np.abs(b.data).max(initial=0.0))
        return bool(np.all(np.abs(a.data - b.data) <= _EQUAL_RTOL * scale))
    scale = max(abs(a).max(), abs(b).max())
    return bool(abs(a - b).max() <= _EQUAL_RTOL * scale)


def bay_structure(system: SecondOrderSystem, operators=None) -> BayStructure | None:
    """The bays of a banded ``system`` whose ``info`` gives ``bay_cuts`` [m] and
    ``dof_x`` [m]: a :class:`BayStructure`, or None when the cuts do not separate the
    bays (a coupling across a cut, an empty bay or interface) or the bays are not
    periodic (the most common kind covers less than :data:`MIN_SHARED_FRACTION`)."""
    info = system.info
    cuts, x = info.get("bay_cuts"), info.get("dof_x")
    if not system.banded or cuts is None or x is None or len(cuts) < 2:
        return None
    x = np.asarray(x, dtype=float)
    cuts = np.asarray(cuts, dtype=float)
    n = system.n_dofs
    if x.shape != (n,) or np.any(np.diff(x) < -1e-9) or np.any(np.diff(cuts) <= 0):
        return None
    tol = 1e-7 * max(1.0, float(np.abs(x).max()))
    lo = np.searchsorted(x, cuts - tol, side="left")
    hi = np.searchsorted(x, cuts + tol, side="right")
    inner_lo = np.concatenate([[0], hi])
    inner_hi = np.concatenate([lo, [n]])
    if np.any(hi <= lo) or np.any(inner_hi <= inner_lo):
        return None
    ops = operators if operators is not None else [system.stiffness, system.mass, system.damping] + (
        [system.hysteretic_stiffness] if system.hysteretic_stiffness is not None else [])
    ops = [sp.csr_matrix(a) for a in ops]
    # segment of each dof: 2 b inside bay b, 2 c + 1 on interface c
    seg = np.zeros(n, dtype=np.int64)
    for c in range(cuts.size):
        seg[lo[c]:hi[c]] = 2 * c + 1
        seg[hi[c]:(lo[c + 1] if c + 1 < cuts.size else n)] = 2 * c + 2
    for a in ops:
        a.sort_indices()
        nz = np.diff(a.indptr) > 0
        rows = np.flatnonzero(nz)
        first, last = seg[a.indices[a.indptr[:-1][nz]]], seg[a.indices[a.indptr[1:][nz] - 1]]
        own = seg[rows]
        reach = np.where(own % 2 == 1, 2, 1)            # an interface row reaches the next interface
        if np.any(first < own - reach) or np.any(last > own + reach):
            return None                                  # a coupling across a cut
    n_bays = cuts.size + 1
    structure = BayStructure(n=n, inner=np.stack([inner_lo, inner_hi], axis=1),
                             iface=np.stack([lo, hi], axis=1), kind=np.zeros(n_bays, dtype=np.int64))
    kind = np.arange(n_bays)
    reps: dict[int, list] = {}                           # representative bay -> its blocks (only those kept)
    for b in range(n_bays):
        s, e = structure.span(b)
        i0, i1 = structure.inner[b]
        blocks = [a[i0:i1, s:e] for a in ops] + [(i0 - s, e - i1)]
        for r, rb in reps.items():
            if rb[-1] == blocks[-1] and all(_same(p, q) for p, q in zip(rb[:-1], blocks[:-1])):
                kind[b] = r
                break
        else:
            reps[b] = blocks
    counts = np.bincount(kind, minlength=n_bays)
    if counts.max() < MIN_SHARED_FRACTION * n_bays:
        return None
    return BayStructure(n=n, inner=structure.inner, iface=structure.iface, kind=kind)


class BaySolver:
    """Substructured factorisation of one matrix (see the module docstring); call it
    with a right-hand side (n,) or (n, k) to solve."""

    def __init__(self, structure: BayStructure, matrix):
        st = self.st = structure
        z = sp.csc_matrix(matrix)
        if z.shape != (st.n, st.n):
            raise ValueError(f"matrix shape {z.shape} does not match the {st.n}-dof bay structure")
        self.dtype = z.dtype
        nb = st.n_bays
        self.kinds = {}
        for r in np.unique(st.kind):
            s, e = st.span(r)
            i0, i1 = (int(v) for v in st.inner[r])
            cols = z[:, i0:i1]                                   # interior columns
            a = cols[i0:i1]
            face = np.r_[s:i0, i1:e]
            e_rows = cols[face].tocsr()                          # Z[faces, interior]
            touched = np.unique(e_rows.indices)                  # interior dofs next to a face
            e_rows = e_rows[:, touched]
            e_cols = z[:, face][i0:i1].toarray()                 # Z[interior, faces]
            solve = sparse_lu(a)
            w = np.asarray(solve(e_cols))                        # A^-1 Z[interior, faces]
            self.kinds[int(r)] = dict(solve=solve, rows=e_rows, touched=touched, w=w,
                                      schur=np.asarray(e_rows @ w[touched]),
                                      n_left=i0 - s, bays=np.flatnonzero(st.kind == r))
        # interface blocks S_cc, S_c,c+1, S_c+1,c: Z's minus the bays' condensed parts
        nc = nb - 1
        cols = [z[:, g0:g1] for g0, g1 in st.iface]             # Z[:, G_c]
        diag, upper, lower = [], [], []
        for c in range(nc):
            g0, g1 = (int(v) for v in st.iface[c])
            d = cols[c][g0:g1].toarray()
            left, right = self.kinds[int(st.kind[c])], self.kinds[int(st.kind[c + 1])]
            nl = left["n_left"]
            d = d - left["schur"][nl:, nl:] - right["schur"][:g1 - g0, :g1 - g0]
            diag.append(d)
            if c + 1 < nc:
                h0, h1 = (int(v) for v in st.iface[c + 1])
                k = g1 - g0
                upper.append(cols[c + 1][g0:g1].toarray() - right["schur"][:k, k:])
                lower.append(cols[c][h0:h1].toarray() - right["schur"][k:, :k])
        # block LU: P_0 = S_00, P_c = S_cc - S_c,c-1 P_c-1^-1 S_c-1,c; P_c^-1 kept explicitly
        # (LAPACK getrf + getri: one matrix-vector product per interface and solve)
        getrf, getri = sla.get_lapack_funcs(("getrf", "getri"), (diag[0],))
        self.inv, self.y, self.lower = [], [], lower
        p = diag[0]
        for c in range(nc):
            lu, piv, info = getrf(p, overwrite_a=True)
            if info == 0:
                inv, info = getri(lu, piv, overwrite_lu=True)
            if info != 0:
                raise NumericalError(f"substructured factorisation: interface system {c} is singular (LAPACK info {info})")
            self.inv.append(inv)
            if c + 1 < nc:
                y = inv @ upper[c]
                self.y.append(y)
                p = diag[c + 1] - lower[c] @ y
        self._check(z)

    def _check(self, z):
        rng = np.random.default_rng(0)
        b = rng.standard_normal(self.st.n)
        x = self(b)
        r = z @ x - b
        scale = np.abs(z.data).max(initial=0.0) * np.abs(x).max() + np.abs(b).max()
        err = np.abs(r).max() / scale
        if not np.isfinite(err) or err > BACKWARD_ERROR_LIMIT:
            raise NumericalError(f"substructured factorisation: backward error {err:.2g} of the check solve "
                                 f"exceeds {BACKWARD_ERROR_LIMIT:g} (a singular bay or interface system)")
        self.backward_error = float(err)

    def __call__(self, rhs):
        st = self.st
        rhs = np.asarray(rhs)
        one = rhs.ndim == 1
        f = rhs.reshape(st.n, -1)
        k = f.shape[1]
        dtype = np.result_type(self.dtype, f.dtype)
        out = np.empty((st.n, k), dtype=dtype)
        nc = st.n_bays - 1
        g = [f[g0:g1].astype(dtype) for g0, g1 in st.iface]
        ys = {}
        for r, kd in self.kinds.items():
            bays = kd["bays"]
            n_i = int(st.inner[bays[0], 1] - st.inner[bays[0], 0])
            blk = np.empty((n_i, bays.size * k), dtype=dtype, order="F")
            for j, b in enumerate(bays):
                blk[:, j * k:(j + 1) * k] = f[st.inner[b, 0]:st.inner[b, 1]]
            y = np.asarray(kd["solve"](blk)).reshape(blk.shape)
            h = kd["rows"] @ np.ascontiguousarray(y[kd["touched"]])   # Z[faces, interior] y
            nl = kd["n_left"]
            for j, b in enumerate(bays):
                hb = h[:, j * k:(j + 1) * k]
                if b > 0:
                    g[b - 1] = g[b - 1] - hb[:nl]
                if b < nc:
                    g[b] = g[b] - hb[nl:]
            ys[r] = y
        # block tridiagonal interface system: forward, then back substitution
        w = []
        for c in range(nc):
            zc = g[c] if c == 0 else g[c] - self.lower[c - 1] @ w[c - 1]
            w.append(self.inv[c] @ zc)
        u = [None] * nc
        u[-1] = w[-1]
        for c in range(nc - 2, -1, -1):
            u[c] = w[c] - self.y[c] @ u[c + 1]
        for c in range(nc):
            out[st.iface[c, 0]:st.iface[c, 1]] = u[c]
        for r, kd in self.kinds.items():
            bays = kd["bays"]
            ub = np.hstack([np.vstack(([u[b - 1]] if b > 0 else []) + ([u[b]] if b < nc else [])) for b in bays])
            x = ys[r] - kd["w"] @ ub
            for j, b in enumerate(bays):
                out[st.inner[b, 0]:st.inner[b, 1]] = x[:, j * k:(j + 1) * k]
        return out[:, 0] if one else out.reshape(rhs.shape)


class BayOperator:
    """y = A x [units of A times x] for a sparse ``matrix`` on which ``structure`` was
    detected (its bays of one kind have equal rows), by bays: one sparse block per kind
    applied to all its bays' windows of x at once (many vectors per pass over the
    block, instead of one pass over the whole matrix), interface rows as they are.
    With further matrices ``others`` (same structure), y = A x + A_2 x_2 + ... in one
    pass (their blocks side by side), called as ``op(x, x_2, ...)``.  Checked against
    the sparse products once (ValueError if it differs beyond round-off)."""

    def __init__(self, structure: BayStructure, matrix, *others):
        st = self.st = structure
        mats = [sp.csr_matrix(a) for a in (matrix,) + others]
        self.n_terms = len(mats)
        self.kinds = []
        for r in np.unique(st.kind):
            s, e = st.span(r)
            i0, i1 = (int(v) for v in st.inner[r])
            bays = np.flatnonzero(st.kind == r)
            block = sp.hstack([a[i0:i1, s:e] for a in mats], format="csr")
            self.kinds.append((block, bays, np.array([st.span(b)[0] for b in bays]), e - s))
        self.faces = np.concatenate([np.arange(g0, g1) for g0, g1 in st.iface])
        self.face_rows = sp.hstack([a[self.faces] for a in mats], format="csr")
        rng = np.random.default_rng(1)
        xs = [rng.standard_normal(st.n) for _ in mats]
        ref = sum(a @ x for a, x in zip(mats, xs))
        if np.max(np.abs(self(*xs) - ref)) > 1e-12 * max(np.max(np.abs(ref)), 1e-300):
            raise ValueError("the matrix does not have the bay structure's equal bays")

    def __call__(self, x, *others):
        st = self.st
        xs = [np.asarray(v) for v in (x,) + others]
        if len(xs) != self.n_terms:
            raise ValueError(f"{self.n_terms} vectors (or blocks) expected, got {len(xs)}")
        cplx = any(np.iscomplexobj(v) for v in xs)
        shape = xs[0].shape
        parts = []
        for v in xs:
            vr = v.reshape(st.n, -1)
            parts.append(np.hstack([vr.real, vr.imag]) if cplx else vr)
        c = parts[0].shape[1]
        out = np.empty((st.n, c))
        for block, bays, starts, width in self.kinds:
            win = np.empty((self.n_terms * width, bays.size * c))
            for t, xr in enumerate(parts):
                for j, s in enumerate(starts):
                    win[t * width:(t + 1) * width, j * c:(j + 1) * c] = xr[s:s + width]
            y = block @ win
            for j, b in enumerate(bays):
                out[st.inner[b, 0]:st.inner[b, 1]] = y[:, j * c:(j + 1) * c]
        out[self.faces] = self.face_rows @ (np.vstack(parts) if self.n_terms > 1 else parts[0])
        if cplx:
            h = c // 2
            out = out[:, :h] + 1j * out[:, h:]
        return out.reshape(shape)
