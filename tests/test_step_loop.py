"""The lite step loop (robosuite_adapter.policy_step) evolves the simulation exactly as robosuite's own step."""

import gymnasium as gym
import numpy as np
import pytest

import impedance_gym  # noqa: F401


def _rollout(env_id: str, lite: bool, steps: int = 4, **kwargs):
    env = gym.make(env_id, **kwargs)
    env.reset(seed=3)
    inner = env.unwrapped
    assert inner._lite_arm is inner.arm  # the tasks below support it
    rng = np.random.default_rng(3)
    rows = []
    for _ in range(steps):
        if not lite:
            inner._lite_arm = None  # robosuite's own env.step
        obs, reward, terminated, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        se = inner.sim_env
        rows.append((obs, reward, terminated, info["tau_cmd"], inner.data.qpos.copy(), inner.data.ctrl.copy(),
                     se.timestep, se.cur_time, len(getattr(se, "wiped_markers", ()))))  # fmt: skip
    env.close()
    return rows


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("impedance_gym/Door-v0", {}),
        ("impedance_gym/Wipe-v0", {"model": "pinocchio"}),
        ("impedance_gym/PegInHole-v0", {"gains": "variable_kd"}),
    ],
)
def test_lite_loop_matches_robosuite_step(env_id, kwargs):
    for lite_row, stock_row in zip(_rollout(env_id, True, **kwargs), _rollout(env_id, False, **kwargs), strict=True):
        for lite_value, stock_value in zip(lite_row, stock_row, strict=True):
            np.testing.assert_allclose(lite_value, stock_value, rtol=1e-9, atol=1e-9)


def test_feeder_insert_runs_the_lite_loop_with_its_physics_step_callback_bit_for_bit():
    """FeederInsert-v0's scene runs a callback at every physics step (its tool vibration, written to xfrc_applied);
    the lite loop calls it where robosuite's _pre_action does: the same rollout, bit for bit."""
    env_id = "impedance_gym/FeederInsert-v0"
    lite, stock = _rollout(env_id, True, 6), _rollout(env_id, False, 6)
    for lite_row, stock_row in zip(lite, stock, strict=True):
        for lite_value, stock_value in zip(lite_row, stock_row, strict=True):
            np.testing.assert_array_equal(lite_value, stock_value)


def test_a_scene_whose_pre_action_does_more_than_the_callback_keeps_robosuite_loop(monkeypatch):
    from impedance_gym.envs.robosuite_adapter import lite_substeps_supported, runs_physics_step_callback

    env = gym.make("impedance_gym/FeederInsert-v0")
    env.reset(seed=0)
    inner = env.unwrapped
    assert runs_physics_step_callback(inner.sim_env) and lite_substeps_supported(inner.sim_env, inner.arm)
    scene = type(inner.sim_env)
    stock = scene._pre_action
    monkeypatch.setattr(scene, "_pre_action", lambda self, action, policy_step=False: stock(self, action, policy_step))
    assert not runs_physics_step_callback(inner.sim_env)  # defined anew, without the class's declaration
    assert not lite_substeps_supported(inner.sim_env, inner.arm)
    env.close()


def test_task_with_its_own_pre_action_keeps_robosuite_loop(monkeypatch):
    from impedance_gym.envs.robosuite_adapter import lite_substeps_supported

    env = gym.make("impedance_gym/PegInHole-v0")
    env.reset(seed=0)
    inner = env.unwrapped
    assert lite_substeps_supported(inner.sim_env, inner.arm)
    scene = type(inner.sim_env)
    stock = scene._pre_action
    monkeypatch.setattr(scene, "_pre_action", lambda self, action, policy_step=False: stock(self, action, policy_step))
    assert not lite_substeps_supported(inner.sim_env, inner.arm)  # per-physics-step work there: robosuite's loop
    env.close()
