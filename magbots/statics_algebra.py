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
