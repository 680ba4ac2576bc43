"""A body that vibrates sinusoidally, exactly, at every physics step: a heavy undamped oscillator on slide joints.

Any body can be made to shake along one or more axes with no per-step code: :func:`add_slide_shaker` gives
it slide joints whose rotor inertia (MuJoCo ``armature``) is :data:`SHAKER_INERTIA` (10^6 kg) and whose
spring :class:`Shaker` tunes so that MuJoCo's semi-implicit Euler step (``mj_step``'s default integrator)
makes the joint's position at the physics steps an *exact* sampled sinusoid,
``q_n = a sin(w n dt + phi)``: with ``k = m (2 / dt)^2 sin^2(w dt / 2)`` the recurrence
``q_{n+1} - 2 q_n + q_{n-1} = -(k / m) dt^2 q_n`` has that solution, and :meth:`Shaker.start` sets the
initial ``qpos`` and ``qvel`` on it. A contact force F on the body changes its acceleration by
``F / 10^6`` m/s², so the motion is the sinusoid whatever touches it, within ``F t / (2 m w)`` (a force at
the drive's own frequency pumps it at resonance: 0.3 µm for 30 N over 2 s at 15 Hz, 1e-3 of a 0.6 mm
amplitude; tested): a drive of unlimited power, as a vibratory feeder's or a shaker table's is for a
robot's contact forces. Nothing in the arm's physics loop changes, so the
compiled step loop still runs.

Lateral axes need nothing more; a vertical axis also needs the body's weight carried: :func:`add_slide_shaker`
sets ``gravcomp="1"`` on a body it shakes along z (the weight of the body's own sub-bodies is not carried).

The drive's inertia sits either in the joints' ``armature`` (the default: the body keeps its own mass) or, with
``inertia="body"``, in the body itself, an ``<inertial>`` of :data:`SHAKER_INERTIA` replacing its geoms' mass
(Polish-v0's table, :mod:`.polish`, built that way first). On slides alone the two differ only by the body's own
mass, which adds to the armature's 10^6 kg and is replaced by the inertial's; :class:`Shaker` tunes to either.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence

import mujoco
import numpy as np

from ...control.exceptions import InvalidTaskArgumentError

SHAKER_INERTIA = 1.0e6
"""kg (slide joints' ``armature``): the drive's inertia; contact forces of 100 N move it by 1e-4 m/s²."""
AXES = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}
BODY_ROTATIONAL_INERTIA = "1e5 1e5 1e5"
"""kg m² (``inertia="body"``'s ``diaginertia``): only seen if the body can also rotate, which slides alone do not."""


def add_slide_shaker(
    body: ET.Element, prefix: str, axes: Sequence[str] = ("x", "y"), *, inertia: str = "armature"
) -> list[str]:
    """Give ``body`` one slide joint per axis (world-aligned in the body's frame), heavy and springless until a
    :class:`Shaker` tunes them. The joints come first among the body's children (MJCF wants joints before
    sub-bodies only by convention; MuJoCo accepts either), after the ``<inertial>`` with ``inertia="body"``.

    Args:
        body: the MJCF ``<body>`` element, changed in place.
        prefix: the joints' name prefix.
        axes: among ``"x"``, ``"y"``, ``"z"``; with ``"z"`` the body gets ``gravcomp="1"``.
        inertia: ``"armature"``: the joints' armature is :data:`SHAKER_INERTIA` (kg); ``"body"``: the body's mass
            is, an ``<inertial>`` that replaces its geoms' mass, and the armature is 0.

    Returns:
        The joints' names, ``f"{prefix}_{axis}"``, in ``axes`` order.

    Raises:
        InvalidTaskArgumentError: an unknown axis or ``inertia``; ``body`` is then unchanged.
    """
    for axis in axes:
        if axis not in AXES:
            raise InvalidTaskArgumentError(f"shaker axes must be among {sorted(AXES)}, got {axis!r}")
    if inertia not in ("armature", "body"):
        raise InvalidTaskArgumentError(f"shaker inertia must be 'armature' or 'body', got {inertia!r}")
    armature, first = f"{SHAKER_INERTIA:g}", 0
    if inertia == "body":
        # MuJoCo's order inside a body: inertial, joints, geoms.
        inertial = ET.Element("inertial", pos="0 0 0", mass=f"{SHAKER_INERTIA:g}", diaginertia=BODY_ROTATIONAL_INERTIA)
        body.insert(0, inertial)
        armature, first = "0", 1
    if "z" in axes:
        body.set("gravcomp", "1")
    names = []
    for k, axis in enumerate(axes):
        name = f"{prefix}_{axis}"
        joint = ET.Element("joint", name=name, type="slide", axis=AXES[axis], armature=armature,
                           damping="0", stiffness="0", limited="false", frictionloss="0")  # fmt: skip
        body.insert(first + k, joint)
        names.append(name)
    return names


class Shaker:
    """Drives the slide joints :func:`add_slide_shaker` made as an exact sampled sinusoid (see the module docstring).

    Args:
        model: the compiled model (its joints' stiffness is set here).
        joint_names: the slide joints.
        freq: vibration frequency, Hz, below the Nyquist rate of the physics step ``1 / (2 dt)``.

    Raises:
        InvalidTaskArgumentError: a frequency that is not positive or not below ``1 / (2 dt)``.
    """

    def __init__(self, model: mujoco.MjModel, joint_names: Sequence[str], freq: float) -> None:
        self.dt = float(model.opt.timestep)
        if not (math.isfinite(freq) and 0.0 < freq < 0.5 / self.dt):
            raise InvalidTaskArgumentError(f"freq must be in (0, {0.5 / self.dt:g}) Hz, got {freq!r}")
        if model.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
            raise InvalidTaskArgumentError("Shaker's exact sinusoid needs MuJoCo's Euler integrator")
        self.freq = float(freq)
        self.omega = 2.0 * math.pi * self.freq
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in joint_names]
        if min(ids) < 0:
            raise InvalidTaskArgumentError(f"no joint named one of {list(joint_names)}")
        self.joint_ids = np.array(ids)
        self.qpos_ids = model.jnt_qposadr[self.joint_ids]
        self.dof_ids = model.jnt_dofadr[self.joint_ids]
        # The DOF's inertia: armature plus the mass the slide carries (diag of M at any pose for a slide).
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        full = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, full, data.qM)
        self.inertia = full[self.dof_ids, self.dof_ids].copy()
        self.stiffness = self.inertia * (2.0 / self.dt * math.sin(self.omega * self.dt / 2.0)) ** 2
        model.jnt_stiffness[self.joint_ids] = self.stiffness
        model.qpos_spring[self.qpos_ids] = 0.0
        model.dof_damping[self.dof_ids] = 0.0
        self.amplitude = np.zeros(len(ids))
        self.phase = 0.0
        self.start_time = 0.0

    def start(self, data: mujoco.MjData, amplitude: Sequence[float] | np.ndarray, phase: float) -> None:
        """Set the joints on ``q_j(t) = amplitude_j sin(w (t - t0) + phase)`` from the data's time t0 (m, rad).

        Sets ``qpos`` and ``qvel`` (the velocity the next Euler step needs to land on the sinusoid);
        call ``mj_forward`` afterwards as after any state change.
        """
        self.amplitude = np.asarray(amplitude, dtype=float).copy()
        self.phase = float(phase)
        self.start_time = float(data.time)
        q0 = self.amplitude * math.sin(self.phase)
        q1 = self.amplitude * math.sin(self.omega * self.dt + self.phase)
        data.qpos[self.qpos_ids] = q0
        # Euler: v1 = v0 + dt (-k/m q0), q1 = q0 + dt v1  =>  v0 = (q1 - q0) / dt + dt (k/m) q0.
        data.qvel[self.dof_ids] = (q1 - q0) / self.dt + self.dt * (self.stiffness / self.inertia) * q0

    def expected(self, time: float) -> np.ndarray:
        """The sinusoid at ``time`` (s): what the joints hold at each physics step, (k,) m."""
        return self.amplitude * math.sin(self.omega * (time - self.start_time) + self.phase)

    def position(self, data: mujoco.MjData) -> np.ndarray:
        """The joints' positions now, (k,) m."""
        return data.qpos[self.qpos_ids].copy()

    def velocity(self, data: mujoco.MjData) -> np.ndarray:
        """The joints' velocities now, (k,) m/s (Euler's, one half step off the sinusoid's derivative)."""
        return data.qvel[self.dof_ids].copy()


__all__ = ["BODY_ROTATIONAL_INERTIA", "SHAKER_INERTIA", "Shaker", "add_slide_shaker"]
