"""ResidualWrapper: the agent's trajectory corrects the scripted baseline's; its gain slices pass through."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from impedance_gym.policies import NoScriptedPolicyError, ResidualWrapper, scripted_policy

PEG = "impedance_gym/PegInHole-v0"
STEPS = 12


@pytest.fixture(scope="module")
def pair():
    """(wrapped env, plain env of the same id): both variable_kd, so the gain pass-through is visible."""
    wrapped = ResidualWrapper(gym.make(PEG, gains="variable_kd"), residual_scale=0.2)
    plain = gym.make(PEG, gains="variable_kd")
    yield wrapped, plain
    wrapped.close()
    plain.close()


def residual_actions(env: gym.Env, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1.0, 1.0, env.action_space.shape) for _ in range(STEPS)]


def test_the_action_is_the_baseline_plus_the_scaled_residual_and_the_agents_gains(pair):
    wrapped, plain = pair
    actions = residual_actions(wrapped, seed=3)
    trajectory = plain.unwrapped.layout.slices["trajectory"]
    obs_w, _ = wrapped.reset(seed=5)
    obs_p, _ = plain.reset(seed=5)
    baseline = scripted_policy(plain)
    baseline.reset()
    for action in actions:
        expected = action.copy()
        base, _ = baseline.predict(obs_p)
        expected[trajectory] = np.clip(base[trajectory] + 0.2 * action[trajectory], -1.0, 1.0)
        obs_w, _, _, _, info_w = wrapped.step(action)
        obs_p, _, _, _, info_p = plain.step(expected)
        np.testing.assert_array_equal(obs_w, obs_p)
        np.testing.assert_array_equal(info_w["K"], info_p["K"])
    # the gains really are the agent's: they differ from the baseline's middle-of-the-bounds gains
    middle = plain.unwrapped.layout.gain_values(np.zeros(plain.action_space.shape))["K"]
    assert not np.allclose(info_w["K"], middle)


def test_a_zero_residual_is_the_baseline_and_inserts(pair):
    wrapped, _ = pair
    wrapped.reset(seed=0)
    success = False
    for _ in range(100):
        _, _, terminated, truncated, info = wrapped.step(np.zeros(wrapped.action_space.shape))
        success = success or info["is_success"]
        if terminated or truncated:
            break
    assert success


@pytest.mark.parametrize(("bad", "message"), [(np.full(17, 0.0), "shape"), (np.r_[np.nan, np.zeros(17)], "finite")])
def test_a_rejected_action_changes_nothing_not_even_the_baseline(pair, bad, message):
    wrapped, _ = pair
    actions = residual_actions(wrapped, seed=4)

    def rollout(reject_at: int | None) -> list[np.ndarray]:
        wrapped.reset(seed=2)
        out = []
        for i, action in enumerate(actions):
            if i == reject_at:
                with pytest.raises(ValueError, match=message):
                    wrapped.step(bad)
            out.append(wrapped.step(action)[0])
        return out

    for a, b in zip(rollout(None), rollout(5), strict=True):
        np.testing.assert_array_equal(a, b)


FIXED = {"K": 66.9, "damping_ratio": 2.0}


@pytest.mark.parametrize(
    ("gain_action", "expected_K", "expected_zeta"),
    [(0.0, 66.9, 2.0), (-1.0, 10.0, 0.3), (1.0, 3000.0, 2.0), (-0.5, np.sqrt(10.0 * 66.9), 1.15)],
)
def test_gain_origin_fixed_puts_the_zero_gain_action_at_the_fixed_gains(gain_action, expected_K, expected_zeta):
    # UnitMass bounds: K 10-3000 N/m log-linear, zeta 0.3-2 linear. Half-way down from the fixed gains is the
    # geometric mean of 10 and 66.9 N/m, and the arithmetic mean of 0.3 and 2.
    env = ResidualWrapper(gym.make("impedance_gym/UnitMass-v0", fixed_gains=FIXED), 0.2, gain_origin="fixed")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.0, gain_action, gain_action]))
    assert info["K"][0] == pytest.approx(expected_K, rel=1e-9)
    assert env.unwrapped.gains_in_force()["damping_ratio"][0] == pytest.approx(expected_zeta, rel=1e-9)


def test_gain_origin_middle_is_the_middle_of_the_bounds():
    env = ResidualWrapper(gym.make("impedance_gym/UnitMass-v0", fixed_gains=FIXED), 0.2)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(3))
    assert info["K"][0] == pytest.approx(np.sqrt(10.0 * 3000.0), rel=1e-9)


def test_bad_arguments_are_typed_errors():
    with pytest.raises(ValueError, match=r"residual_scale must be in \(0, 2\], got 0.0"):
        ResidualWrapper(gym.make("impedance_gym/UnitMass-v0"), residual_scale=0.0)
    with pytest.raises(ValueError, match=r"gain_origin must be one of \['middle', 'fixed'\], got 'best'"):
        ResidualWrapper(gym.make("impedance_gym/UnitMass-v0"), gain_origin="best")
    with pytest.raises(NoScriptedPolicyError, match="no scripted policy for 'CartPole-v1'"):
        ResidualWrapper(gym.make("CartPole-v1"))


@pytest.mark.parametrize("env_id", ["impedance_gym/Wipe-v0", "impedance_gym/Door-v0", PEG])
def test_the_contact_task_baselines_act_validly(env_id):
    env = gym.make(env_id)
    policy = scripted_policy(env)
    obs, _ = env.reset(seed=0)
    policy.reset()
    for _ in range(3):
        action, _ = policy.predict(obs)
        assert action.shape == env.action_space.shape and np.all(np.isfinite(action))
        assert np.all(np.abs(action) <= 1.0)
        obs, *_ = env.step(action)
    env.close()


@pytest.mark.slow  # over a second of CPU: the slow tier (make test-all)
def test_the_zero_residual_td3_policy_starts_at_the_baseline_and_can_learn(pair):
    import torch
    from stable_baselines3 import TD3

    from impedance_gym.policies.residual_td3 import ZeroResidualTD3Policy

    wrapped, _ = pair
    model = TD3(ZeroResidualTD3Policy, wrapped, policy_kwargs={"net_arch": [8]}, device="cpu", seed=0)
    obs, _ = wrapped.reset(seed=0)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], 0.0)
    for net in (model.actor, model.actor_target):
        assert not any(torch.count_nonzero(p) for p in net.mu[-2].parameters())
    # the gradient through the zero layer is not zero: one actor step moves the action
    batch = torch.as_tensor(obs[None])
    loss = -model.critic.q1_forward(batch, model.actor(batch)).mean()
    loss.backward()
    assert torch.count_nonzero(model.actor.mu[-2].weight.grad) > 0


def _inertia_in_force(env_id: str, gains: str, fixed_gains: dict, steps: int = 10) -> np.ndarray:
    env = ResidualWrapper(gym.make(env_id, gains=gains, fixed_gains=fixed_gains), 0.05, gain_origin="fixed")
    try:
        env.reset(seed=3)
        inertia = []
        for _ in range(steps):
            env.step(np.zeros(env.action_space.shape, dtype=np.float32))
            inertia.append(env.unwrapped.gains_in_force()["M"].copy())
        return np.array(inertia)
    finally:
        env.close()


@pytest.mark.parametrize(
    ("env_id", "fixed_gains", "tolerance"),
    [
        # Measured: 1.000-1.001 on PegInHole-v1, 1.014-1.071 on Wipe-v1 (whose floor moves within a control step).
        ("impedance_gym/PegInHole-v1", {"K": [500, 500, 2500, 50, 50, 50], "damping_ratio": 1.5}, 0.01),
        ("impedance_gym/Wipe-v1", {"K": [1500, 1500, 400, 50, 50, 50], "damping_ratio": 1.5}, 0.10),
    ],
)
def test_gain_origin_fixed_puts_a_zero_inertia_action_at_the_fixed_inertia_on_an_arm(env_id, fixed_gains, tolerance):
    # The arm envs' M bounds are ratios of the arm's own inertia; the fixed M* (2 kg, floored to 13-48 kg) is not.
    # Read as a ratio, the zero action gave 1.1-2.4x the fixed agent's translational M*.
    full = _inertia_in_force(env_id, "variable_full", fixed_gains)
    fixed = _inertia_in_force(env_id, "fixed", fixed_gains)
    np.testing.assert_allclose(full[:, :3], fixed[:, :3], rtol=tolerance)


def test_fixed_gains_in_force_is_what_a_fixed_gain_env_applies():
    env = gym.make("impedance_gym/PegInHole-v1", gains="fixed")
    try:
        env.reset(seed=0)
        expected = env.unwrapped.fixed_gains_in_force()
        applied = env.unwrapped.gains_in_force()  # after reset: the fixed gains held, floored
        for key in ("K", "damping_ratio", "M"):
            np.testing.assert_allclose(applied[key], expected[key], rtol=1e-9)
        assert (expected["M"] > 5 * env.unwrapped.layout.fixed.M).all()  # the floor raised 2 kg and 0.1 kg·m²
    finally:
        env.close()
