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


def add_gram(out: np.ndarray, rows, weights=None, scale: float = 1.0) -> np.ndarray:
    """out += scale rows^T diag(weights) rows (weights None: all ones), in place; returns
    out. ``rows`` (k, n), dense or sparse; out (n, n) dense. Dense rows of a wide matrix are
    split by their fill: those with more than SPARSE_MAX_DENSITY of their entries nonzero
    (the rigid-turn hold's mean angle, over every hinge) are taken dense, the rest sparse."""
    if rows.shape[0] == 0:
        return out
    w = np.ones(rows.shape[0]) if weights is None else np.asarray(weights, dtype=float)
    if scipy.sparse.issparse(rows):
        rows = scipy.sparse.csr_matrix(rows)
        return add_sparse(out, rows.T @ scipy.sparse.diags(w) @ rows, scale)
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


def add_symmetric_product(out: np.ndarray, a, b: np.ndarray) -> np.ndarray:
    """out += a^T b + b^T a for a (k, n) dense or sparse and b (k, n) dense, in place."""
    if scipy.sparse.issparse(a):
        product = scipy.sparse.csr_matrix(a).T @ scipy.sparse.csr_matrix(b)
        return add_sparse(out, product + product.T)
    product = a.T @ b
    out += product + product.T
    return out


def add_sparse(out: np.ndarray, matrix, scale: float = 1.0) -> np.ndarray:
    """out += scale matrix for a sparse (n, n) matrix, in place; returns out."""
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

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        return self.sparse @ x + self.rows.T @ (self.weights * (self.rows @ x))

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
            return SparseLowRank(self.sparse + scale * (rows.T @ rows), self.rows, self.weights)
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
    last. ``solve`` solves M x = b by K with one step of iterative refinement on M."""

    def __init__(self, matrix: SparseLowRank, shift: np.ndarray | None = None):
        self.matrix, n, r = matrix, matrix.shape[0], len(matrix.weights)
        self.shift = np.zeros(n) if shift is None else np.asarray(shift, dtype=float)
        s = matrix.sparse + scipy.sparse.diags(self.shift) if shift is not None else matrix.sparse
        if r:
            u = scipy.sparse.csr_matrix(matrix.rows)
            k = scipy.sparse.bmat([[s, u.T], [u, scipy.sparse.diags(-1.0 / matrix.weights)]])
        else:
            k = s
        self.definite, self.lu, self.n, self.negatives = False, None, n, None
        try:
            lu = scipy.sparse.linalg.splu(scipy.sparse.csc_matrix(k), permc_spec="MMD_AT_PLUS_A",
                                          diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        except RuntimeError:  # an exactly zero pivot
            return
        if not np.array_equal(lu.perm_r, lu.perm_c):  # rows pivoted: no inertia
            return
        d = lu.U.diagonal()
        self.lu = lu
        #: negative eigenvalues of M (Sylvester), where the pivots are finite and nonzero
        self.negatives = int(np.sum(d < 0.0)) - r if np.all(np.isfinite(d)) and np.all(d != 0.0) else None
        self.definite = self.negatives == 0

    def _apply(self, b: np.ndarray) -> np.ndarray:
        r = len(self.matrix.weights)
        return self.lu.solve(np.concatenate([b, np.zeros(r)]))[: self.n]

    def solve(self, b: np.ndarray) -> np.ndarray:
        x = self._apply(b)
        return x + self._apply(b - (self.matrix @ x + self.shift * x))
