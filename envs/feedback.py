"""External-wrench feedback (the seed's tau_ext^): wrist F/T sensor, the simulator's truth, or none.

Every source returns the wrench the robot exerts *on the environment*, at the
end-effector point, in the world frame: [force (N); torque (N·m)], shape (6,).
Contact forces are only known after a physics step has solved them, so both the
sensor and ``ideal`` read the previous physics step (one substep, 2 ms, stale).
"""

from __future__ import annotations

import collections
import dataclasses

import mujoco
import numba
import numpy as np

from ..control.so3 import cross3


@dataclasses.dataclass(frozen=True)
class SensorRealism:
    """Imperfections of the wrist F/T sensor, applied to its raw reading in the sensor frame.

    Attributes:
        noise_std: white-noise standard deviation per axis, [N]*3 + [N·m]*3 (scalar broadcasts).
        bias: constant offset per axis, same units (scalar broadcasts).
        cutoff_hz: first-order low-pass cut-off frequency, Hz; None disables the filter.
        delay_steps: transport delay in physics steps (>= 0).
    """

    noise_std: float | tuple[float, ...] = 0.0
    bias: float | tuple[float, ...] = 0.0
    cutoff_hz: float | None = None
    delay_steps: int = 0

    def __post_init__(self) -> None:
        for name in ("noise_std", "bias"):
            value = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (6,))
            if not np.isfinite(value).all():
                raise ValueError(f"{name} must be finite")
        if (np.asarray(self.noise_std) < 0).any():
            raise ValueError("noise_std must be non-negative")
        if self.cutoff_hz is not None and not (np.isfinite(self.cutoff_hz) and self.cutoff_hz > 0):
            raise ValueError(f"cutoff_hz must be positive or None, got {self.cutoff_hz!r}")
        if int(self.delay_steps) != self.delay_steps or self.delay_steps < 0:
            raise ValueError(f"delay_steps must be a non-negative integer, got {self.delay_steps!r}")


def subtree_body_ids(model: mujoco.MjModel, root_body: int) -> np.ndarray:
    """Ids of ``root_body`` and every body below it."""
    ids = [root_body]
    for body in range(root_body + 1, model.nbody):
        if model.body_parentid[body] in ids:
            ids.append(body)
    return np.asarray(ids, dtype=np.intp)


class NoFeedback:
    """``ext_force_source="none"``: tau_ext^ = 0, so inertia shaping (M* != Lambda) is impossible."""

    def reset(self) -> None:
        """Nothing to reset."""

    def measure(self, ee_position: np.ndarray) -> np.ndarray:
        """Zero wrench, shape (6,)."""
        return np.zeros(6)


class IdealFeedback:
    """``ext_force_source="ideal"``: the simulator's exact external wrench on the tool bodies.

    Sums MuJoCo's ``cfrc_ext`` (contacts and applied forces) over the bodies
    beyond the wrist sensor, with no noise, no tool loads and no sensor frame.

    Args:
        model, data: the simulation.
        tool_body_ids: bodies whose external forces count (those beyond the sensor).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, tool_body_ids: np.ndarray) -> None:
        self.data, self.tool_body_ids = data, np.asarray(tool_body_ids, dtype=np.intp)
        roots = set(model.body_rootid[self.tool_body_ids].tolist())
        if len(roots) != 1:
            raise ValueError("tool bodies must belong to one kinematic tree")
        self.root = roots.pop()

    def reset(self) -> None:
        """Nothing to reset."""

    def measure(self, ee_position: np.ndarray) -> np.ndarray:
        """Wrench the robot exerts on the environment at ``ee_position`` (3,), world frame, shape (6,)."""
        # cfrc_ext rows are [torque; force] about subtree_com[root], acting on the robot.
        total = self.data.cfrc_ext[self.tool_body_ids].sum(axis=0)
        force_on_robot = total[3:]
        torque_on_robot = total[:3] + cross3(self.data.subtree_com[self.root] - ee_position, force_on_robot)
        return -np.concatenate((force_on_robot, torque_on_robot))


class ForceTorqueSensorFeedback:
    """``ext_force_source="ft_sensor"``: the wrist F/T sensor with the tool's own loads removed.

    The sensor measures the wrench its parent exerts on the tool below it,
    which includes the tool's weight (robosuite #739) and, when the arm moves,
    its inertial load. Both are removed with the tool's rigid-body model
    (mass, centre of mass, inertia) and the sensor body's acceleration at the
    same instant (an IMU at the sensor, as wrist sensors on hardware use).
    What remains is the contact wrench, transported to the end-effector point.

    Args:
        model, data: the simulation.
        force_sensor_id, torque_sensor_id: the sensor ids (same site).
        realism: noise, bias, filter and delay.
        rng: generator for the noise.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        force_sensor_id: int,
        torque_sensor_id: int,
        realism: SensorRealism | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.model, self.data = model, data
        self.site_id = int(model.sensor_objid[force_sensor_id])
        if int(model.sensor_objid[torque_sensor_id]) != self.site_id:
            raise ValueError("force and torque sensors must share one site")
        self.body_id = int(model.site_bodyid[self.site_id])
        self.tool_body_ids = subtree_body_ids(model, self.body_id)
        self._force_adr = slice(model.sensor_adr[force_sensor_id], model.sensor_adr[force_sensor_id] + 3)
        self._torque_adr = slice(model.sensor_adr[torque_sensor_id], model.sensor_adr[torque_sensor_id] + 3)
        self.realism = realism or SensorRealism()
        self.rng = rng or np.random.default_rng()
        self._noise_std = np.broadcast_to(np.asarray(self.realism.noise_std, float), (6,)).copy()
        self._bias = np.broadcast_to(np.asarray(self.realism.bias, float), (6,)).copy()
        dt = model.opt.timestep
        self._alpha = 1.0 if self.realism.cutoff_hz is None else 1.0 - np.exp(-2 * np.pi * self.realism.cutoff_hz * dt)
        self._noisy, self._biased = bool(self._noise_std.any()), bool(self._bias.any())
        self._acc = np.zeros(6)
        self._vel = np.zeros(6)
        self.tool_mass = float(model.body_subtreemass[self.body_id])
        self._compute_tool_inertia()
        # Views read at every physics step, fetched once (MjData buffers stay put).
        self._sensordata = data.sensordata
        self._site_rotation, self._site_position = data.site_xmat[self.site_id], data.site_xpos[self.site_id]
        self._body_rotation, self._body_position = data.xmat[self.body_id], data.xpos[self.body_id]
        # Without imperfections the reading is the sensor data itself, read in one index.
        self._plain = not (self._noisy or self._biased or self._alpha < 1.0 or self.realism.delay_steps)
        force_adr, torque_adr = self._force_adr, self._torque_adr
        contiguous = torque_adr.start == force_adr.stop
        self._reading_adr = slice(force_adr.start, torque_adr.stop) if contiguous else np.r_[force_adr, torque_adr]
        self.reset()

    def _compute_tool_inertia(self) -> None:
        """Tool centre of mass and inertia about it, in the sensor body's frame, at the model's reference pose.

        A fresh MjData at ``qpos0``, not the live state: the tool's finger joints make these depend on the
        pose, and the live state at construction is whatever robosuite's first reset drew, which differed
        between processes (and so did every rollout with F/T feedback, from its first physics step).
        """
        m = self.model
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        rotation_body = d.xmat[self.body_id].reshape(3, 3)
        com = d.subtree_com[self.body_id]
        inertia = np.zeros((3, 3))
        for body in self.tool_body_ids:
            rotation = d.ximat[body].reshape(3, 3)
            offset = d.xipos[body] - com
            inertia += rotation @ np.diag(m.body_inertia[body]) @ rotation.T
            inertia += m.body_mass[body] * (offset @ offset * np.eye(3) - np.outer(offset, offset))
        self.tool_com_local = rotation_body.T @ (com - d.xpos[self.body_id])
        self.tool_inertia_local = rotation_body.T @ inertia @ rotation_body

    def reset(self) -> None:
        """Clear the filter state and the delay line."""
        self._filtered: np.ndarray | None = None
        self._delay_line: collections.deque[np.ndarray] = collections.deque(maxlen=self.realism.delay_steps + 1)

    def raw_reading(self) -> np.ndarray:
        """The sensor's reading after noise, bias, filter and delay: [f; t] in the sensor frame, shape (6,)."""
        sensordata = self.data.sensordata
        reading = np.concatenate((sensordata[self._force_adr], sensordata[self._torque_adr]))
        if self._noisy:
            reading += self.rng.normal(0.0, self._noise_std)
        if self._biased:
            reading += self._bias
        if self._alpha < 1.0:
            self._filtered = (
                reading if self._filtered is None else self._filtered + self._alpha * (reading - self._filtered)
            )
            reading = self._filtered
        if self.realism.delay_steps:
            self._delay_line.append(reading)
            reading = self._delay_line[0]
        return reading

    def measure(self, ee_position: np.ndarray) -> np.ndarray:
        """Compensated wrench the robot exerts on the environment at ``ee_position`` (3,), world, shape (6,)."""
        m, d = self.model, self.data
        reading = self._sensordata[self._reading_adr] if self._plain else self.raw_reading()
        mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_XBODY, self.body_id, self._acc, 0)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, self.body_id, self._vel, 0)
        wrench = np.empty(6)
        _compensate(
            reading, self._site_rotation, self._body_rotation, self._acc, self._vel, self.tool_com_local,
            self.tool_inertia_local, self.tool_mass, self._body_position, self._site_position, ee_position, wrench,
        )  # fmt: skip
        return wrench


@numba.njit(cache=True)
def _compensate(
    reading, site_rotation, body_rotation, acc, vel, com_local, inertia_local, mass,
    body_position, sensor_position, ee_position, out,
):  # fmt: skip
    """The tool-load compensation of :meth:`ForceTorqueSensorFeedback.measure`, compiled (it runs at 500 Hz).

    Args: the reading [f; t] in the site frame (6,); the site's and the sensor body's rotation,
    row-major (9,); the body's ``mj_objectAcceleration`` [alpha; a_origin - g] and
    ``mj_objectVelocity`` [omega; v] (6,), world frame; the tool's centre of mass (3,) and inertia
    about it (3, 3) in the body frame, its mass; the body origin, sensor site and end-effector
    positions (3,), world. Writes the wrench the robot exerts on the environment at the end-effector
    point, world frame, into ``out`` (6,).
    """
    site, rotation = site_rotation, body_rotation
    # MuJoCo's force/torque sensor reads the wrench the parent exerts on the tool, in the site frame.
    force_on_tool, torque_on_tool = _rotate(site, reading[:3]), _rotate(site, reading[3:])
    alpha, accel_origin, omega = acc[:3], acc[3:], vel[:3]  # accel_origin includes -gravity
    com_offset = _rotate(rotation, com_local)
    accel_com = accel_origin + _cross(alpha, com_offset) + _cross(omega, _cross(omega, com_offset))
    # Euler's equation in the body frame, where the tool inertia is constant.
    alpha_body, omega_body = _rotate_back(rotation, alpha), _rotate_back(rotation, omega)
    inertia = inertia_local.reshape(9)
    momentum_rate = _rotate(inertia, alpha_body) + _cross(omega_body, _rotate(inertia, omega_body))
    tool_force = mass * accel_com
    tool_torque = _cross(body_position + com_offset - sensor_position, tool_force) + _rotate(rotation, momentum_rate)
    force = force_on_tool - tool_force
    torque = torque_on_tool - tool_torque + _cross(sensor_position - ee_position, force)
    out[:3] = force
    out[3:] = torque


# 3-vector helpers of _compensate; 3x3 matrices as 9 row-major floats.
@numba.njit(cache=True, inline="always")
def _rotate(r, v):
    """``R v``."""
    out = np.empty(3)
    out[0] = r[0] * v[0] + r[1] * v[1] + r[2] * v[2]
    out[1] = r[3] * v[0] + r[4] * v[1] + r[5] * v[2]
    out[2] = r[6] * v[0] + r[7] * v[1] + r[8] * v[2]
    return out


@numba.njit(cache=True, inline="always")
def _rotate_back(r, v):
    """``R^T v``."""
    out = np.empty(3)
    out[0] = r[0] * v[0] + r[3] * v[1] + r[6] * v[2]
    out[1] = r[1] * v[0] + r[4] * v[1] + r[7] * v[2]
    out[2] = r[2] * v[0] + r[5] * v[1] + r[8] * v[2]
    return out


@numba.njit(cache=True, inline="always")
def _cross(a, b):
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out
