"""policies.gain_smoothing: the gain actions low-passed, the trajectory untouched, a no-op at fixed gains (issue 24)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.control.exceptions import ImpedanceGymError
from impedance_gym.policies.gain_smoothing import GainSmoothing, GainSmoothingError

ENV_ID = "impedance_gym/UnitMass-v1"


class _Recorder(gym.Wrapper):
    """Keeps every action that reaches the env."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.actions: list[np.ndarray] = []

    def step(self, action):
        self.actions.append(np.array(action, dtype=np.float64))
        return self.env.step(action)


def _smoothed(alpha: float, gains: str = "variable_kd") -> tuple[GainSmoothing, _Recorder]:
    recorder = _Recorder(gym.make(ENV_ID, gains=gains))
    return GainSmoothing(recorder, alpha), recorder


def test_the_gain_actions_are_smoothed_and_the_trajectory_is_not() -> None:
    env, recorder = _smoothed(0.25)
    env.reset(seed=0)
    actions = [np.array([0.3, -1.0, 1.0]), np.array([-0.2, 1.0, -1.0]), np.array([0.1, 1.0, -1.0])]
    for action in actions:
        env.step(action.astype(np.float32))
    seen = np.array(recorder.actions)
    assert np.allclose(seen[:, 0], [0.3, -0.2, 0.1], atol=1e-7)  # the trajectory passes as asked
    # g0 = a0; g1 = g0 + 0.25 (a1 - g0) = -0.5; g2 = -0.5 + 0.25 * 1.5 = -0.125 (K*); zeta mirrored
    assert np.allclose(seen[:, 1], [-1.0, -0.5, -0.125], atol=1e-7)
    assert np.allclose(seen[:, 2], [1.0, 0.5, 0.125], atol=1e-7)
    bounds = env.unwrapped.layout.bounds
    in_force = env.unwrapped.gains_in_force()
    assert np.allclose(in_force["K"], bounds.from_unit("K", np.array([-0.125])), rtol=1e-6)
    assert np.allclose(in_force["damping_ratio"], bounds.from_unit("damping_ratio", np.array([0.125])), rtol=1e-6)


def test_reset_restarts_the_filter_and_the_callers_action_is_left_alone() -> None:
    env, recorder = _smoothed(0.5)
    env.reset(seed=0)
    env.step(np.array([0.0, -1.0, -1.0], dtype=np.float32))
    env.reset(seed=1)
    action = np.array([0.0, 1.0, 1.0], dtype=np.float32)
    env.step(action)
    assert np.allclose(recorder.actions[-1][1:], [1.0, 1.0])  # not halfway from the last episode's -1
    assert action.tolist() == [0.0, 1.0, 1.0]


def test_at_fixed_gains_it_passes_every_action_and_the_rollout_is_unchanged() -> None:
    env, _ = _smoothed(0.3, gains="fixed")
    plain = gym.make(ENV_ID, gains="fixed")
    rng = np.random.default_rng(0)
    obs_a, _ = env.reset(seed=3)
    obs_b, _ = plain.reset(seed=3)
    for _ in range(20):
        action = rng.uniform(-1, 1, size=1).astype(np.float32)
        obs_a, reward_a, *_ = env.step(action)
        obs_b, reward_b, *_ = plain.step(action)
        assert np.array_equal(obs_a, obs_b) and reward_a == reward_b


@pytest.mark.parametrize("alpha", [0.0, -0.1, 1.5, float("nan")])
def test_an_alpha_outside_the_unit_interval_is_refused(alpha: float) -> None:
    with pytest.raises(GainSmoothingError, match=r"alpha must be in \(0, 1\]") as error:
        GainSmoothing(gym.make(ENV_ID, gains="variable_kd"), alpha)
    assert isinstance(error.value, ImpedanceGymError) and isinstance(error.value, ValueError)
