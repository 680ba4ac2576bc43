"""SuccessBonus (issue 24): a one-off training bonus on the step the task's success latches, for both sides."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from impedance_gym.control.exceptions import ImpedanceGymError
from impedance_gym.policies import PhaseSchedule, ScheduledPolicy, hand_schedule
from impedance_gym.policies.shaping import ShapingError, SuccessBonus

UNIT_MASS_V1 = "impedance_gym/UnitMass-v1"


def _episode(env: gym.Env, policy, seed: int) -> tuple[list[float], list[dict]]:
    obs, _ = env.reset(seed=seed)
    policy.reset()
    rewards, infos, done = [], [], False
    while not done:
        action, _ = policy.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        infos.append(info)
        done = terminated or truncated
    return rewards, infos


def test_the_bonus_is_paid_once_on_the_step_success_latches_and_nothing_else_changes() -> None:
    bare = gym.make(UNIT_MASS_V1, gains="variable_kd")
    shaped = SuccessBonus(gym.make(UNIT_MASS_V1, gains="variable_kd"), bonus=7.5)
    plain, _ = _episode(bare, ScheduledPolicy(bare, PhaseSchedule(bare, hand_schedule(bare))), seed=5)
    rewards, infos = _episode(shaped, ScheduledPolicy(shaped, PhaseSchedule(shaped, hand_schedule(shaped))), seed=5)
    successes = [bool(info["is_success"]) for info in infos]
    assert successes[-1] and not successes[0]  # the hand schedule succeeds on this episode
    first = successes.index(True)
    paid = np.array([info["reward/success_bonus"] for info in infos])
    assert paid[first] == 7.5 and np.count_nonzero(paid) == 1
    np.testing.assert_array_equal(np.array(rewards) - paid, plain)  # the env's reward, bit for bit, plus the bonus
    # a second episode pays again: the latch is per episode
    rewards, infos = _episode(shaped, ScheduledPolicy(shaped, PhaseSchedule(shaped, hand_schedule(shaped))), seed=5)
    assert sum(info["reward/success_bonus"] for info in infos) == 7.5


def test_a_failed_episode_earns_no_bonus() -> None:
    from impedance_gym.policies import scripted_policy

    env = SuccessBonus(gym.make(UNIT_MASS_V1, gains="fixed", fixed_gains={"K": 3000.0, "damping_ratio": 2.0}))
    _, infos = _episode(env, scripted_policy(env), seed=5)  # stiff in contact: the ripple leaves the band
    assert not infos[-1]["is_success"] and all(info["reward/success_bonus"] == 0.0 for info in infos)


@pytest.mark.parametrize("bonus", [-1.0, float("nan"), float("inf")])
def test_a_bad_bonus_is_a_typed_error(bonus) -> None:
    with pytest.raises(ShapingError, match=r"^bonus must be finite and >= 0"):
        SuccessBonus(gym.make(UNIT_MASS_V1), bonus=bonus)
    assert issubclass(ShapingError, ValueError) and issubclass(ShapingError, ImpedanceGymError)


def test_the_hold_term_pays_the_hold_fraction_every_step() -> None:
    bare = gym.make(UNIT_MASS_V1, gains="variable_kd")
    shaped = SuccessBonus(gym.make(UNIT_MASS_V1, gains="variable_kd"), bonus=0.0, hold_rate=0.5)
    plain, _ = _episode(bare, ScheduledPolicy(bare, PhaseSchedule(bare, hand_schedule(bare))), seed=6)
    rewards, infos = _episode(shaped, ScheduledPolicy(shaped, PhaseSchedule(shaped, hand_schedule(shaped))), seed=6)
    hold = np.array([info["reward/hold"] for info in infos])
    expected = 0.5 * np.minimum(np.array([info["hold_time"] for info in infos]) / 0.5, 1.0)  # hold_time 0.5 s
    np.testing.assert_allclose(hold, expected, rtol=0, atol=1e-12)
    assert hold.max() == 0.5 and hold[0] == 0.0  # a whole hold pays the rate; free motion nothing
    np.testing.assert_allclose(np.array(rewards) - hold, plain, rtol=0, atol=1e-12)


def test_a_hold_rate_on_an_env_without_a_hold_is_a_typed_error() -> None:
    with pytest.raises(ShapingError, match=r"^hold_rate must be finite"):
        SuccessBonus(gym.make(UNIT_MASS_V1), hold_rate=-0.5)
    with pytest.raises(ShapingError, match=r"^hold_rate > 0 needs an env with a hold_time"):
        SuccessBonus(gym.make("CartPole-v1"), hold_rate=0.5)
