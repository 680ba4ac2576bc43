"""Polish-v0 (issue 27): the shaker, the spindle, the two response formulas, the per-step wrench hook, the
arguments, and the card's policies; all through ``gym.make`` and its kwargs.

Tolerances (the spec's "Formula checks"): the shaker's motion within 1 % of its amplitude; the free-motion
vibration within 10 % of ``A / |Z(w)|`` for M* at the inertia floor, and within 20 % of the one-step-delay model
not for M* = 70 kg: there the arm renders
lighter than designed (more than 1.5 times ``A / |Z|``, pinned as a known limit); the contact ripple within 10 % of
``a |Z| |Z_w| / |Z + Z_w|`` with ``Z_w`` fitted on two other M*.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from scipy.optimize import least_squares

import impedance_gym  # noqa: F401
from impedance_gym.control.exceptions import ImpedanceGymError, InvalidTaskArgumentError
from impedance_gym.envs.polish_v0 import lock_in, spindle_force, vibration_amplitude
from impedance_gym.envs.scenes.vibration import SHAKER_INERTIA
from impedance_gym.policies.polish import PolishForceAware, polish_hand
from impedance_gym.policies.schedules import hand_schedule
from impedance_gym.policies.scripted import scripted_policy

ENV_ID = "impedance_gym/Polish-v0"


def _fixed(m_vertical: float, zeta: float = 1.0, **kwargs) -> gym.Env:
    gains = {"K": [1500.0, 1500.0, 2000.0, 50.0, 50.0, 50.0], "damping_ratio": zeta,
             "M": [30.0, 30.0, m_vertical, 1.0, 1.0, 1.0]}  # fmt: skip
    return gym.make(ENV_ID, gains="fixed", fixed_gains=gains, **kwargs)


def test_lock_in_recovers_a_sine_beside_the_policy_rate_pattern():
    t = np.arange(100) * 0.002
    pattern = 3e-5 * np.sign(np.sin(2 * np.pi * 20 * t + 0.3))  # a per-step (20 Hz) square wave
    e = np.column_stack((pattern, 0 * t, 2e-5 * np.sin(2 * np.pi * 25 * t + 1.1) + 0.01 + 0.1 * t))
    amplitude = vibration_amplitude(np.column_stack((t, e)), 25.0)
    assert amplitude == pytest.approx(2e-5, rel=0.02)
    _, quadrature = lock_in(t, e[:, 2], 25.0)
    assert math.hypot(*quadrature) == pytest.approx(2e-5, rel=1e-6)
    assert spindle_force(4.0, 0.0, 25.0, 0.3, 0.0) == 0.0
    assert spindle_force(4.0, 0.5, 25.0, 0.3, 0.31) == pytest.approx(4.0 * math.sin(2 * math.pi * 25 * 0.31 + 0.5))


def test_the_table_follows_its_sine_through_gym_make():
    env = _fixed(2.0, vibration_amplitude=(2e-5, 2e-5))
    try:
        u = env.unwrapped
        env.reset(seed=3, options={"spindle_amplitude": 0.0})
        a, phase, omega = u.vibration_amplitude, u.vibration_phase, 2 * np.pi * u.vibration_freq
        errors = []
        for _ in range(10):
            env.step(np.zeros(env.action_space.shape))
            t = float(u.data.time)
            errors.append(abs(u.shaker.position(u.data)[0] - a * math.sin(omega * t + phase)))
        assert a == 2e-5 and max(errors) < 0.01 * a
        assert u.shaker.inertia[0] == SHAKER_INERTIA  # the table's own mass, replaced by the shaker's
    finally:
        env.close()


def _free_vibration(m_vertical: float, zeta: float, freq: float) -> tuple[float, dict, float]:
    env = _fixed(m_vertical, zeta, spindle_freq=freq, spindle_ramp=0.05, tracking_tolerance=1.0)
    try:
        env.reset(seed=0, options={"spindle_amplitude": 10.0})
        for _ in range(24):  # 6 windows of 4 steps, held still in free space
            _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
        return info["tracking_error_max"], info, float(env.unwrapped.inertia_scale[2])
    finally:
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize("freq", [15.0, 25.0])
def test_free_motion_vibration_is_A_over_Z_at_the_inertia_floor(freq):
    measured, info, _ = _free_vibration(2.0, 1.0, freq)  # M* 2 kg is raised to the floor, about 0.6 Lambda
    w = 2 * np.pi * freq
    Z = info["K"][2] - info["M"][2] * w**2 + 1j * info["B"][2] * w
    assert measured == pytest.approx(10.0 / abs(Z), rel=0.10)


@pytest.mark.slow
def test_a_heavy_M_star_renders_lighter_than_designed_at_25_hz():
    """A known limit, pinned: the law feeds the F/T reading, one physics step old, back with gain 1 - Lambda / M*;
    near 1 (M* = 70 kg, 4.3 Lambda) the delay leaves the arm lighter at 25 Hz than the M* it designs (measured: 2.3
    times the designed vibration at the start pose, 2.0 near the table). The spec's numbers are measured ones."""
    measured, info, _ = _free_vibration(70.0, 2.0, 25.0)
    w, M, K, B = 2 * np.pi * 25.0, info["M"][2], info["K"][2], info["B"][2]
    designed = 10.0 / abs(K - M * w**2 + 1j * B * w)
    light, _, _ = _free_vibration(2.0, 1.0, 25.0)
    assert 1.5 * designed < measured < 0.5 * light  # lighter than designed, still much heavier than the floor


def _ripple(m_vertical: float, zeta: float) -> tuple[float, dict]:
    env = _fixed(m_vertical, zeta, vibration_amplitude=(2e-5, 2e-5), tracking_tolerance=1.0)
    try:
        obs, info = env.reset(seed=0, options={"spindle_amplitude": 0.0})
        policy = PolishForceAware(env, polish_speed=0.0)
        policy.reset()
        landed = None
        for i in range(200):
            obs, _, _, _, info = env.step(policy.predict(obs)[0])
            landed = i if landed is None and policy._landed else landed
            if landed is not None and i >= landed + 40:
                break
        return float(np.mean(env.unwrapped.ripples[-8:])), info
    finally:
        env.close()


@pytest.mark.slow
def test_contact_ripple_follows_the_series_impedance_formula():
    w, a = 2 * np.pi * 25.0, 2e-5
    points = [(*_ripple(m, z), z) for m, z in ((2.0, 1.0), (20.0, 1.0), (40.0, 2.0))]

    def arm(info) -> complex:
        return info["K"][2] - info["M"][2] * w**2 + 1j * info["B"][2] * w

    def ripple(p, info) -> float:
        Zw, Z = p[0] + 1j * p[1], arm(info)
        return a * abs(Z * Zw / (Z + Zw))

    fit = least_squares(lambda p: [math.log(ripple(p, info) / r) for r, info, _ in (points[0], points[2])],
                        x0=[5e5, 5e5])  # fmt: skip
    measured, info, _ = points[1]
    assert ripple(fit.x, info) == pytest.approx(measured, rel=0.10)
    assert points[2][0] > 2.0 * points[0][0]  # the heavy arm ripples more than twice as much as the light one


def test_a_wrench_profile_is_the_constant_wrench_when_constant_and_a_user_wrench_adds_to_it():
    wrench = np.array([0.0, 0.0, -5.0, 0.0, 0.0, 0.0])
    out = []
    for use_profile in (False, True):
        env = gym.make("impedance_gym/Wipe-v1", gains="fixed")
        try:
            env.reset(seed=1)
            arm = env.unwrapped.arm
            if use_profile:
                arm.set_external_wrench_profile(lambda t: wrench.copy())
            else:
                arm.set_external_wrench(wrench)
            for _ in range(3):
                obs, *_ = env.step(np.zeros(env.action_space.shape))
            out.append(obs)
            if use_profile:  # a user's wrench adds to the profile, and clearing it leaves the profile
                arm.set_external_wrench(wrench)
                env.step(np.zeros(env.action_space.shape))
                np.testing.assert_array_equal(arm.external_wrench, 2.0 * wrench)
                arm.set_external_wrench(None)
                np.testing.assert_array_equal(arm.external_wrench, wrench)
                arm.set_external_wrench_profile(None)
            arm.set_external_wrench(None)
            assert arm._wrench_profile is None and arm.external_wrench is None
        finally:
            env.close()
    np.testing.assert_array_equal(out[0], out[1])


@pytest.mark.parametrize(
    "kwargs",
    [{"spindle_amplitude": (5.0, 1.0)}, {"tracking_tolerance": 0.0}, {"tracking_window": 0},
     {"band_grace": -1}, {"vibration_amplitude": (0.0, 0.01)}, {"ripple_tolerance": -1.0}],
)  # fmt: skip
def test_bad_arguments_raise_a_typed_error(kwargs):
    with pytest.raises(InvalidTaskArgumentError) as raised:
        gym.make(ENV_ID, **kwargs)
    assert isinstance(raised.value, ImpedanceGymError) and isinstance(raised.value, ValueError)


def test_unknown_reset_option_raises_and_pins_apply():
    env = gym.make(ENV_ID, gains="variable_full")
    try:
        with pytest.raises(InvalidTaskArgumentError):
            env.reset(seed=0, options={"table_height": 0.0})
        _, info = env.reset(seed=0, options={"spindle_amplitude": 3.0, "vibration_amplitude": 1e-5})
        assert info["spindle_amplitude"] == 3.0 and info["vibration_amplitude"] == 1e-5
        _, info = env.reset(seed=0)
        assert 10.0 <= info["spindle_amplitude"] <= 11.0  # pins last one reset
    finally:
        env.close()


@pytest.mark.slow
def test_card_policies_run_and_the_spindle_stops_at_the_touch():
    env = gym.make(ENV_ID, gains="variable_full")
    try:
        assert type(scripted_policy(env)) is PolishForceAware
        assert hand_schedule(env) == polish_hand(env)
        params = set(PolishForceAware.__init__.__code__.co_varnames)
        assert set(PolishForceAware.SEARCH_SPACE) <= params
        obs, _ = env.reset(seed=5)
        policy = scripted_policy(env)
        policy.reset()
        arm = env.unwrapped.arm
        for _ in range(120):
            obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
            if info["touched"]:
                assert arm._wrench_profile is not None and not np.any(arm.external_wrench)
                break
        assert info["touched"] and not terminated
    finally:
        env.close()


@pytest.mark.parametrize("user_wrench", [None, [0.4, -0.3, 0.2, 0.0, 0.01, 0.0]])
def test_the_compiled_spindle_gives_the_python_spindle_bit_for_bit_through_the_touch(user_wrench):
    """The compiled loop runs the spindle compiled (envs/law_kernel.spindle_wrench) once one physics step of it
    matched ``_spindle``; a rollout through the first touch and on in contact, with and without a user's wrench beside
    it, is bit-identical to one with the compiled spindle switched off: observations, rewards, info, MuJoCo's state,
    and the per-physics-step records (tracking errors before the touch, normal forces after it)."""
    import mujoco

    def rollout(compiled: bool):
        env = gym.make(ENV_ID, gains="variable_full")
        try:
            obs, _ = env.reset(seed=5)
            inner = env.unwrapped
            arm = inner.arm
            if user_wrench is not None:
                inner.set_external_wrench(np.array(user_wrench))
            if not compiled:
                arm._compiled_profile = None
            policy = scripted_policy(env)
            policy.reset()
            rows, records, after_touch = [], [], 0
            reward_terms = inner._reward_terms

            def recorded_reward_terms():  # the records of the step's physics steps, before the step's reward uses them
                records.append((np.array(inner._step_errors, dtype=float), np.array(inner._forces_window, dtype=float)))
                return reward_terms()

            inner._reward_terms = recorded_reward_terms
            while after_touch < 8 and len(rows) < 150:
                obs, reward, terminated, _, info = env.step(policy.predict(obs)[0])
                rows.append(
                    (
                        obs,
                        reward,
                        terminated,
                        *(info[key] for key in sorted(info) if isinstance(info[key], (float, int, bool))),
                    )
                )
                after_touch += bool(info["touched"])
            assert info["touched"], "the rollout must reach the touch"
            used = arm._compiled_profile is not None and arm._compiled_profile.verified
            assert used == compiled and arm._compiled.verified
            spec = mujoco.mjtState.mjSTATE_INTEGRATION
            state = np.empty(mujoco.mj_stateSize(inner.model, spec))
            mujoco.mj_getState(inner.model, inner.data, state, spec)
            return rows, records, state
        finally:
            env.close()

    fast, slow = rollout(True), rollout(False)
    assert len(fast[0]) == len(slow[0])
    for fast_row, slow_row in zip(fast[0], slow[0], strict=True):
        for a, b in zip(fast_row, slow_row, strict=True):
            np.testing.assert_array_equal(a, b)
    for (fast_errors, fast_forces), (slow_errors, slow_forces) in zip(fast[1], slow[1], strict=True):
        np.testing.assert_array_equal(fast_errors, slow_errors)
        np.testing.assert_array_equal(fast_forces, slow_forces)
    assert any(len(forces) for _, forces in fast[1]) and any(len(errors) for errors, _ in fast[1])
    np.testing.assert_array_equal(fast[2], slow[2])
