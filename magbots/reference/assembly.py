"""Total-Lagrangian assembly of the hard-magnetic neo-Hookean energy on a ChainMesh.

Unknowns: the displacement ``U`` (2, N) of every quadratic node (scikit-fem's ``doflocs``),
flattened x, z per node. The total potential energy (J; 2D integrals times the width W) is

    Pi(U) = sum_e int W_nH(F) dA W  -  f . U  +  contact penalties,
    f = f_B (B) + f_g,   f_B[a, i] = W int B_i M_J dN_a/dX_J dA,   f_g[a, z] = -W int rho g N_a dA,

since the magnetic energy ``-(F M) . B`` and the weight ``rho g z`` are linear in ``U``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from skfem import Basis, ElementQuad2, MeshQuad1

from magbots.reference.material import Plane, neo_hookean
from magbots.reference.mesh import FILM_BODY, ChainMesh

GRAVITY_M_S2 = 9.81


class Assembly:
    """Precomputed shape-function gradients, weights and dof maps of one mesh."""

    def __init__(self, mesh: ChainMesh, width_m: float, plane: Plane, bulk_ratio: float = 100.0):
        self.mesh = mesh
        self.width_m = width_m
        self.plane = plane
        self.bulk_ratio = bulk_ratio
        self.basis = Basis(MeshQuad1(mesh.p, mesh.t), ElementQuad2(), intorder=4)
        b = self.basis
        self.X = b.doflocs.copy()  # (2, N) reference positions of the quadratic nodes
        self.n_nodes = b.N
        self.n_dofs = 2 * b.N
        self.grad = np.array([b.basis[a][0].grad for a in range(len(b.basis))])  # (9, 2, E, Q)
        self.val = np.array([np.asarray(b.basis[a][0]) for a in range(len(b.basis))])  # (9, E, Q)
        self.dx = b.dx * width_m  # (E, Q) volume weights (m^3)
        self._G = np.ascontiguousarray(self.grad.transpose(2, 3, 0, 1))  # (E, Q, 9, 2)
        edofs = b.element_dofs  # (9, E)
        self.edofs = edofs
        vd = np.stack([2 * edofs, 2 * edofs + 1], axis=1)  # (9, 2, E)
        self.vdofs = vd.transpose(2, 0, 1).reshape(edofs.shape[1], -1)  # (E, 18), (a, i) order
        n_e = self.vdofs.shape[1]
        self.rows = np.repeat(self.vdofs, n_e, axis=1).ravel()
        self.cols = np.tile(self.vdofs, (1, n_e)).ravel()
        self.shear = mesh.shear_Pa[:, None]  # (E, 1)
        self.is_film = mesh.body == FILM_BODY
        M = mesh.magnetization  # (2, E)
        # f_B for a unit field along k: int M_J dN_a/dX_J, at dofs (a, k)
        mdn = np.einsum("aJeq,Je,eq->ae", self.grad, M, self.dx)  # (9, E)
        self.f_unit_field = np.zeros((2, self.n_dofs))
        for k in range(2):
            np.add.at(self.f_unit_field[k], 2 * edofs + k, mdn)
        w = np.einsum("aeq,e,eq->ae", self.val, mesh.density, self.dx)
        self.f_gravity = np.zeros(self.n_dofs)
        np.add.at(self.f_gravity, 2 * edofs + 1, -GRAVITY_M_S2 * w)
        # row-sum lumped mass (kg per dof, x and z alike; positive for the 9-node element)
        self.lumped_mass = np.repeat(-self.f_gravity[1::2] / GRAVITY_M_S2, 2)
        # constant part of the magnetic energy, -int M . B dV, per unit field component
        self.mag_const = -np.einsum("ke,eq->k", M, self.dx)
        self.volume = self.dx.sum(axis=1)

    def field_load(self, B_xz: NDArray) -> NDArray:
        return B_xz[0] * self.f_unit_field[0] + B_xz[1] * self.f_unit_field[1]

    def deformation_gradient(self, U: NDArray) -> NDArray:
        """F at every quadrature point, shape (E, Q, 2, 2)."""
        ue = U.reshape(-1, 2)[self.edofs]  # (9, E, 2)
        return np.eye(2) + np.einsum("aei,aJeq->eqiJ", ue, self.grad)

    def element_energy(self, U: NDArray) -> NDArray:
        """Strain energy of each element (J); +inf where an element is inverted."""
        W, _, _ = neo_hookean(self.deformation_gradient(U), self.shear, self.plane, self.bulk_ratio)
        return np.sum(W * self.dx, axis=1)

    def elastic(self, U: NDArray, tangent: bool = True) -> tuple[float, NDArray, sp.coo_matrix | None]:
        """Strain energy (J), its gradient (N) and (optionally) its Hessian (N/m)."""
        W, P, A = neo_hookean(self.deformation_gradient(U), self.shear, self.plane, self.bulk_ratio)
        energy = float(np.sum(W * self.dx))
        if not np.isfinite(energy):
            return np.inf, np.full(self.n_dofs, np.nan), None
        n_e, n_q, n_a = self._G.shape[0], self._G.shape[1], self._G.shape[2]
        Pw = P * self.dx[..., None, None]  # (E, Q, 2, 2)
        # r[e, a, i] = sum_q sum_J Pw[e, q, i, J] G[e, q, a, J]
        re = np.matmul(self._G, np.swapaxes(Pw, -1, -2)).sum(axis=1).reshape(n_e, -1)
        r = np.zeros(self.n_dofs)
        np.add.at(r, self.vdofs, re)
        if not tangent:
            return energy, r, None
        # K[e, (a, i), (b, k)] = sum_q dx G[a, J] A[i, J, k, L] G[b, L], as batched matmuls
        Aw = (A * self.dx[..., None, None, None, None]).transpose(0, 1, 3, 2, 4, 5).reshape(n_e, n_q, 2, 8)
        t1 = np.matmul(self._G, Aw).reshape(n_e, n_q, n_a * 4, 2)  # [(a, i, k), L]
        t2 = np.matmul(t1, np.swapaxes(self._G, -1, -2))  # [(a, i, k), b]
        ke = t2.sum(axis=1).reshape(n_e, n_a, 2, 2, n_a).transpose(0, 1, 2, 4, 3)
        K = sp.coo_matrix((ke.ravel(), (self.rows, self.cols)), shape=(self.n_dofs, self.n_dofs))
        return energy, r, K
