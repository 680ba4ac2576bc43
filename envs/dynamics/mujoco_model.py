"""Model portion from the simulator itself: the seed's assumption (M^, C^, H^, G^) = (M, C, H, G)."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from ...control.terms import EndEffectorKinematics, ModelTerms

FRICTION_VELOCITY = 0.01
"""rad/s: scale of the tanh that smooths MuJoCo's dry joint friction (frictionloss) for cancellation."""


def smooth_dry_friction(frictionloss: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Smooth model of MuJoCo's dry friction, ``frictionloss * tanh(qd / FRICTION_VELOCITY)``, N·m."""
    return frictionloss * np.tanh(qd / FRICTION_VELOCITY)


class MujocoArmModel:
    """Arm dynamics and end-effector kinematics read from a live ``MjData``.

    Valid after the position and velocity stages (``mj_step1`` or ``mj_forward``)
    have run on ``data``: it reads ``qM``, ``qfrc_bias``, ``qfrc_passive`` and the
    site pose, so it costs no extra dynamics pass.

    Args:
        model, data: the compiled model and its live data.
        dof_ids: the arm's velocity indices, length n.
        site_id: the end-effector site.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, dof_ids: Sequence[int], site_id: int) -> None:
        self.model, self.data = model, data
        self.dof_ids = np.asarray(dof_ids, dtype=np.intp)
        self.site_id = int(site_id)
        self.body_id = int(model.site_bodyid[site_id])
        self.n = len(self.dof_ids)
        self.armature = model.dof_armature[self.dof_ids].copy()
        self.frictionloss = model.dof_frictionloss[self.dof_ids].copy()
        self._mass_full = np.zeros((model.nv, model.nv))
        self._jac = np.zeros((6, model.nv))  # rows: jacp then jacr, filled in place
        self._jac_dot = np.zeros((6, model.nv))
        ids = self.dof_ids
        contiguous = bool(len(ids)) and (np.diff(ids) == 1).all()
        # Slices are cheaper than index arrays at 500 Hz; robosuite's single arms have contiguous dofs.
        self._dofs = slice(int(ids[0]), int(ids[-1]) + 1) if contiguous else ids
        self._grid = (self._dofs, self._dofs) if contiguous else np.ix_(ids, ids)
        # Views and constants fetched once: MjData's attribute lookups cost as much as the arithmetic.
        self._jacp, self._jacr = self._jac[:3], self._jac[3:]
        self._jac_dotp, self._jac_dotr = self._jac_dot[:3], self._jac_dot[3:]
        self._qM, self._qvel = data.qM, data.qvel
        self._qfrc_bias, self._qfrc_passive = data.qfrc_bias, data.qfrc_passive
        self._site_xpos, self._site_xmat = data.site_xpos[self.site_id], data.site_xmat[self.site_id]
        self._friction_velocity = np.full(self.n, FRICTION_VELOCITY)  # an array: a float operand costs more

    def compute(self, q: np.ndarray, qd: np.ndarray) -> tuple[ModelTerms, EndEffectorKinematics]:
        """Model terms and kinematics at the data's current state.

        ``q`` and ``qd`` (shape (n,)) must be the data's own arm state; they are
        used only for the friction model.
        """
        m, d, dofs = self.model, self.data, self._dofs
        mujoco.mj_fullM(m, self._mass_full, self._qM)
        mass_matrix = self._mass_full[self._grid].copy()
        bias = self._qfrc_bias[dofs].copy()
        # H^ on the left of the equation of motion is minus MuJoCo's passive force (joint damping; fluid
        # forces too, if a model has them: make_robosuite_env turns them off), plus the smooth dry
        # friction of smooth_dry_friction.
        friction = self.frictionloss * np.tanh(qd / self._friction_velocity) - self._qfrc_passive[dofs]
        mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self.site_id)
        jacobian = self._jac[:, dofs].copy()
        position = self._site_xpos.copy()
        mujoco.mj_jacDot(m, d, self._jac_dotp, self._jac_dotr, position, self.body_id)
        jacobian_dot_qd = self._jac_dot.dot(self._qvel)
        rotation = self._site_xmat.reshape(3, 3).copy()
        return (
            ModelTerms(mass_matrix, bias, friction),
            EndEffectorKinematics(position, rotation, jacobian, jacobian_dot_qd),
        )


class PerturbedArmModel:
    """A deliberately wrong model, for studying what happens when the seed's assumption fails.

    Links' masses and inertias are scaled by ``mass_scale`` (so the rigid-body
    mass matrix and the Coriolis and gravity torques scale with it; rotor
    armature does not), and joint friction and damping can be left unmodelled.

    Args:
        base: any arm model with ``compute(q, qd)`` and an ``armature`` (n,) attribute.
        mass_scale: factor on link masses and inertias, > 0.
        model_friction: False drops H^ (friction and damping) from the model.
    """

    def __init__(self, base: MujocoArmModel, mass_scale: float = 1.0, model_friction: bool = True) -> None:
        if not (np.isfinite(mass_scale) and mass_scale > 0):
            raise ValueError(f"mass_scale must be a positive finite number, got {mass_scale!r}")
        self.base, self.mass_scale, self.model_friction = base, float(mass_scale), bool(model_friction)
        self.n, self.armature = base.n, base.armature

    def compute(self, q: np.ndarray, qd: np.ndarray) -> tuple[ModelTerms, EndEffectorKinematics]:
        """Model terms (perturbed) and kinematics (exact) at (q, qd)."""
        terms, kinematics = self.base.compute(q, qd)
        rotor = np.diag(self.armature)
        mass_matrix = self.mass_scale * (terms.mass_matrix - rotor) + rotor
        friction = terms.friction if self.model_friction else np.zeros_like(terms.friction)
        return ModelTerms(mass_matrix, self.mass_scale * terms.bias, friction), kinematics
