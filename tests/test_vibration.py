"""scenes/vibration.py: a heavy undamped slide oscillator is an exact sampled sinusoid, on any body (pure MuJoCo)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from impedance_gym.control.exceptions import ImpedanceGymError, InvalidTaskArgumentError
from impedance_gym.envs.scenes.vibration import SHAKER_INERTIA, Shaker, add_slide_shaker


def model_with_shaker(axes=("x", "y"), integrator: str = "Euler", inertia: str = "armature") -> mujoco.MjModel:
    root = ET.fromstring(f'<mujoco><option timestep="0.002" integrator="{integrator}"/><worldbody/></mujoco>')
    body = ET.SubElement(root.find("worldbody"), "body", name="plate", pos="0 0 1")
    ET.SubElement(body, "geom", type="box", size="0.1 0.1 0.01", mass="2")
    add_slide_shaker(body, "drive", axes, inertia=inertia)
    return mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))


@pytest.mark.parametrize(
    ("axes", "inertia", "dof_inertia"),
    [(("x", "y"), "armature", SHAKER_INERTIA + 2.0), (("z",), "armature", SHAKER_INERTIA + 2.0),
     (("z",), "body", SHAKER_INERTIA)],
)  # fmt: skip
def test_the_joints_sample_the_sinusoid_exactly_at_every_physics_step(axes, inertia, dof_inertia) -> None:
    # along z the body's weight is carried by the gravcomp add_slide_shaker sets (10^7 N with inertia="body")
    model = model_with_shaker(axes, inertia=inertia)
    shaker = Shaker(model, [f"drive_{axis}" for axis in axes], 20.0)
    data = mujoco.MjData(model)
    amplitude = np.array([0.001, -0.0005])[: len(axes)]
    shaker.start(data, amplitude, 0.7)
    mujoco.mj_forward(model, data)
    worst = 0.0
    for _ in range(2000):  # 4 s, 80 periods
        mujoco.mj_step(model, data)
        worst = max(worst, float(np.max(np.abs(shaker.position(data) - shaker.expected(data.time)))))
    assert worst < 1e-12  # the recurrence's exact solution: rounding only
    assert np.allclose(shaker.inertia, dof_inertia)


def test_a_steady_push_moves_the_drive_by_force_over_stiffness() -> None:
    model = model_with_shaker(("x",))
    shaker = Shaker(model, ["drive_x"], 15.0)
    data = mujoco.MjData(model)
    shaker.start(data, [0.0], 0.0)
    data.xfrc_applied[1, 0] = 100.0
    positions = []
    for _ in range(500):
        mujoco.mj_step(model, data)
        positions.append(shaker.position(data)[0])
    # Undamped, from rest: it swings between 0 and 2 F / k (2.3e-8 m for 100 N), within 1 %: the Euler step's
    # invariant is an ellipse a half step off the state it starts from.
    swing = 2.0 * 100.0 / shaker.stiffness[0]
    assert min(positions) > -0.01 * swing and 0.99 * swing < max(positions) < 1.01 * swing


def test_bad_arguments_are_typed_errors() -> None:
    with pytest.raises(InvalidTaskArgumentError, match="freq"):
        Shaker(model_with_shaker(), ["drive_x"], 250.0)  # the physics step's Nyquist rate
    with pytest.raises(InvalidTaskArgumentError, match="Euler"):
        Shaker(model_with_shaker(integrator="RK4"), ["drive_x"], 15.0)
    with pytest.raises(InvalidTaskArgumentError, match="no joint") as raised:
        Shaker(model_with_shaker(), ["nope"], 15.0)
    assert isinstance(raised.value, ImpedanceGymError) and isinstance(raised.value, ValueError)
    with pytest.raises(InvalidTaskArgumentError, match="axes"):
        add_slide_shaker(ET.Element("body"), "drive", ("w",))
    body = ET.Element("body")
    with pytest.raises(InvalidTaskArgumentError, match="inertia"):
        add_slide_shaker(body, "drive", ("z",), inertia="geoms")
    assert len(body) == 0 and "gravcomp" not in body.attrib  # nothing half-changed
    assert math.isfinite(Shaker(model_with_shaker(), ["drive_x", "drive_y"], 15.0).omega)
