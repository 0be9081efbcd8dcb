"""nworld copies of one magbots scene on MuJoCo Warp, stepped together.

One scene is built once (``magbots.physics.build``), its model turned into the batch's units
(:mod:`magbots.batch.units`, float32-safe), handed to Warp with auto-reset cleared (Warp
refuses the flag; we detect and reset per world instead) and buffers sized from the scene
(:mod:`magbots.batch.buffers`). The state lives on the Warp device; torch views of Warp's
arrays (zero-copy, ``wp.to_torch``) carry every per-world computation, so no Python loop runs
over worlds. Everything at this interface is SI (field in tesla, positions in m): the unit
change is internal.

The device: ``device=None`` takes Warp's default (the first CUDA GPU if there is one, else
the CPU). On the CPU device Warp compiles its kernels with LLVM and runs them serially: it is
for tests and small runs, and :attr:`BatchSim.device` / the log line say so.
"""

from __future__ import annotations

import copy
import logging
from typing import Any

import mujoco
import numpy as np

from magbots.batch.buffers import Buffers, contact_buffers
from magbots.batch.newton import (
    DEFAULT_DIRECTION_SHIFT,
    DIRECTION_SHIFT_STEPS,
    HESSIAN_MODES,
    check_available,
    check_float32_solvable,
    rebuilt_hessian,
)
from magbots.batch.units import UnitScale, scale_model
from magbots.errors import InputError
from magbots.physics.model import BuiltModel

log = logging.getLogger("magbots.batch")

#: Warp's overflow bits that mean a world's contacts or constraint rows did not fit its
#: buffers (its answers are then wrong): nefc, njmax_nnz, broadphase, narrowphase, CCD.
BUFFER_OVERFLOW_BITS = (1 << 0) | (1 << 1) | (1 << 2) | (1 << 3) | (1 << 4)
_SOLVERS = {"Newton": mujoco.mjtSolver.mjSOL_NEWTON, "CG": mujoco.mjtSolver.mjSOL_CG}


def _import_warp():
    try:
        import warp as wp

        wp.config.quiet = True  # no banner, no per-module compile lines on stdout
        if hasattr(wp, "LOG_WARNING"):
            wp.config.log_level = wp.LOG_WARNING
        import mujoco_warp as mjw
        import torch
    except ImportError as e:  # the optional extra
        raise ImportError(
            f"magbots.batch needs the optional extra: pip install 'magbots[gpu]' ({e})"
        ) from e
    wp.init()
    return wp, mjw, torch


class BatchSim:
    """``nworld`` copies of ``built``'s scene on MuJoCo Warp.

    Args:
        built: the built scene (its ``model`` is read, with any joint damping already set;
            it is not changed).
        nworld: number of worlds (>= 1).
        device: a Warp device name ("cpu", "cuda:0") or None for Warp's default.
        units: the batch's units (default mm, g, s; ``UnitScale(1, 1, 1)`` keeps SI).
        buffers: contact / row buffers per world (default: derived from the scene).
        solver: "Newton" or "CG" for the batch (default: the preset's, Newton), and
            ``iterations`` its limit (default: the preset's). CG needs no factorization of
            the constraint Hessian, which float32 Newton can fail on (docs/gpu.md).
        hessian: Newton's Hessian, "rebuilt" every iteration (default: float32-safe, the
            same method as MuJoCo C's) or Warp's "incremental" update (faster; its float32
            cancellation residues make the contact-rich chains go NaN:
            :mod:`magbots.batch.newton`).
        direction_shift: with the rebuilt Hessian, for the first
            :data:`~magbots.batch.newton.DIRECTION_SHIFT_STEPS` physics steps after a world's
            :meth:`reset`, Newton's search direction solves (H + shift diag(H)) p = -g
            (default 1e-5; 0: plain Newton always): a damping of the step only, the answer is
            the same (:data:`magbots.batch.newton.DEFAULT_DIRECTION_SHIFT`).

    Raises NotImplementedError for a scene the float32 batch was measured not to follow
    (:func:`magbots.batch.newton.check_float32_solvable`: the eight-cell chain) or one with
    elements :func:`magbots.batch.units.scale_model` does not know.

    Attributes: ``device`` (str), ``on_cpu``, ``buffers``, ``model`` (the scaled MjModel),
    ``warp_model``, ``warp_data``, ``torch_device``.
    """

    def __init__(
        self,
        built: BuiltModel,
        nworld: int,
        device: str | None = None,
        units: UnitScale | None = None,
        buffers: Buffers | None = None,
        solver: str | None = None,
        iterations: int | None = None,
        hessian: str = "rebuilt",
        direction_shift: float = DEFAULT_DIRECTION_SHIFT,
    ):
        if isinstance(nworld, bool) or not isinstance(nworld, int) or nworld < 1:
            raise InputError("nworld", nworld, "an integer >= 1")
        if hessian not in HESSIAN_MODES:
            raise InputError("hessian", hessian, " or ".join(HESSIAN_MODES))
        if isinstance(direction_shift, bool) or not isinstance(direction_shift, int | float) or not (
                0.0 <= direction_shift < 1.0):
            raise InputError("direction_shift", direction_shift, "a number in [0, 1)")
        check_float32_solvable(built)
        self.direction_shift = float(direction_shift)
        wp, mjw, torch = _import_warp()
        self.hessian = hessian
        if hessian == "rebuilt":
            check_available()
        self._wp, self._mjw, self._torch = wp, mjw, torch
        self.built = built
        self.nworld = nworld
        self.units = units or UnitScale()
        si = copy.deepcopy(built.model)
        si.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        if solver is not None:
            if solver not in _SOLVERS:
                raise InputError("solver", solver, ", ".join(_SOLVERS))
            si.opt.solver = _SOLVERS[solver]
        if iterations is not None:
            if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
                raise InputError("iterations", iterations, "an integer >= 1")
            si.opt.iterations = iterations
        self.model = scale_model(si, self.units)
        self.buffers = buffers or contact_buffers(built)
        dev = wp.get_device(device)
        self.device = str(dev)
        self.on_cpu = dev.is_cpu
        self.torch_device = wp.device_to_torch(dev)
        if self.on_cpu:
            log.warning(
                "magbots.batch: %s on Warp's CPU device (no GPU in use): for tests and small "
                "runs; kernels compile with LLVM on first use (cached under ~/.cache/warp)",
                built.scene.name,
            )
        else:
            log.info("magbots.batch: %s on %s (%s)", built.scene.name, self.device, dev.name)
        d0 = mujoco.MjData(self.model)  # qpos0, no contacts yet: every buffer size is accepted
        with wp.ScopedDevice(dev):
            self.warp_model = mjw.put_model(self.model)
            # overflows are read per world from Data.overflow (health()), not printed per step
            self.warp_model.opt.warn_overflow = 0
            self.warp_data = mjw.put_data(self.model, d0, nworld=nworld, nconmax=self.buffers.nconmax,
                                          njmax=self.buffers.njmax)
        self._dev = dev
        d = self.warp_data
        t = torch
        self.qpos = wp.to_torch(d.qpos)  # (nworld, nq), model units, float32
        self.qvel = wp.to_torch(d.qvel)
        self.ctrl = wp.to_torch(d.ctrl)
        self.overflow = wp.to_torch(d.overflow)
        self._subtree_com = wp.to_torch(d.subtree_com)
        self._nefc = wp.to_torch(d.nefc)
        self._qpos_f = t.as_tensor(self.units.qpos_factors(built.model), dtype=t.float32,
                                   device=self.torch_device)
        self._qvel_f = t.as_tensor(self.units.qvel_factors(built.model), dtype=t.float32,
                                   device=self.torch_device)
        axes = built.scene.field.axes
        self.field_axes: tuple[str, ...] = tuple(axes)
        acts = [built.field_actuators[a] for a in axes]
        self._ctrl_ids = t.as_tensor(np.concatenate(acts).astype(np.int64), device=self.torch_device)
        self._ctrl_axis = t.as_tensor(
            np.concatenate([np.full(len(ids), i) for i, ids in enumerate(acts)]).astype(np.int64),
            device=self.torch_device)
        self._stab_ids = t.as_tensor(built.stabilizer_actuators.astype(np.int64), device=self.torch_device)
        self._stab_onset = t.as_tensor(built.stabilizer_onset_T, dtype=t.float32, device=self.torch_device)
        self.qpos0_si = t.as_tensor(built.model.qpos0, dtype=t.float32, device=self.torch_device)
        self._all = t.ones(nworld, dtype=t.bool, device=self.torch_device)
        self._contacts_current = False  # Warp's contact list describes the last step
        # the direction shift per world, on while it resolves its reset state (newton.py)
        self._shift = t.zeros(nworld, dtype=t.float32, device=self.torch_device)
        self._shift_wp = wp.from_torch(self._shift)
        self._since_reset = t.full((nworld,), DIRECTION_SHIFT_STEPS, dtype=t.int64, device=self.torch_device)
        # steps since the latest reset of any world (host side): past DIRECTION_SHIFT_STEPS
        # every world's shift is 0 and the per-step update is skipped
        self._since_any_reset = DIRECTION_SHIFT_STEPS

    # -- state in SI ---------------------------------------------------------------------

    def qpos_si(self):
        """(nworld, nq) joint positions, SI (m, rad)."""
        return self.qpos / self._qpos_f

    def qvel_si(self):
        """(nworld, nv) joint velocities, SI (m/s, rad/s)."""
        return self.qvel / self._qvel_f

    def set_state_si(self, qpos, qvel, mask=None) -> None:
        """Write SI states ((nworld, nq), (nworld, nv) tensors; None: that part left as it
        is) into the worlds in ``mask`` (default all)."""
        mask = self._all if mask is None else mask
        if qpos is not None:
            self.qpos[mask] = (qpos * self._qpos_f)[mask]
        if qvel is not None:
            self.qvel[mask] = (qvel * self._qvel_f)[mask]

    def com_m(self):
        """(nworld, 3) the robot's center of mass at the current qpos, m."""
        with self._wp.ScopedDevice(self._dev):
            self._mjw.kinematics(self.warp_model, self.warp_data)
            self._mjw.com_pos(self.warp_model, self.warp_data)
        return self._subtree_com[:, 0, :] / self.units.length

    # -- field and stepping ----------------------------------------------------------------

    def set_field_T(self, field_T) -> None:
        """The uniform field per world, (nworld, n_axes) tensor in tesla along the scene's
        axes; the stabilizer's dampers get |B| where it is over their onset, else 0."""
        self.ctrl[:, self._ctrl_ids] = field_T[:, self._ctrl_axis].to(self.ctrl.dtype)
        if len(self._stab_ids):
            mag = self._torch.linalg.vector_norm(field_T, dim=1, keepdim=True).to(self.ctrl.dtype)
            self.ctrl[:, self._stab_ids] = self._torch.where(mag > self._stab_onset, mag, 0.0)

    def step(self, nstep: int = 1) -> None:
        """``nstep`` physics steps of every world."""
        shifting = self.hessian == "rebuilt" and self.direction_shift > 0
        with self._wp.ScopedDevice(self._dev), rebuilt_hessian(
                self.hessian == "rebuilt", self._shift_wp if shifting else None):
            for _ in range(nstep):
                if shifting and self._since_any_reset <= DIRECTION_SHIFT_STEPS:
                    self._shift.copy_((self._since_reset < DIRECTION_SHIFT_STEPS) * self.direction_shift)
                    self._since_reset += 1
                    self._since_any_reset += 1
                self._mjw.step(self.warp_model, self.warp_data)
        self._contacts_current = nstep > 0 or self._contacts_current

    # -- safety -------------------------------------------------------------------------------

    def clear_flags(self) -> None:
        """Forget Warp's overflow bits (they are sticky until cleared)."""
        self.overflow.zero_()

    def health(self) -> dict[str, Any]:
        """Per-world flags since the last :meth:`clear_flags`: ``nonfinite``, ``overflow``
        (a buffer overflowed: Warp's bits, or more contacts than the world's share), both
        (nworld,) bool tensors, and ``unstable`` = either."""
        t = self._torch
        finite = t.isfinite(self.qpos).all(dim=1) & t.isfinite(self.qvel).all(dim=1)
        over = (self.overflow & BUFFER_OVERFLOW_BITS) != 0
        over |= self._nefc > self.buffers.njmax
        if self._contacts_current:  # a reset leaves a stale contact list behind
            over |= self.contacts_per_world() > self.buffers.nconmax
        return {"nonfinite": ~finite, "overflow": over, "unstable": (~finite) | over}

    def contacts_per_world(self):
        """(nworld,) contacts of each world in the last step (the buffer is shared)."""
        t = self._torch
        n = int(self.warp_data.nacon.numpy()[0])
        if n == 0:
            return t.zeros(self.nworld, dtype=t.int64, device=self.torch_device)
        n = min(n, self.warp_data.contact.worldid.shape[0])
        wid = self._wp.to_torch(self.warp_data.contact.worldid)[:n].to(t.int64)
        return t.bincount(wid, minlength=self.nworld)[: self.nworld]

    def reset(self, mask=None, qpos_si=None, qvel_si=None) -> None:
        """Reset the worlds in ``mask`` ((nworld,) bool tensor, default all) to the model's
        initial state (``mjw.reset_data``: zero velocity, time, control, warm start,
        overflow bits), then write ``qpos_si`` / ``qvel_si`` (full (nworld, ...) SI
        tensors; only the masked rows are used) if given. Other worlds are untouched."""
        wp = self._wp
        mask = self._all if mask is None else mask
        with wp.ScopedDevice(self._dev):
            self._mjw.reset_data(self.warp_model, self.warp_data, reset=wp.from_torch(mask.contiguous()))
        self.set_state_si(qpos_si, qvel_si, mask)
        self.overflow[mask] = 0
        self._since_reset[mask] = 0
        self._since_any_reset = 0
        self._contacts_current = False
