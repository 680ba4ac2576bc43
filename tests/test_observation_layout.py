"""The named observation slices (``env.unwrapped.observation_layout``) tile each env's observation exactly,
and each names what it says, through ``gym.make`` for every id and gains mode."""

import gymnasium as gym
import numpy as np
import pytest

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.envs import ENVIRONMENTS
from impedance_gym.envs.action_space import GAINS_MODES
from impedance_gym.envs.observation_layout import ObservationLayout
from impedance_gym.envs.robosuite_env import WRENCH_SCALE

UNIT_MASS = "impedance_gym/UnitMass-v0"
UNIT_MASS_IDS = (UNIT_MASS, "impedance_gym/UnitMass-v1")  # one numpy body: no robot, space or model
ARM_BASE = ("position", "orientation", "linear_velocity", "angular_velocity", "wrench", "target_offset",
            "joint_position", "joint_velocity", "gains", "task")  # fmt: skip
WIPE_ENTRIES = {"table_offset": 3, "normal_force_error": 1, "nearest_marker": 3, "marker_centroid": 3,
                "wiped_fraction": 1, "time": 1}  # fmt: skip
PEG_ENTRIES = {"hole_offset": 3, "depth": 1, "tilt": 2, "yaw": 1, "time": 1}
TASK_ENTRIES = {
    "impedance_gym/Reach-v0": {"path_offset": 3, "path_velocity": 3, "time": 1},
    "impedance_gym/Door-v0": {"handle_offset": 3, "door_normal": 2, "hinge_angle": 1, "hinge_velocity": 1},
    "impedance_gym/Wipe-v0": WIPE_ENTRIES,
    "impedance_gym/Wipe-v1": WIPE_ENTRIES,  # relative to the nominal table top
    "impedance_gym/PegInHole-v0": PEG_ENTRIES,
    "impedance_gym/PegInHole-v1": PEG_ENTRIES,  # depth measured from the nominal top
    "impedance_gym/FeederInsert-v0": PEG_ENTRIES,  # the hole at its rest position (the feeder's motion is not observed)
    "impedance_gym/Polish-v0": WIPE_ENTRIES,  # Wipe-v1's
}
"""The task entries each spec's observation table lists, with their sizes."""
CASES = [
    pytest.param(row.id, gains, space, marks=() if (gains, space) == ("variable_kd", "cartesian") else pytest.mark.slow)
    for row in ENVIRONMENTS
    for gains in GAINS_MODES
    for space in (("cartesian", "joint") if row.id == "impedance_gym/Reach-v0" else ("cartesian",))
]


def tiles(layout: ObservationLayout, size: int) -> bool:
    stops = [s.start for s in layout.slices().values()] + [size]
    return stops[0] == 0 and all(s.stop == stops[i + 1] for i, s in enumerate(layout.slices().values()))


@pytest.mark.parametrize(("env_id", "gains", "space"), CASES)
def test_the_named_slices_tile_the_observation_and_name_what_they_say(env_id, gains, space):
    kwargs = {} if env_id in UNIT_MASS_IDS else {"space": space}
    env = gym.make(env_id, gains=gains, **kwargs)
    try:
        obs, info = env.reset(seed=0)
        obs, _, _, _, info = env.step(env.action_space.sample())
        base = env.unwrapped
        layout = base.observation_layout
        assert layout.size == obs.shape[0] == env.observation_space.shape[0]
        assert tiles(layout, obs.shape[0])
        parts = layout.split(obs)
        if env_id in UNIT_MASS_IDS:
            assert parts["position"][0] == np.float32(info["q"][0])
            assert parts["surface_estimate"][0] == np.float32(base.state["surface_estimate"])
            return
        assert layout.names == ARM_BASE
        np.testing.assert_allclose(parts["position"], info["ee_pos"], atol=1e-6)
        np.testing.assert_allclose(parts["wrench"] * WRENCH_SCALE, info["ee_wrench"], rtol=1e-5, atol=1e-4)
        n, d = base.arm.n, 6 if space == "cartesian" else base.arm.n
        assert parts["target_offset"].shape == (d,) and parts["gains"].shape == (3 * d,)
        assert parts["joint_position"].shape == parts["joint_velocity"].shape == ((n,) if space == "joint" else (0,))
        if space == "joint":
            np.testing.assert_allclose(parts["joint_position"], info["q"], atol=1e-6)
        task = base.task_observation_layout
        assert dict(task.entries) == TASK_ENTRIES[env_id]
        assert task.size == parts["task"].shape[0] and tiles(task, task.size)
    finally:
        env.close()


def test_the_door_latch_adds_its_entry():
    env = gym.make("impedance_gym/Door-v0", use_latch=True, gains="fixed")
    try:
        obs, _ = env.reset(seed=0)
        base = env.unwrapped
        task = base.task_observation_layout
        assert task.names[-1] == "latch_angle" and task.size == 8 == obs[base.observation_layout["task"]].shape[0]
    finally:
        env.close()


def test_a_bad_layout_and_a_missing_name_raise():
    with pytest.raises(ValueError, match=r"observation entry names must be unique, got \['a', 'a'\]"):
        ObservationLayout((("a", 1), ("a", 2)))
    with pytest.raises(ValueError, match="observation entry 'a' must have a size >= 0, got -1"):
        ObservationLayout((("a", -1),))
    layout = ObservationLayout((("a", 1), ("b", 2)))
    assert layout["b"] == slice(1, 3) and layout.size == 3
    with pytest.raises(KeyError, match=r"no observation entry 'c'; entries: \['a', 'b'\]"):
        layout["c"]
    with pytest.raises(ValueError, match=r"observation must have shape \(3,\), got \(2,\)"):
        layout.split(np.zeros(2))
