"""envs/scenes/wipe_markers.py: the compiled copies of robosuite's Wipe._get_active_markers and check_contact take
robosuite's decisions exactly (same markers, same order), through gym.make("impedance_gym/Wipe-v0")."""

import gymnasium as gym
import numpy as np
import pytest
from robosuite.environments.manipulation.wipe import Wipe

import impedance_gym  # noqa: F401


@pytest.fixture(scope="module")
def wipe():
    env = gym.make("impedance_gym/Wipe-v0", gains="fixed")
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape)
    action[2] = -1.0  # press the tool onto the table: contacts
    for _ in range(25):  # in steady contact from about step 18
        env.step(action)
    yield env.unwrapped.sim_env
    env.close()


def test_it_is_installed_on_the_wipe_envs(wipe):
    assert "_get_active_markers" in vars(wipe) and "check_contact" in vars(wipe)


def test_active_markers_equal_robosuite_for_tool_poses_around_the_markers(wipe):
    data = wipe.sim.data._data
    assert data.ncon > 0
    corners = wipe.robots[0].gripper["right"].important_geoms["corners"]
    ids = [wipe.sim.model.geom_name2id(name) for name in corners]
    markers = [data.xpos[wipe.sim.model.body_name2id(m.root_body)].copy() for m in wipe.model.mujoco_arena.markers]
    saved = data.geom_xpos[ids].copy()
    rng = np.random.default_rng(0)
    nonempty = 0
    try:
        for _ in range(300):
            centre = markers[rng.integers(len(markers))] + np.r_[rng.uniform(-0.05, 0.05, 2), 0.0]
            centre[2] -= rng.uniform(-0.005, 0.025)  # the plane below the markers by -0.5 to 2.5 cm: both sides of 2 cm
            yaw, tilt = rng.uniform(0, np.pi), rng.normal(0, 0.05, 2)
            u = np.array([np.cos(yaw), np.sin(yaw), tilt[0]])
            w = np.array([-np.sin(yaw), np.cos(yaw), tilt[1]])
            # robosuite's corner order: 1-2 one side, 4-2 the other (a 12 cm x 5 cm tool)
            c2 = centre - 0.06 * u - 0.025 * w
            data.geom_xpos[ids] = [c2 + 0.12 * u, c2, c2 + 0.12 * u + 0.05 * w, c2 + 0.05 * w]
            fast = wipe._get_active_markers(corners)
            stock = Wipe._get_active_markers(wipe, corners)
            assert fast == stock
            nonempty += bool(stock)
    finally:
        data.geom_xpos[ids] = saved
    assert nonempty > 50  # the comparison covered wiping poses, not only empty ones


def test_check_contact_equals_robosuite(wipe):
    robot_model = wipe.robots[0].robot_model
    data = wipe.sim.data._data
    assert wipe.check_contact(robot_model) == Wipe.check_contact(wipe, robot_model)
    robot_geom = wipe.sim.model.geom_name2id(robot_model.contact_geoms[0])
    for field in ("geom1", "geom2"):
        geoms = getattr(data.contact, field)  # a view of MjData's contacts
        saved = int(geoms[0])
        try:
            geoms[0] = robot_geom  # a contact of the arm
            assert wipe.check_contact(robot_model) and Wipe.check_contact(wipe, robot_model)
        finally:
            geoms[0] = saved
        assert int(getattr(data.contact, field)[0]) == saved
    gripper = wipe.robots[0].gripper["right"]
    assert wipe.check_contact(gripper) == Wipe.check_contact(wipe, gripper)
