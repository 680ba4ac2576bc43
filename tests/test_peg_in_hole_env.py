"""PegInHole-v0: checkers, scene geometry (clearance, chamfer, start pose), the peg as part of the sensed tool,
wall stiffness, reward terms, time limit, seeding, arguments, a scripted insertion, a second arm."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.envs.peg_in_hole_v0 import SUCCESS_DEPTH, TASK_OBS_DIM, PegInHoleEnv
from impedance_gym.envs.scenes.peg_in_hole import FIXTURE_HEIGHT, PEG_MASS, PEG_WIDTH, START_HEIGHT, TABLE_TOP
from impedance_gym.policies.scripted import PegAlignAndDescend

ENV_ID = "impedance_gym/PegInHole-v0"
TERMS = {"approach", "descent", "insertion", "success", "excess_force"}
COMPLIANT = {"K": [150.0, 150.0, 600.0] + [300.0] * 3}  # compliant sideways, stiff in rotation
STIFF = {"K": [5000.0] * 3 + [300.0] * 3}


@pytest.fixture(scope="module")
def env():
    """The registered env with its defaults (variable_kd, Panda, F/T feedback)."""
    environment = gym.make(ENV_ID)
    yield environment
    environment.close()


@pytest.fixture(scope="module")
def fixed_env():
    environment = PegInHoleEnv(gains="fixed", fixed_gains=COMPLIANT)
    yield environment
    environment.close()


@pytest.fixture(scope="module")
def iiwa_env():
    environment = PegInHoleEnv(robot="IIWA", gains="fixed", fixed_gains=COMPLIANT, clearance=0.002)
    yield environment
    environment.close()


def geom(env, name):
    """Centre (3,), half sizes (3,) and rotation (3, 3) of a fixture geom in the fixture's frame."""
    model = env.unwrapped.model
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
    assert gid >= 0, name
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, model.geom_quat[gid])
    return model.geom_pos[gid].copy(), model.geom_size[gid].copy(), rotation.reshape(3, 3)


def insert(env, seeds):
    """Run PegAlignAndDescend on each seed until one succeeds; return (seed, infos of that episode) or (None, [])."""
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        policy = PegAlignAndDescend(env)
        infos = []
        for _ in range(80):
            obs, reward, terminated, _, info = env.step(policy.action(obs))
            assert not terminated
            assert reward == sum(v for k, v in info.items() if k.startswith("reward/"))  # in the env's order
            infos.append(info)
            if info["is_success"] and len(infos) > 5 and infos[-5]["is_success"]:
                return seed, infos
    return None, []


@pytest.mark.parametrize("gains", ["fixed", "variable_kd"])
def test_gymnasium_and_sb3_checkers_pass(gains, env, fixed_env):
    environment = fixed_env if gains == "fixed" else env.unwrapped
    gym_check_env(environment, skip_render_check=True)
    sb3_check_env(environment, warn=True)


def test_registration_and_time_limit_truncates(env):
    assert gym.spec(ENV_ID).max_episode_steps == 100
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    for step in range(1, 101):
        _, _, terminated, truncated, _ = env.step(zero)
        assert not terminated
        assert truncated == (step == 100)


def test_reward_terms_sum_exactly_and_are_reported(env):
    env.reset(seed=1)
    env.action_space.seed(1)
    for _ in range(8):
        _, reward, _, _, info = env.step(env.action_space.sample())
        terms = {key.removeprefix("reward/"): value for key, value in info.items() if key.startswith("reward/")}
        assert set(terms) == TERMS
        assert reward == sum(terms.values())
        assert -0.5 <= terms["approach"] <= 0 and 0 <= terms["descent"] <= 0.5 and 0 <= terms["insertion"] <= 1
        assert -2.0 <= terms["excess_force"] <= 0


def test_same_seed_same_rollout_and_different_seeds_differ(env):
    other = PegInHoleEnv()  # the class directly, a second instance

    def rollout(environment, seed):
        obs, _ = environment.reset(seed=seed)
        actions = np.random.default_rng(seed).uniform(-1, 1, (6, environment.action_space.shape[0]))
        return np.array([obs] + [environment.step(a)[0] for a in actions]), environment.unwrapped.hole_top.copy()

    first, hole = rollout(env, 3)
    again, hole_again = rollout(other, 3)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(hole, hole_again)
    third, other_hole = rollout(other, 4)
    assert not np.array_equal(first[0], third[0])
    assert np.abs(hole - other_hole).max() > 1e-4
    other.close()


def test_unknown_and_invalid_keywords_raise():
    with pytest.raises(TypeError, match="unexpected keyword"):
        PegInHoleEnv(clearence=0.001)
    with pytest.raises(TypeError, match="unexpected keyword"):
        gym.make(ENV_ID, hole_noise=0.002)
    with pytest.raises(ValueError, match=r"clearance must be in \(0.0, 0.01\], got 0.0"):
        PegInHoleEnv(clearance=0.0)
    with pytest.raises(ValueError, match=r"hole_position_noise must be in \[0.0, 0.02\], got -0.001"):
        PegInHoleEnv(hole_position_noise=-0.001)


@pytest.mark.parametrize(("which", "clearance"), [("fixed", 0.001), ("iiwa", 0.002)])
def test_clearance_sets_the_hole_width_and_the_chamfer_meets_it(which, clearance, fixed_env, iiwa_env):
    environment = fixed_env if which == "fixed" else iiwa_env
    assert environment.clearance == clearance
    # Total clearance: the opposite walls' inner faces are peg width + clearance apart, on both axes.
    px, px_half, _ = geom(environment, "fixture_wall_px")
    nx, nx_half, _ = geom(environment, "fixture_wall_nx")
    py, py_half, _ = geom(environment, "fixture_wall_py")
    ny, ny_half, _ = geom(environment, "fixture_wall_ny")
    width_x = (px[0] - px_half[0]) - (nx[0] + nx_half[0])
    width_y = (py[1] - py_half[1]) - (ny[1] + ny_half[1])
    assert width_x == pytest.approx(PEG_WIDTH + clearance, abs=1e-9)
    assert width_y == pytest.approx(PEG_WIDTH + clearance, abs=1e-9)
    peg = environment.unwrapped.model.geom_size[environment.sim_env.peg_geom_id]
    np.testing.assert_allclose(peg[:2], PEG_WIDTH / 2)
    # The chamfer's face runs at 45° from the wall's top edge to the rim, `chamfer` wider and higher.
    centre, half, rotation = geom(environment, "fixture_chamfer_px")
    face = centre + rotation[:, 2] * half[2]
    low, high = face - rotation[:, 0] * half[0], face + rotation[:, 0] * half[0]
    a, c = (PEG_WIDTH + clearance) / 2, environment.chamfer
    np.testing.assert_allclose(low[[0, 2]], [a, FIXTURE_HEIGHT - c], atol=1e-9)
    np.testing.assert_allclose(high[[0, 2]], [a + c, FIXTURE_HEIGHT], atol=1e-9)
    wall_top = px[2] + px_half[2]
    assert wall_top == pytest.approx(FIXTURE_HEIGHT - c, abs=1e-9)


def test_peg_is_part_of_the_tool_below_the_sensor(fixed_env):
    base = fixed_env
    arm, model = base.arm, base.model
    assert base.peg_body_id in arm.tool_body_ids
    sensor_body = arm.tool_body_id
    assert arm.feedback.tool_mass == pytest.approx(model.body_subtreemass[sensor_body])
    assert arm.feedback.tool_mass == pytest.approx(model.body_mass[arm.tool_body_ids].sum())
    assert model.body_mass[base.peg_body_id] == pytest.approx(PEG_MASS)
    # At rest in free space the raw sensor carries the tool's weight, peg included; the compensated reading is 0.
    _, info = base.reset(seed=0)
    for _ in range(3):
        _, _, _, _, info = base.step(np.zeros(base.action_space.shape))
    adr = model.sensor_adr[arm.binding.force_sensor_id]
    raw = base.data.sensordata[adr : adr + 3]
    assert np.linalg.norm(raw) == pytest.approx(arm.feedback.tool_mass * 9.81, rel=0.02)
    assert np.abs(info["ee_wrench"][:3]).max() < 0.2


def test_start_pose_is_above_the_hole_and_the_observation_matches(fixed_env):
    base = fixed_env
    errors, shifts = [], []
    for seed in range(30):
        obs, _ = base.reset(seed=seed)
        tip, rotation = base._ee_pose()
        assert tip[2] == pytest.approx(TABLE_TOP + FIXTURE_HEIGHT + START_HEIGHT, abs=1e-6)
        assert rotation[2, 2] == pytest.approx(-1.0, abs=1e-6)  # the peg points straight down
        shifts.append(base.hole_top[:2] - tip[:2])
        errors.append(base.hole_estimate[:2] - base.hole_top[:2])
        task = base.task_observation_layout.split(obs[base.observation_layout["task"]].astype(float))
        assert len(obs[base.observation_layout["task"]]) == TASK_OBS_DIM == 8
        np.testing.assert_allclose(task["hole_offset"], (base.hole_estimate - tip) / 0.01, atol=1e-4)
        assert task["depth"][0] == pytest.approx(-START_HEIGHT / 0.04, abs=1e-5)
        np.testing.assert_allclose(np.r_[task["tilt"], task["yaw"], task["time"]], 0.0, atol=1e-5)  # upright, t = 0
    shifts, errors = np.array(shifts), np.array(errors)
    assert np.abs(shifts).max() <= base.hole_randomisation + 1e-9 and np.abs(shifts).max() > 0.003
    assert 0.001 < errors.std() < 0.0035  # hole_position_noise = 2 mm


def test_scripted_policy_inserts_and_wrenches_have_the_stated_sign(fixed_env):
    seed, infos = insert(fixed_env, seeds=range(4))
    assert seed is not None, "no seed inserted"
    last = infos[-1]
    assert last["insertion_depth"] >= SUCCESS_DEPTH and last["lateral_error"] < 0.001
    assert last["reward/success"] == 1.0 and last["reward/insertion"] == 1.0
    # Press the peg onto the hole's floor (4 cm down): robot-on-environment convention, so the push reads -z.
    down = np.zeros(fixed_env.action_space.shape)
    down[2] = -0.3  # 3 mm per step: the virtual target stays within its 3 cm leash, so it never brakes hard
    for _ in range(8):
        _, _, _, _, info = fixed_env.step(down)
    assert info["insertion_depth"] == pytest.approx(0.04, abs=5e-4)
    assert info["contact_wrench"][2] < -5.0
    assert info["ee_wrench"][2] == pytest.approx(info["contact_wrench"][2], abs=0.5)


def test_walls_hold_a_30_newton_sideways_push_within_a_millimetre(fixed_env):
    seed, _ = insert(fixed_env, seeds=range(4))
    assert seed is not None
    base = fixed_env
    half_play = (base.hole_width - PEG_WIDTH) / 2
    outward = base.hole_rotation[:, 0]  # towards the +x wall
    base.set_external_wrench(np.r_[30.0 * outward, 0.0, 0.0, 0.0])
    policy = PegAlignAndDescend(base)
    policy.descending = True  # hold the depth target
    obs = base._observation()
    forces, gaps = [], []
    for _ in range(15):
        obs, _, terminated, _, info = base.step(policy.action(obs))
        assert not terminated
        forces.append(info["contact_force"])
        gaps.append(base.tip_in_hole_frame()[0] - half_play)  # > 0: the peg's face is inside the wall
    base.set_external_wrench(None)
    data = base.data
    depths = [-data.contact[i].dist for i in range(data.ncon)
              if base.sim_env.peg_geom_id in (data.contact[i].geom1, data.contact[i].geom2)]  # fmt: skip
    assert depths, "the peg is not touching the wall"
    assert max(depths) < 0.001
    assert -1e-4 < max(gaps[5:]) < 0.001
    assert np.mean(forces[5:]) == pytest.approx(30.0, abs=5.0)


def test_stiff_gains_press_far_harder_than_compliant_ones(fixed_env):
    """Same seed (4.3 mm estimate error), same script: position-control-like gains exceed the 40 N limit."""

    def forces(environment):
        obs, _ = environment.reset(seed=2)
        policy = PegAlignAndDescend(environment)
        trace = []
        for _ in range(80):
            obs, _, _, _, info = environment.step(policy.action(obs))
            trace.append(info["contact_force"])
        return np.array(trace), info["is_success"]

    # No spring bound: position-control-like gains, as the spec's figures (the default bound caps 40 N per axis).
    stiff = PegInHoleEnv(gains="fixed", fixed_gains=STIFF, max_spring_wrench=None)
    stiff_forces, stiff_success = forces(stiff)
    stiff.close()
    compliant_forces, compliant_success = forces(fixed_env)
    assert stiff_success and compliant_success
    assert stiff_forces.max() > 40.0 > compliant_forces.max()
    assert stiff_forces.mean() > 5 * compliant_forces.mean()


def test_second_robot_builds_steps_and_inserts(iiwa_env):
    obs, _ = iiwa_env.reset(seed=0)
    rotation = iiwa_env._ee_pose()[1]
    assert rotation[2, 2] == pytest.approx(-1.0, abs=1e-6)
    assert iiwa_env.observation_space.contains(obs)
    seed, infos = insert(iiwa_env, seeds=range(3))
    assert seed is not None
    assert all(np.isfinite(i["tau_cmd"]).all() for i in infos)
