"""The Polish scene: robosuite's Wipe scene with its table on a vertical shaker (robosuite registers it by name).

:class:`ImpedancePolishScene` is robosuite's ``Wipe`` (the wiping tool, the trail of markers) whose table body
is made a 10^6 kg body on a vertical slide joint, ``table_shaker_z``, its weight compensated
(:func:`~.vibration.add_slide_shaker` with ``inertia="body"``). The task tunes its spring to the drive frequency
and starts it at reset with a :class:`~.vibration.Shaker`: it then moves ``a sin(2 pi f t + phi)`` exactly under
MuJoCo's Euler integrator, and a contact force of tens of N changes that by a negligible fraction (tested). The
task that uses it, with its spec, is :mod:`impedance_gym.envs.polish_v0`.

Why a free oscillator and not a driven joint: it moves at every physics step with no Python in the loop and no
actuator command to update faster than the policy; its velocity is the physical one, so the contact's damping
sees the surface's motion.
"""

from __future__ import annotations

from robosuite.environments.manipulation.wipe import Wipe

from .vibration import add_slide_shaker

SHAKER_PREFIX = "table_shaker"
SHAKER_AXES = ("z",)


class ImpedancePolishScene(Wipe):
    """robosuite's Wipe with the table on a vertical shaker (see the module docstring); the spring is set by the
    task's :class:`~.vibration.Shaker` after the build, since the drive frequency is a task argument."""

    @property
    def shaker_joint_names(self) -> list[str]:
        return [f"{SHAKER_PREFIX}_{axis}" for axis in SHAKER_AXES]

    def _load_model(self) -> None:
        super()._load_model()
        table = self.model.worldbody.find("./body[@name='table']")
        add_slide_shaker(table, SHAKER_PREFIX, SHAKER_AXES, inertia="body")


__all__ = ["SHAKER_AXES", "SHAKER_PREFIX", "ImpedancePolishScene"]
