"""The FeederInsert scene: PegInHole's peg and fixture, the fixture on a vibratory feeder (slide joints in x, y).

:class:`ImpedanceFeederScene` is :class:`~.peg_in_hole.ImpedancePegInHoleScene` with the fixture on two heavy
slide joints (:func:`~.vibration.add_slide_shaker`, driven by a :class:`~.vibration.Shaker` the task builds),
its contact with the table excluded (it slides over it), and a per-physics-step callback that the task sets
(``physics_step_callback``), called in robosuite's ``_pre_action`` after the arm's law has run (the state of
the physics step about to be integrated; ``mj_step1`` has run). The task that uses it is
:mod:`impedance_gym.envs.feeder_insert_v0`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from typing import Any

from .peg_in_hole import ImpedancePegInHoleScene
from .vibration import add_slide_shaker

FEEDER_JOINT_PREFIX = "feeder"
FEEDER_AXES = ("x", "y")


class ImpedanceFeederScene(ImpedancePegInHoleScene):
    """PegInHole's scene with the fixture on a vibratory feeder; see the module docstring.

    ``physics_step_callback``: None, or a function of no arguments called once per physics step.
    """

    def __init__(self, robots, **kwargs: Any) -> None:
        self.physics_step_callback: Callable[[], None] | None = None
        super().__init__(robots, **kwargs)

    @property
    def feeder_joint_names(self) -> list[str]:
        return [f"{FEEDER_JOINT_PREFIX}_{axis}" for axis in FEEDER_AXES]

    def _fixture_xml(self) -> ET.Element:
        body = super()._fixture_xml()
        add_slide_shaker(body, FEEDER_JOINT_PREFIX, FEEDER_AXES)
        return body

    def _load_model(self) -> None:
        super()._load_model()
        ET.SubElement(self.model.contact, "exclude", body1="fixture", body2="table")

    def _pre_action(self, action, policy_step: bool = False) -> None:
        super()._pre_action(action, policy_step)
        if self.physics_step_callback is not None:
            self.physics_step_callback()

    # This _pre_action is robosuite's, then the callback: the lite loop (robosuite_adapter.policy_step) may run it.
    callback_pre_action = _pre_action


__all__ = ["FEEDER_AXES", "FEEDER_JOINT_PREFIX", "ImpedanceFeederScene"]
