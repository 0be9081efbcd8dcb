"""Dense results of sparse products for the energy statics (magbots.statics_contact,
magbots.statics_problem): the Gauss-Newton-like terms rows^T diag(w) rows of constraint
Jacobians whose rows each touch a few coordinates (a lattice's bond, contact or stop row
has the hinges of one or two rings' paths), formed sparse and added into a dense matrix,
and the fixed kinematic matrices (path masks, angle rows, stop tendons) held sparse where
they are large. The same numbers as the dense products to rounding (another summation
order). Small problems (a ring's or a chain's few dozen coordinates) keep the dense
products, which are cheaper there."""

from __future__ import annotations

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

#: columns (coordinates) from which a fixed matrix is held sparse: a lattice (~1000), not a
#: ring (66) or a chain (at most ~130)
SPARSE_MIN_COLUMNS = 300
#: fraction of nonzero entries above which a matrix or row is taken dense
SPARSE_MAX_DENSITY = 0.25


def operator(matrix: np.ndarray):
    """``matrix`` as a CSR matrix where it is wide and sparse (SPARSE_MIN_COLUMNS,
    SPARSE_MAX_DENSITY), else the dense array itself; both multiply with ``@``."""
    matrix = np.asarray(matrix)
    if (matrix.ndim == 2 and matrix.shape[1] >= SPARSE_MIN_COLUMNS
            and np.count_nonzero(matrix) <= SPARSE_MAX_DENSITY * matrix.size):
        return scipy.sparse.csr_matrix(matrix)
    return matrix


class SparseSum:
    """An (n, n) matrix gathered as a sum of sparse parts, where a lattice's Newton matrix
    is formed (statics_contact._sparse_hessian): the problems' Hessian and curvature
    functions add into one given as ``out`` where they would add into a dense array
    (add_gram, add_symmetric_product and add_sparse take either), so no dense (n, n) array
    is formed or scanned. ``csr`` sums the parts once. The hinge trees' Hessians, linear in
    their per-hinge moments (the energy's, the contacts' and the closures' curvature: three
    on a lattice), are summed as moments (``add_moments``) and expanded into their blocks
    once, at ``csr``."""

    def __init__(self, n: int):
        self.shape = (n, n)
        self._rows: list[np.ndarray] = []
        self._cols: list[np.ndarray] = []
        self._data: list[np.ndarray] = []
        #: id(kinematics) -> (kinematics, the summed moments) not yet expanded
        self._moments: dict[int, tuple[object, np.ndarray]] = {}

    def copy(self) -> SparseSum:
        """An independent sum of the same parts (the parts' arrays are shared: they are
        never changed in place, but the pending moments, which are)."""
        out = SparseSum(self.shape[0])
        out._rows, out._cols, out._data = list(self._rows), list(self._cols), list(self._data)
        out._moments = {k: (kin, m.copy()) for k, (kin, m) in self._moments.items()}
        return out

    def add_moments(self, kinematics, moment: np.ndarray) -> SparseSum:
        """self += kinematics' Hessian of per-hinge ``moment`` (statics_problem.
        PlanarKinematics.hessian_of_moments), deferred: moments of one kinematics add."""
        key = id(kinematics)
        if key in self._moments:
            self._moments[key][1][:] += moment
        else:
            self._moments[key] = (kinematics, np.array(moment, dtype=float))
        return self

    def add(self, matrix, scale: float = 1.0) -> SparseSum:
        """self += scale matrix (sparse, or dense: its nonzero entries)."""
        coo = scipy.sparse.coo_matrix(matrix)
        return self.add_entries(coo.row, coo.col, scale * coo.data)

    def add_entries(self, rows: np.ndarray, cols: np.ndarray, values: np.ndarray) -> SparseSum:
        """self[rows, cols] += values (repeated positions add up)."""
        self._rows.append(np.asarray(rows, dtype=np.int64).ravel())
        self._cols.append(np.asarray(cols, dtype=np.int64).ravel())
        self._data.append(np.asarray(values, dtype=float).ravel())
        return self

    def add_diagonal(self, values: np.ndarray, scale: float = 1.0) -> SparseSum:
        index = np.arange(self.shape[0])
        return self.add_entries(index, index, scale * np.asarray(values, dtype=float))

    def csr(self, keep: np.ndarray | None = None) -> scipy.sparse.csr_matrix:
        """The sum as CSR, duplicates summed; ``keep`` (n,) bool: only those rows and
        columns, in their order."""
        n = self.shape[0]
        pending, self._moments = self._moments, {}
        for kinematics, moment in pending.values():
            kinematics.add_hessian_entries(moment, self)
        rows = np.concatenate(self._rows) if self._rows else np.zeros(0, dtype=np.int64)
        cols = np.concatenate(self._cols) if self._cols else np.zeros(0, dtype=np.int64)
        data = np.concatenate(self._data) if self._data else np.zeros(0)
        if keep is not None and not np.all(keep):
            new = np.full(n, -1)
            new[keep] = np.arange(int(np.count_nonzero(keep)))
            rows, cols = new[rows], new[cols]
            inside = (rows >= 0) & (cols >= 0)
            rows, cols, data, n = rows[inside], cols[inside], data[inside], int(np.count_nonzero(keep))
        out = scipy.sparse.csr_matrix((data, (rows, cols)), shape=(n, n))
        out.sum_duplicates()
        return out


def add_gram(out, rows, weights=None, scale: float = 1.0):
    """out += scale rows^T diag(weights) rows (weights None: all ones), in place; returns
    out. ``rows`` (k, n), dense or sparse; out (n, n) dense, or a SparseSum. Dense rows of a
    wide matrix are split by their fill: those with more than SPARSE_MAX_DENSITY of their
    entries nonzero (the rigid-turn hold's mean angle, over every hinge) are taken dense,
    the rest sparse."""
    if rows.shape[0] == 0:
        return out
    w = np.ones(rows.shape[0]) if weights is None else np.asarray(weights, dtype=float)
    if isinstance(out, SparseSum) or scipy.sparse.issparse(rows):
        rows = scipy.sparse.csr_matrix(rows)
        weighted = rows.copy()  # diag(w) rows, without a product with the diagonal matrix
        weighted.data *= np.repeat(w, np.diff(rows.indptr))
        return add_sparse(out, rows.T @ weighted, scale)
    if rows.shape[1] < SPARSE_MIN_COLUMNS:
        out += scale * (rows.T @ (rows * w[:, None]))
        return out
    dense = np.count_nonzero(rows, axis=1) > SPARSE_MAX_DENSITY * rows.shape[1]
    if np.any(dense):
        d = rows[dense]
        out += scale * (d.T @ (d * w[dense, None]))
    if not np.all(dense):
        sp = scipy.sparse.csr_matrix(rows[~dense])
        add_sparse(out, sp.T @ scipy.sparse.diags(w[~dense]) @ sp, scale)
    return out


def add_symmetric_product(out, a, b: np.ndarray):
    """out += a^T b + b^T a for a (k, n) dense or sparse and b (k, n) dense (or sparse, where
    out is a SparseSum), in place (out dense or a SparseSum)."""
    if isinstance(out, SparseSum) or scipy.sparse.issparse(a):
        product = scipy.sparse.csr_matrix(a).T @ scipy.sparse.csr_matrix(b)
        return add_sparse(out, product + product.T)
    product = a.T @ b
    out += product + product.T
    return out


def add_sparse(out, matrix, scale: float = 1.0):
    """out += scale matrix for a sparse (n, n) matrix, in place (out dense or a SparseSum);
    returns out."""
    if isinstance(out, SparseSum):
        return out.add(matrix, scale)
    coo = scipy.sparse.coo_matrix(matrix)
    coo.sum_duplicates()  # unique (row, col): the fancy-indexed += below adds each once
    out[coo.row, coo.col] += scale * coo.data
    return out


def dense_rows(rows: np.ndarray) -> np.ndarray:
    """(k,) bool: the rows of a wide dense matrix with more than SPARSE_MAX_DENSITY of their
    entries nonzero (the rigid-turn hold's mean angle); all False for a narrow one."""
    rows = np.asarray(rows)
    if rows.shape[1] < SPARSE_MIN_COLUMNS:
        return np.zeros(rows.shape[0], dtype=bool)
    return np.count_nonzero(rows, axis=1) > SPARSE_MAX_DENSITY * rows.shape[1]


class SparseLowRank:
    """A symmetric (n, n) matrix held as S + U^T diag(c) U: S sparse (CSR), U (r, n) dense
    rows, c (r,) > 0 weights. The energy Newton's matrix of a lattice: S (the energy, the
    contacts' and closures' terms, 5-8 % nonzero) plus the rigid-turn hold's penalty
    rho a a^T (a over every hinge), which alone would fill the whole matrix. Multiplies
    with ``@`` like the dense matrix; ``factor`` decides definiteness and solves without
    forming it (BorderedFactor)."""

    __array_ufunc__ = None  # x @ M for an array x: M.__rmatmul__

    def __init__(self, sparse, rows: np.ndarray | None = None, weights: np.ndarray | None = None):
        self.sparse = scipy.sparse.csr_matrix(sparse)
        n = self.sparse.shape[0]
        self.rows = np.zeros((0, n)) if rows is None else np.asarray(rows, dtype=float)
        self.weights = np.zeros(0) if weights is None else np.asarray(weights, dtype=float)
        self.shape = (n, n)
        #: a fill-reducing order of the bordered matrix (new position -> old index), from
        #: its first factorization; kept by plus_gram (a superset of the pattern)
        self.order: np.ndarray | None = None
        self._bordered = None
        self._permuted = None

    def bordered(self) -> tuple[scipy.sparse.csc_matrix, np.ndarray]:
        """The bordered matrix [[S, U^T], [U, -diag(1/c)]] (CSC, the border last) and the
        positions of S's diagonal in its data; formed once per matrix. S's CSR arrays are
        its CSC ones (S symmetric); where S does not store its whole diagonal, it is
        stored first (explicit zeros)."""
        if self._bordered is None:
            n, r = self.shape[0], len(self.weights)
            s = self.sparse
            s.sort_indices()
            column = np.repeat(np.arange(n), np.diff(s.indptr))
            on = s.indices == column
            if int(np.count_nonzero(on)) != n:  # a structurally missing diagonal entry
                coo = s.tocoo()
                s = scipy.sparse.csr_matrix(
                    (np.concatenate([coo.data, np.zeros(n)]),
                     (np.concatenate([coo.row, np.arange(n)]), np.concatenate([coo.col, np.arange(n)]))),
                    shape=s.shape)
                s.sum_duplicates()
                column = np.repeat(np.arange(n), np.diff(s.indptr))
                on = s.indices == column
            k, j = np.nonzero(self.rows)  # border entries, row k of U at column j
            order = np.lexsort((k, j))  # by column, then border row
            k, j = k[order], j[order]
            extra = np.bincount(j, minlength=n)  # border entries per column of S
            before = np.concatenate([[0], np.cumsum(extra)])  # extra entries before column j
            indptr = np.concatenate([s.indptr + before, [0] * r])
            nnz_s = len(s.data)
            total = nnz_s + 2 * len(k) + r
            data, indices = np.empty(total), np.empty(total, dtype=np.int32)
            pos_s = np.arange(nnz_s) + before[column]
            data[pos_s], indices[pos_s] = s.data, s.indices
            col_end = s.indptr[1:] + before[1:]  # end of column j in the new arrays
            rank = np.arange(len(j)) - before[j]  # k's rank among column j's border entries
            pos_b = col_end[j] - extra[j] + rank
            data[pos_b], indices[pos_b] = self.rows[k, j], n + k
            # the border columns n + k: U's row k, then its diagonal -1/c_k
            start = nnz_s + len(k)
            by_row = np.lexsort((j, k))
            counts = np.bincount(k, minlength=r) + 1
            indptr[n + 1:] = start + np.cumsum(counts)
            indptr[n] = start
            bk, bj = k[by_row], j[by_row]
            first = np.concatenate([[0], np.cumsum(counts)[:-1]])
            row_start = np.concatenate([[0], np.cumsum(counts - 1)])  # U's row k in by_row
            pos_u = start + first[bk] + np.arange(len(bk)) - row_start[bk]
            data[pos_u], indices[pos_u] = self.rows[bk, bj], bj
            pos_d = start + first + counts - 1
            data[pos_d], indices[pos_d] = -1.0 / self.weights, n + np.arange(r)
            bordered = scipy.sparse.csc_matrix((data, indices, indptr), shape=(n + r, n + r))
            self._bordered = (bordered, pos_s[on])
        return self._bordered

    def permuted(self) -> tuple[scipy.sparse.csc_matrix, np.ndarray, np.ndarray]:
        """The bordered matrix in ``order`` (CSC), the positions of S's diagonal in its data
        and their indices in S; formed once per matrix."""
        if self._permuted is None:
            k, _ = self.bordered()
            order, n = self.order, self.shape[0]
            kp = scipy.sparse.csc_matrix(k[order][:, order])
            kp.sort_indices()
            column = np.repeat(np.arange(kp.shape[1]), np.diff(kp.indptr))
            positions = np.flatnonzero((kp.indices == column) & (order[column] < n))
            self._permuted = (kp, positions, order[column[positions]])
        return self._permuted

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        w = self.weights.reshape((-1,) + (1,) * (np.ndim(x) - 1))  # x (n,) or (n, k)
        return self.sparse @ x + self.rows.T @ (w * (self.rows @ x))

    def __rmatmul__(self, x: np.ndarray) -> np.ndarray:  # symmetric
        return self @ x

    def diagonal(self) -> np.ndarray:
        return self.sparse.diagonal() + self.weights @ self.rows**2

    def max_abs(self) -> float:
        """max |entry|, exact on S's pattern and the low-rank term's largest entry elsewhere."""
        coo = self.sparse.tocoo()
        on = coo.data + np.einsum("k,ki,ki->i", self.weights, self.rows[:, coo.row],
                                  self.rows[:, coo.col]) if len(self.weights) else coo.data
        off = float(np.max(np.abs(self.weights) @ np.abs(self.rows), initial=0.0)) \
            * float(np.max(np.abs(self.rows), initial=0.0))
        return max(float(np.max(np.abs(on), initial=0.0)), off)

    def dense(self) -> np.ndarray:
        out = self.sparse.toarray()
        out += self.rows.T @ (self.rows * self.weights[:, None])
        return out

    def scaled(self, scale: np.ndarray) -> SparseLowRank:
        """diag(scale) M diag(scale)."""
        d = scipy.sparse.diags(scale)
        return SparseLowRank(d @ self.sparse @ d, self.rows * scale, self.weights)

    def plus_gram(self, rows, scale: float) -> SparseLowRank:
        """M + scale rows^T rows (rows (k, n) dense or sparse; dense ones join U)."""
        if rows.shape[0] == 0:
            return self
        if scipy.sparse.issparse(rows):
            rows = scipy.sparse.csr_matrix(rows)
            out = SparseLowRank(self.sparse + scale * (rows.T @ rows), self.rows, self.weights)
            out.order = self.order
            return out
        full = dense_rows(rows) if rows.shape[1] >= SPARSE_MIN_COLUMNS else np.ones(len(rows), bool)
        sp = scipy.sparse.csr_matrix(rows[~full])
        return SparseLowRank(self.sparse + scale * (sp.T @ sp),
                             np.vstack([self.rows, rows[full]]),
                             np.concatenate([self.weights, np.full(int(full.sum()), scale)]))


class BorderedFactor:
    """A sparse LDL^T of the bordered matrix K = [[S + diag(shift), U^T], [U, -diag(1/c)]]
    of M = S + U^T diag(c) U (+ diag(shift)): M is the Schur complement of K's lower block,
    so by Sylvester's law of inertia K has r (= rank of the border) more negative pivots
    than M, and M is positive definite iff K has exactly r negative pivots and no zero one.
    The factorization is SuperLU in symmetric mode without row pivoting (as
    magbots.reference.solver.positive_definite), a fill-reducing order, the dense border
    last. ``solve`` solves M x = b by K with one step of iterative refinement on M (for one
    right-hand side or several)."""

    def __init__(self, matrix: SparseLowRank, shift: np.ndarray | None = None):
        self.matrix, n, r = matrix, matrix.shape[0], len(matrix.weights)
        self.shift = np.zeros(n) if shift is None else np.asarray(shift, dtype=float)
        self.definite, self.lu, self.n, self.negatives = False, None, n, None
        self.order = matrix.order
        if self.order is not None:  # the order found before: no new ordering
            k, positions, index = matrix.permuted()
            data = k.data.copy()
            data[positions] += self.shift[index]
            spec = "NATURAL"
        else:
            k, positions = matrix.bordered()
            data = k.data.copy()
            data[positions] += self.shift
            spec = "MMD_AT_PLUS_A"
        k = scipy.sparse.csc_matrix((data, k.indices, k.indptr), shape=k.shape)
        try:
            lu = scipy.sparse.linalg.splu(k, permc_spec=spec, diag_pivot_thresh=0.0,
                                          options={"SymmetricMode": True})
        except RuntimeError:  # an exactly zero pivot
            return
        if not np.array_equal(lu.perm_r, lu.perm_c):  # rows pivoted: no inertia
            return
        if matrix.order is None:
            matrix.order = np.argsort(lu.perm_c)
        d = lu.U.diagonal()
        self.lu = lu
        #: negative eigenvalues of M (Sylvester), where the pivots are finite and nonzero
        self.negatives = int(np.sum(d < 0.0)) - r if np.all(np.isfinite(d)) and np.all(d != 0.0) else None
        self.definite = self.negatives == 0

    def _apply(self, b: np.ndarray) -> np.ndarray:
        r = len(self.matrix.weights)
        full = np.concatenate([b, np.zeros((r, *b.shape[1:]))])
        if self.order is None:
            return self.lu.solve(full)[: self.n]
        x = np.empty_like(full)
        x[self.order] = self.lu.solve(full[self.order])
        return x[: self.n]

    def solve(self, b: np.ndarray, refine: bool = True) -> np.ndarray:
        """M x = b for b (n,) or (n, k); ``refine``: with one step of iterative refinement."""
        x = self._apply(b)
        if not refine:
            return x
        shift = self.shift if b.ndim == 1 else self.shift[:, None]
        return x + self._apply(b - (self.matrix @ x + shift * x))
