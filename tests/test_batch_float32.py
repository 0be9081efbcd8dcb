"""magbots.batch in float32, scene by scene (issue 13 item 2): Newton's Hessian rebuilt every
iteration keeps the contact-rich chains finite and on MuJoCo C; the chain the float32 batch
cannot follow is refused. The crawler's and the swimmer's matches are in tests/test_batch.py.

The Warp tests start from MuJoCo C's state a few steps before a contact-rich moment of the
field cycle (``match_rollout(start_step=...)``): the Warp CPU device is too slow for whole
cycles in CI (docs/gpu.md has them). Budget: about 25 s with Warp's kernel cache warm, plus
about 25 s of LLVM compile for the dual crawler's kernels on a cold cache."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from magbots.batch.newton import MAX_FLOAT32_FLOOR_SEGMENTS, check_float32_solvable
from magbots.physics import build
from magbots.scene import load_scene


def test_effective_metric_is_the_discrete_integrators_and_mm_g_s_conditions_it():
    """M_eff (what Newton's Hessian is built on) solves the smooth dynamics exactly:
    M_eff qacc_smooth = qfrc_smooth + efm_c + efm_ca (a term left out or mis-scaled shows at
    1e-2; plain M misses by 1e6-1e7 times more); in mm-g-s its condition number drops by 1e2-1e3."""
    from magbots.batch.conditioning import effective_metric, newton_hessian
    from magbots.batch.units import UnitScale, scale_model
    from magbots.locomotion import DEFAULT_DAMPING_TIME_S, apply_joint_damping

    built = build(load_scene("crawler"))
    apply_joint_damping(built, DEFAULT_DAMPING_TIME_S)
    conds = []
    for m in (built.model, scale_model(built.model, UnitScale())):
        d = mujoco.MjData(m)
        for k in range(200):  # bend it under 30 mT so the tendon springs engage
            built.set_field(d, np.array([0.0, 0.0, 0.03 * min(1.0, k / 100)]))
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
        M, E = effective_metric(m, d)
        rhs = d.qfrc_smooth + d.efm_c + d.efm_ca
        miss_eff = np.abs(E @ d.qacc_smooth - rhs).max()
        miss_plain = np.abs(M @ d.qacc_smooth - d.qfrc_smooth).max()
        assert d.nefmT > 0 and miss_eff < 1e-9 * np.abs(rhs).max() and miss_eff < 1e-6 * miss_plain
        h = newton_hessian(m, d)
        assert sum(h["rows"].values()) == d.nefc and set(h["rows"]) <= {"contact_pyramidal"}
        conds.append(np.linalg.cond(E))
    assert conds[1] < conds[0] / 100


def test_the_long_floor_chain_is_refused_with_its_reason():
    """The eight-cell chain (64 segments on a floor) is refused before any work, naming the
    scene, its length, the measured limit and the way out; the chains measured to match pass."""
    eight = build(load_scene("eight-cell"))
    with pytest.raises(NotImplementedError, match=r"'eight-cell'.*64 segments.*up to 40.*CPU path"):
        check_float32_solvable(eight)
    dual = build(load_scene("dual-crawler"))
    check_float32_solvable(dual)  # the longest floor chain measured to match
    assert len(dual.segments) == MAX_FLOAT32_FLOOR_SEGMENTS
    check_float32_solvable(build(load_scene("frog-swimmer")))  # 64 segments, no floor
    # the batch itself refuses it before loading Warp (so also without the .[gpu] extra)
    from magbots.batch.match import match_rollout
    from magbots.batch.sim import BatchSim

    with pytest.raises(NotImplementedError, match="eight-cell"):
        BatchSim(eight, 2, device="cpu")
    with pytest.raises(NotImplementedError, match="eight-cell"):
        match_rollout("eight-cell", [20.0], n_steps=5)


# -- MuJoCo Warp (CPU device without a GPU) ---------------------------------------------------


@pytest.fixture(scope="module")
def warp_mods():
    pytest.importorskip("mujoco_warp")
    return pytest.importorskip("torch")


@pytest.mark.warp
def test_rebuilt_hessian_is_scoped_and_checked(warp_mods):
    """Warp's own incremental rule and factorization are back after the block; a bad mode
    names the choices."""
    import warp as wp
    from mujoco_warp._src import solver

    from magbots.batch.newton import rebuilt_hessian
    from magbots.batch.sim import BatchSim
    from magbots.errors import InputError

    original, factor = solver._use_incremental, solver._cholesky_factorize_solve
    shift = wp.zeros(2, dtype=float, device="cpu")
    with rebuilt_hessian():
        assert solver._use_incremental is not original
        assert solver._use_incremental(None) is False
        assert solver._cholesky_factorize_solve is factor  # no shift asked
    with rebuilt_hessian(shift=shift):
        assert solver._cholesky_factorize_solve is not factor
    assert solver._use_incremental is original and solver._cholesky_factorize_solve is factor
    with pytest.raises(RuntimeError), rebuilt_hessian(shift=shift):
        raise RuntimeError("inside")
    assert solver._use_incremental is original  # restored after an error too
    assert solver._cholesky_factorize_solve is factor
    with pytest.raises(InputError, match="rebuilt or incremental"):
        BatchSim(build(load_scene("crawler")), 1, device="cpu", hessian="lu")


@pytest.mark.warp
def test_dual_crawler_touchdown_stays_finite_and_on_mujoco_c(warp_mods):
    """Steps 1480-1560 of the dual crawler's paper cycle: the chain lands on 110-150 box
    corners (400-600 constraint rows). With Warp's incremental Hessian the 30 mT world went
    NaN at step 1509 (float32 cancellation residues, magbots.batch.newton); rebuilt, every
    field up to the coil limit stays finite and within 1.2e-5 rad of MuJoCo C (measured:
    3.8e-7, 6.1e-6, 1.2e-5 rad; COM 1.7e-5, 2.0e-5, 1.3e-5 mm)."""
    from magbots.batch.match import match_rollout

    r = match_rollout("dual-crawler", [30.0, 100.0, 200.0], n_steps=80, start_step=1480)
    assert r["hessian"] == "rebuilt" and r["solver"] == "Newton"
    assert r["first_unstable_step"] == [None, None, None]
    assert max(r["max_hinge_error_rad"]) < 2e-4
    assert max(r["max_com_error_mm"]) < 5e-4


@pytest.mark.warp
def test_dual_crawler_reset_states_stay_finite(warp_mods):
    """The envs' reset noise (+/- 0.01 rad on every hinge) starts the dual crawler up to 1 mm
    into the floor (76-140 contacts, H cond ~1e8 after Jacobi scaling). Newton's plain float32
    direction went NaN at the first physics step in 2 of these 8 worlds (0 and 2); damped for
    the first DIRECTION_SHIFT_STEPS after a reset (direction_shift 1e-5) none does, and
    MuJoCo C pushes all of them out. A world not reset is never damped."""
    import gymnasium as gym

    import magbots.gym  # noqa: F401  (registers the ids)
    from magbots.batch.newton import DEFAULT_DIRECTION_SHIFT, DIRECTION_SHIFT_STEPS

    env = gym.make_vec("magbots/DualCrawler-v0", num_envs=8, vectorization_mode="vector_entry_point",
                       device="cpu", coil_limit_mT=200.0)
    env.reset(seed=0)
    sim = env.sim
    assert sim.direction_shift == DEFAULT_DIRECTION_SHIFT and sim.hessian == "rebuilt"
    assert (sim.contacts_per_world() >= 0).all()
    sim.clear_flags()
    sim.step(3)
    assert not sim.health()["unstable"].any()
    assert (sim._shift == DEFAULT_DIRECTION_SHIFT).all()  # all 8 were reset 3 steps ago
    sim.step(DIRECTION_SHIFT_STEPS)
    assert not sim.health()["unstable"].any() and not sim._shift.any()  # off again
    env.close()
    with pytest.raises(ValueError, match="direction_shift"):
        from magbots.batch.sim import BatchSim

        BatchSim(sim.built, 1, device="cpu", direction_shift=-1e-5)
