"""Pinocchio model of a MuJoCo arm, built from the compiled ``MjModel`` (pin 2.7 has no MJCF parser).

:func:`build_pinocchio_model` walks the arm's hinge-joint bodies and turns them into a serial
(or tree) ``pinocchio.Model`` whose world frame is MuJoCo's world frame and whose joint angles are
MuJoCo's ``qpos`` of those joints. Every body that hangs rigidly on an arm link (fixed bodies, the
gripper, and bodies with non-arm joints such as the fingers, frozen at a given configuration) is
lumped into the inertia of that link. :class:`PinocchioArm` then evaluates the terms the law reads
(:class:`~impedance_gym.control.terms.ModelTerms`, :class:`~impedance_gym.control.terms.EndEffectorKinematics`).

Units are SI throughout: m, rad, kg, s, N·m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np
import pinocchio as pin

from ...control.terms import EndEffectorKinematics, ModelTerms
from .mujoco_model import FRICTION_VELOCITY

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class PinocchioArm:
    """Rigid-body model of an n-joint arm plus MuJoCo's joint armature, damping and dry friction.

    Attributes:
        model: the ``pinocchio.Model``; its configuration is the arm joints' MuJoCo ``qpos`` (rad),
            in the order of ``joint_ids`` given to :func:`build_pinocchio_model`.
        data: the ``pinocchio.Data`` reused by :meth:`compute` (so an instance is not thread-safe).
        frame_id: pinocchio frame index of the end-effector site.
        armature: rotor inertia added to the mass-matrix diagonal, shape (n,), kg·m².
        damping: viscous joint damping, shape (n,), N·m·s/rad.
        frictionloss: dry joint friction, shape (n,), N·m.
        n: number of arm joints.
    """

    def __init__(
        self,
        model: pin.Model,
        frame_id: int,
        armature: np.ndarray,
        damping: np.ndarray,
        frictionloss: np.ndarray,
    ) -> None:
        n = model.nv
        if model.nq != n:
            raise ValueError(f"model must have nq == nv (revolute joints only), got nq={model.nq}, nv={n}")
        for name, arr in (("armature", armature), ("damping", damping), ("frictionloss", frictionloss)):
            if np.shape(arr) != (n,):
                raise ValueError(f"{name} must have shape ({n},), got {np.shape(arr)}")
        if not 0 <= frame_id < model.nframes:
            raise ValueError(f"frame_id {frame_id} out of range [0, {model.nframes})")
        self.model = model
        self.data = model.createData()
        self.frame_id = int(frame_id)
        self.armature = np.array(armature, dtype=float)
        self.damping = np.array(damping, dtype=float)
        self.frictionloss = np.array(frictionloss, dtype=float)
        self.n = n
        self._zeros = np.zeros(n)
        # Per-call constants (compute runs at 500 Hz): the strict lower triangle, diag(armature), 0.01 rad/s.
        self._lower = np.tril(np.ones((n, n), dtype=bool), -1)
        self._rotor = np.diag(self.armature)
        self._friction_velocity = np.full(n, FRICTION_VELOCITY)

    def compute(self, q: np.ndarray, qd: np.ndarray) -> tuple[ModelTerms, EndEffectorKinematics]:
        """Model terms and end-effector kinematics at joint positions ``q`` and velocities ``qd``.

        Args:
            q: joint positions, shape (n,), rad (MuJoCo ``qpos`` of the arm joints).
            qd: joint velocities, shape (n,), rad/s.

        Returns:
            ``(ModelTerms, EndEffectorKinematics)`` where

            - ``mass_matrix`` (n, n), kg·m²: CRBA inertia (symmetrised) + diag(armature);
            - ``bias`` (n,), N·m: C(q, qd) qd + G(q) (pinocchio's nonLinearEffects, as MuJoCo's qfrc_bias);
            - ``friction`` (n,), N·m: damping * qd + frictionloss * tanh(qd / 0.01), a smooth
              approximation of MuJoCo's dry friction with a 0.01 rad/s velocity scale;
            - the site's ``position`` (3,) m and ``rotation`` (3, 3) in the world frame, its ``jacobian``
              (6, n) with linear rows (m/s) then angular rows (rad/s) expressed in the world frame at the
              site point, and ``jacobian_dot_qd`` (6,) = dJ/dt qd, the classical (not spatial) acceleration
              of the site at zero joint acceleration (m/s², rad/s²).

        Raises:
            ValueError: if ``q`` or ``qd`` does not have shape (n,) or is not finite.
        """
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        if q.shape != (self.n,) or qd.shape != (self.n,):
            raise ValueError(f"q and qd must have shape ({self.n},), got {q.shape} and {qd.shape}")
        if not (_all_finite(q) and _all_finite(qd)):
            raise ValueError("q and qd must be finite")
        model, data, fid = self.model, self.data, self.frame_id

        upper = pin.crba(model, data, q)  # upper triangle only
        mass = upper + self._rotor
        np.copyto(mass, upper.T, where=self._lower)
        bias = pin.nonLinearEffects(model, data, q, qd).copy()
        friction = self.damping * qd + self.frictionloss * np.tanh(qd / self._friction_velocity)  # smooth_dry_friction

        # Placements, velocities and (qdd = 0) accelerations of all joints, then the site frame.
        pin.forwardKinematics(model, data, q, qd, self._zeros)
        pin.computeJointJacobians(model, data)  # reuses data.oMi from forwardKinematics
        placement = pin.updateFramePlacement(model, data, fid)
        jacobian = pin.getFrameJacobian(model, data, fid, _LWA)
        accel = pin.getFrameClassicalAcceleration(model, data, fid, _LWA)
        kin = EndEffectorKinematics(
            position=placement.translation.copy(),
            rotation=placement.rotation.copy(),
            jacobian=jacobian,
            jacobian_dot_qd=accel.vector.copy(),
        )
        return ModelTerms(mass_matrix=mass, bias=bias, friction=friction), kin

    def raw_terms(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, ...]:
        """What :meth:`compute` gets from pinocchio, before its numpy steps: the same seven calls in the same order,
        for a compiled caller that assembles M, the bias and the friction itself bit for bit
        (:func:`~impedance_gym.envs.law_kernel.law_step_with_pinocchio`). ``q``, ``qd``: (n,), not checked.

        Returns:
            ``(crba's upper triangle (n, n), nonLinearEffects (n,), the frame Jacobian (6, n), the frame's position
            (3,) and rotation (3, 3), its classical acceleration (6,))``, as in :meth:`compute`.
        """
        model, data, fid = self.model, self.data, self.frame_id
        upper = pin.crba(model, data, q)
        bias = pin.nonLinearEffects(model, data, q, qd)
        pin.forwardKinematics(model, data, q, qd, self._zeros)
        pin.computeJointJacobians(model, data)
        placement = pin.updateFramePlacement(model, data, fid)
        jacobian = pin.getFrameJacobian(model, data, fid, _LWA)
        accel = pin.getFrameClassicalAcceleration(model, data, fid, _LWA)
        return upper, bias, jacobian, placement.translation, placement.rotation, accel.vector


def _all_finite(values: np.ndarray) -> bool:
    """``np.isfinite(values).all()``, cheaply when true (the dot product is finite unless it overflows)."""
    return math.isfinite(values.dot(values)) or bool(np.isfinite(values).all())


def _joint_model(axis: np.ndarray) -> pin.JointModel:
    """Revolute joint about ``axis`` (unit, joint frame); the axis-aligned kinds are the fastest."""
    for i, kind in enumerate((pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ)):
        if np.allclose(axis, np.eye(3)[i], atol=1e-12):
            return kind()
    return pin.JointModelRevoluteUnaligned(axis)


def build_pinocchio_model(
    mj_model: mujoco.MjModel,
    joint_ids: Sequence[int],
    site_id: int,
    mj_data: mujoco.MjData | None = None,
    mass_scale: float = 1.0,
) -> PinocchioArm:
    """Build a :class:`PinocchioArm` of the arm driven by ``joint_ids`` with end-effector site ``site_id``.

    Each arm joint becomes a pinocchio revolute joint whose frame is its MuJoCo body's frame moved to the
    joint anchor (``jnt_pos``), so pinocchio's q equals MuJoCo's qpos (hinge ``ref`` / qpos0 included).
    The first joint's placement holds the world pose of the arm root (e.g. the robosuite mount), so
    pinocchio's world is MuJoCo's world. Gravity is ``mj_model.opt.gravity`` (zero if disabled).
    Every body whose nearest arm-joint ancestor (itself included) is joint k is lumped rigidly into link k;
    bodies with non-arm joints (gripper fingers) are lumped at their configuration in ``mj_data``
    (``mj_model.qpos0`` if None). Bodies not below any arm joint are fixed to the world and ignored.
    All relative placements come from one ``mujoco.mj_kinematics`` pass at that configuration with the arm
    joints at qpos0. ``mj_data`` is not modified.

    Args:
        mj_model: the compiled MuJoCo model.
        joint_ids: MuJoCo joint indices of the arm, hinge joints, ordered from base to tip (n of them).
        site_id: MuJoCo site index of the end-effector; must hang on an arm link.
        mj_data: data whose ``qpos`` (and mocap poses) set the frozen non-arm joints; None for qpos0.
        mass_scale: factor (> 0) applied to every lumped body's mass and rotational inertia, to study
            model error; armature, damping and friction are not scaled.

    Returns:
        The :class:`PinocchioArm`, with ``armature``, ``damping``, ``frictionloss`` from the joints' dofs.

    Raises:
        ValueError: on an empty, repeated, out-of-range or wrongly ordered ``joint_ids``; a non-hinge arm
            joint or an arm body with several joints; an out-of-range or non-arm ``site_id``; an
            ``mj_data`` of another model; or a non-positive ``mass_scale``.
    """
    joint_ids = [int(j) for j in joint_ids]
    if not joint_ids:
        raise ValueError("joint_ids must not be empty")
    if len(set(joint_ids)) != len(joint_ids):
        raise ValueError(f"joint_ids must be unique, got {joint_ids}")
    for j in joint_ids:
        if not 0 <= j < mj_model.njnt:
            raise ValueError(f"joint id {j} out of range [0, {mj_model.njnt})")
        if mj_model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            raise ValueError(f"joint {j} ({mj_model.joint(j).name!r}) is not a hinge joint")
        if mj_model.body_jntnum[mj_model.jnt_bodyid[j]] != 1:
            raise ValueError(f"the body of joint {j} ({mj_model.joint(j).name!r}) must have exactly one joint")
    site_id = int(site_id)
    if not 0 <= site_id < mj_model.nsite:
        raise ValueError(f"site_id {site_id} out of range [0, {mj_model.nsite})")
    if not (np.isfinite(mass_scale) and mass_scale > 0):
        raise ValueError(f"mass_scale must be finite and > 0, got {mass_scale}")
    if mj_data is not None and mj_data.qpos.shape != (mj_model.nq,):
        raise ValueError(f"mj_data does not belong to mj_model (nq {mj_data.qpos.shape[0]} != {mj_model.nq})")

    # Forward kinematics at the lumping configuration, arm joints at qpos0.
    fk = mujoco.MjData(mj_model)
    if mj_data is not None:
        fk.qpos[:] = mj_data.qpos
        fk.mocap_pos[:] = mj_data.mocap_pos
        fk.mocap_quat[:] = mj_data.mocap_quat
    qadr = mj_model.jnt_qposadr[joint_ids]
    fk.qpos[qadr] = mj_model.qpos0[qadr]
    mujoco.mj_kinematics(mj_model, fk)

    # owner[b]: index into joint_ids of the nearest arm joint at or above body b, -1 for the world.
    arm_of_body = {int(mj_model.jnt_bodyid[j]): k for k, j in enumerate(joint_ids)}
    owner = np.full(mj_model.nbody, -1)
    for b in range(1, mj_model.nbody):  # MuJoCo orders parents before children
        owner[b] = arm_of_body.get(b, owner[mj_model.body_parentid[b]])

    model = pin.Model()
    model.name = "mujoco_arm"
    frames_w: list[pin.SE3] = []  # world pose of each joint frame at the fk configuration
    for k, j in enumerate(joint_ids):
        body = int(mj_model.jnt_bodyid[j])
        parent = int(owner[mj_model.body_parentid[body]])
        if parent >= k:
            raise ValueError(f"joint_ids must be ordered from base to tip; joint {j} comes before its parent")
        frame_w = pin.SE3(fk.xmat[body].reshape(3, 3).copy(), fk.xanchor[j].copy())
        parent_w = frames_w[parent] if parent >= 0 else pin.SE3.Identity()
        axis = np.asarray(mj_model.jnt_axis[j], dtype=float)
        axis = axis / np.linalg.norm(axis)
        # At q = qpos0 the pinocchio joint has turned by qpos0 from its placement: undo that.
        ref = pin.SE3(pin.AngleAxis(-float(mj_model.qpos0[qadr[k]]), axis).matrix(), np.zeros(3))
        name = mj_model.joint(j).name or f"joint{j}"
        jid = model.addJoint(parent + 1, _joint_model(axis), parent_w.actInv(frame_w) * ref, name)
        model.addJointFrame(jid)
        frames_w.append(frame_w)

    # Lump each body's inertia into its owner link, expressed in the owner's joint frame.
    lumped = [pin.Inertia.Zero() for _ in joint_ids]
    for b in range(1, mj_model.nbody):
        k = int(owner[b])
        if k < 0 or (mj_model.body_mass[b] == 0.0 and not mj_model.body_inertia[b].any()):
            continue
        rot_w = frames_w[k].rotation
        ri = rot_w.T @ fk.ximat[b].reshape(3, 3)
        lumped[k] += pin.Inertia(
            mass_scale * float(mj_model.body_mass[b]),
            rot_w.T @ (fk.xipos[b] - frames_w[k].translation),
            ri @ np.diag(mass_scale * mj_model.body_inertia[b]) @ ri.T,
        )
    for k, inertia in enumerate(lumped):
        model.appendBodyToJoint(k + 1, inertia, pin.SE3.Identity())

    site_body = int(mj_model.site_bodyid[site_id])
    k = int(owner[site_body])
    if k < 0:
        raise ValueError(f"site {site_id} ({mj_model.site(site_id).name!r}) does not hang on an arm link")
    site_w = pin.SE3(fk.site_xmat[site_id].reshape(3, 3).copy(), fk.site_xpos[site_id].copy())
    name = mj_model.site(site_id).name or f"site{site_id}"
    frame_id = model.addFrame(
        pin.Frame(name, k + 1, model.getFrameId(model.names[k + 1]), frames_w[k].actInv(site_w), pin.FrameType.OP_FRAME)
    )

    gravity_off = mj_model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_GRAVITY
    model.gravity = pin.Motion(np.zeros(3) if gravity_off else np.array(mj_model.opt.gravity), np.zeros(3))

    dof = mj_model.jnt_dofadr[joint_ids]
    return PinocchioArm(
        model,
        frame_id,
        armature=mj_model.dof_armature[dof],
        damping=mj_model.dof_damping[dof],
        frictionloss=mj_model.dof_frictionloss[dof],
    )
