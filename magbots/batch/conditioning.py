"""How well conditioned a scene's Newton solve is, in SI and in the batch's units (MuJoCo C,
float64; no Warp needed). The numbers behind docs/gpu.md's "Conditioning" table.

Newton's Hessian is H = M_eff + sum_i D_i J_i' J_i over the constraint rows in their
quadratic state, where M_eff is the discrete integrator's effective metric: the mass matrix
plus h * damping + h^2 * stiffness of the joints (``efm_diag``), of the active tendon springs
(``efm_ts`` J_t' J_t) and of the velocity-dependent actuators (``efm_as`` a' a: the
stabilizer's dampers). :func:`effective_metric` assembles it; it satisfies
M_eff qacc_smooth = qfrc_smooth + efm_c + efm_ca to rounding when no fluid acts (tested).

:func:`conditioning_over_cycle` runs one match cycle (:mod:`magbots.batch.match`'s profile)
of a scene on MuJoCo C in SI and in the batch's units side by side and reports, as the
largest over samples every ``every`` steps: cond M, cond M_eff and cond H in both units,
cond of H after Jacobi scaling (what a Cholesky factorization's accuracy depends on), the
rows by type, and the float32 residue that one incremental update of H leaves
(eps32 * max_i D_i |J_i|^2_inf) relative to H's smallest eigenvalue
(:mod:`magbots.batch.newton`).

Run: ``python -m magbots.batch.conditioning crawler 28`` (scene, peak mT, optional every).
"""

from __future__ import annotations

import json
import sys

import mujoco
import numpy as np

EPS32 = float(np.finfo(np.float32).eps)


def _dense(values, rownnz, rowadr, colind, shape) -> np.ndarray:
    out = np.zeros(shape)
    if values.size == shape[0] * shape[1]:  # stored dense
        return values.reshape(shape).copy()
    mujoco.mju_sparse2dense(out, values, rownnz, rowadr, colind)
    return out


def effective_metric(m: mujoco.MjModel, d: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """(M, M_eff), dense (nv, nv), at ``d``'s state after ``mj_forward`` (see the module doc)."""
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    E = M + np.diag(d.efm_diag)
    if d.nefmT:
        TJ = _dense(d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind, (m.ntendon, m.nv))
        for i in range(d.nefmT):
            E += d.efm_ts[i] * np.outer(TJ[d.efm_tid[i]], TJ[d.efm_tid[i]])
    if d.nefmA:
        mom = _dense(d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind, (m.nu, m.nv))
        for i in range(d.nefmA):
            E += d.efm_as[i] * np.outer(mom[d.efm_aid[i]], mom[d.efm_aid[i]])
    return M, E


def constraint_jacobian(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    """(nefc, nv) dense constraint Jacobian."""
    return _dense(d.efc_J, d.efc_J_rownnz, d.efc_J_rowadr, d.efc_J_colind, (d.nefc, m.nv))


def newton_hessian(m: mujoco.MjModel, d: mujoco.MjData) -> dict:
    """M, M_eff, H (dense), the largest D_i |J_i|^2_inf over the rows, and the row types."""
    M, E = effective_metric(m, d)
    H = E.copy()
    row_max = 0.0
    rows: dict[str, int] = {}
    if d.nefc:
        J = constraint_jacobian(m, d)
        quad = d.efc_state == mujoco.mjtConstraintState.mjCNSTRSTATE_QUADRATIC
        H += J[quad].T @ (d.efc_D[quad, None] * J[quad])
        row_max = float((d.efc_D[:, None] * J**2).max())
        for t in d.efc_type:
            key = mujoco.mjtConstraint(int(t)).name.removeprefix("mjCNSTR_").lower()
            rows[key] = rows.get(key, 0) + 1
    return {"M": M, "M_eff": E, "H": H, "row_max_DJ2": row_max, "rows": rows}


def _cond(a: np.ndarray) -> float:
    ev = np.linalg.eigvalsh(a)
    return float(ev[-1] / ev[0])


def _jacobi_cond(a: np.ndarray) -> float:
    s = 1.0 / np.sqrt(np.diag(a))
    return _cond(a * s[:, None] * s[None, :])


def conditioning_over_cycle(scene_name: str, peak_mT: float, every: int = 10) -> dict:
    """The largest condition numbers over one match cycle at ``peak_mT`` (module doc)."""
    from magbots.batch.match import ReferenceCycle
    from magbots.batch.units import UnitScale, scale_model

    cycle = ReferenceCycle.of(scene_name)
    built = cycle.built
    m_si = built.model
    m_mm = scale_model(m_si, UnitScale())
    d_si, d_mm = mujoco.MjData(m_si), mujoco.MjData(m_mm)
    n = cycle.cycle_steps
    worst = {key: 0.0 for key in ("cond_M_si", "cond_Meff_si", "cond_H_si", "cond_M", "cond_Meff",
                                  "cond_H", "cond_H_jacobi", "incremental_residue")}
    extra: dict = {"max_nefc": 0, "rows": {}}
    for k in range(n):
        built.set_field(d_si, cycle.field_T(peak_mT, k))
        d_mm.ctrl[:] = d_si.ctrl  # the control stays in tesla
        mujoco.mj_step(m_si, d_si)
        mujoco.mj_step(m_mm, d_mm)
        if k % every:
            continue
        for m, d, tag in ((m_si, d_si, "_si"), (m_mm, d_mm, "")):
            mujoco.mj_forward(m, d)
            h = newton_hessian(m, d)
            worst["cond_M" + tag] = max(worst["cond_M" + tag], _cond(h["M"]))
            worst["cond_Meff" + tag] = max(worst["cond_Meff" + tag], _cond(h["M_eff"]))
            worst["cond_H" + tag] = max(worst["cond_H" + tag], _cond(h["H"]))
            if tag:
                continue
            worst["cond_H_jacobi"] = max(worst["cond_H_jacobi"], _jacobi_cond(h["H"]))
            lam_min = float(np.linalg.eigvalsh(h["H"])[0])
            residue = EPS32 * h["row_max_DJ2"] / lam_min
            if residue > worst["incremental_residue"]:
                worst["incremental_residue"] = residue
                extra.update(residue_step=k, lambda_min_H=lam_min, row_max_DJ2=h["row_max_DJ2"])
            if d.nefc > extra["max_nefc"]:
                extra.update(max_nefc=int(d.nefc), max_ncon=int(d.ncon), rows=h["rows"])
    return {"scene": scene_name, "profile": cycle.profile, "peak_mT": peak_mT, "steps": n, "every": every,
            "nv": int(m_si.nv), "units": "mm-g-s", **worst, **extra}


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    every = int(args[2]) if len(args) > 2 else 10
    print(json.dumps(conditioning_over_cycle(args[0], float(args[1]), every)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
