"""The Polish scene: robosuite's Wipe scene with its table on a vertical shaker (robosuite registers it by name).

:class:`ImpedancePolishScene` is robosuite's ``Wipe`` (the wiping tool, the trail of markers) whose table body
gets a vertical slide joint, ``table_shaker``: a very heavy body (:data:`SHAKER_MASS`) on an undamped spring
tuned to the drive frequency, its weight compensated (``gravcomp``). Started at reset on its discrete
trajectory (:func:`shaker_state`), it moves ``a sin(2 pi f t + phi)`` under MuJoCo's Euler integrator, and a
contact force of tens of N changes that by a negligible fraction (tested). The task that uses it, with its
spec, is :mod:`impedance_gym.envs.polish_v0`. Lengths in m, masses in kg.

Why a free oscillator and not a driven joint: it moves at every physics step with no Python in the loop and no
actuator command to update faster than the policy; its velocity is the physical one, so the contact's damping
sees the surface's motion.
"""

from __future__ import annotations

import math

from robosuite.environments.manipulation.wipe import Wipe

SHAKER_JOINT = "table_shaker"
SHAKER_MASS = 1.0e6
"""kg: heavy enough that the ripple force (a few N at the drive frequency, where the undamped spring resonates)
grows the motion by under 1e-3 of its amplitude over an episode (F t / (2 m w) < 1 nm for 5 N, 10 s, 15 Hz)."""


def shaker_stiffness(freq: float, dt: float, mass: float = SHAKER_MASS) -> float:
    """The spring (N/m) whose discrete oscillation under semi-implicit Euler at step ``dt`` (s) has exactly
    frequency ``freq`` (Hz): ``m (2 sin(w dt / 2) / dt)^2`` (the continuous ``m w^2`` would run 0.4 % fast at
    25 Hz)."""
    omega = 2.0 * math.pi * freq
    return mass * (2.0 * math.sin(0.5 * omega * dt) / dt) ** 2


def shaker_state(amplitude: float, freq: float, phase: float, time: float, dt: float) -> tuple[float, float]:
    """``(qpos, qvel)`` (m, m/s) that put the free shaker on its discrete trajectory ``a sin(w t_n + phi)`` at
    ``time`` (s): the position there and the velocity Euler carries into the next step,
    ``(x(t) - x(t - dt)) / dt``."""
    omega = 2.0 * math.pi * freq
    now = amplitude * math.sin(omega * time + phase)
    before = amplitude * math.sin(omega * (time - dt) + phase)
    return now, (now - before) / dt


class ImpedancePolishScene(Wipe):
    """robosuite's Wipe with the table on a vertical shaker (see the module docstring); the spring is set by the
    task (:func:`shaker_stiffness`) after the build, since the drive frequency is a task argument."""

    def _load_model(self) -> None:
        super()._load_model()
        import xml.etree.ElementTree as ET

        table = self.model.worldbody.find("./body[@name='table']")
        table.set("gravcomp", "1")
        # The inertial first (MuJoCo's order inside a body: inertial, joints, geoms); it replaces the geoms' mass.
        table.insert(0, ET.Element("inertial", pos="0 0 0", mass=f"{SHAKER_MASS:g}", diaginertia="1e5 1e5 1e5"))
        table.insert(
            1,
            ET.Element(
                "joint", name=SHAKER_JOINT, type="slide", axis="0 0 1", stiffness="0", damping="0",
                armature="0", frictionloss="0", limited="false",
            ),
        )  # fmt: skip
