"""The inertia floor: its algebra, and why it exists (a stiff contact with delayed force feedback)."""

import numpy as np
import pytest

from impedance_gym.control import ImpedanceGains
from impedance_gym.control.stability import apply_inertia_floor, force_amplification
from impedance_gym.envs.feedback import IdealFeedback
from impedance_gym.envs.impedance_arm import ArmControlConfig
from impedance_gym.envs.robosuite_adapter import make_impedance_arm, make_robosuite_env
from impedance_gym.eval.physics.response import hold_other_actuators, physics_step

BLOCKS = (slice(0, 3), slice(3, 6))


def random_spd(n, rng, low, high):
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return q @ np.diag(rng.uniform(low, high, n)) @ q.T


@pytest.mark.parametrize("seed", range(5))
def test_floor_bounds_the_force_amplification_and_keeps_damping_ratios(seed):
    rng = np.random.default_rng(seed)
    own = random_spd(6, rng, 0.5, 60.0)
    gains = ImpedanceGains.from_diagonal(rng.uniform(10, 1000, 6), rng.uniform(0.3, 2, 6), rng.uniform(0.05, 3, 6))
    assert force_amplification(gains.inertia, own) > 1 / 0.6  # the request violates the floor
    raised = apply_inertia_floor(gains, own, 0.6, BLOCKS)
    assert force_amplification(raised.inertia, own) <= 1 / 0.6 + 1e-9
    np.testing.assert_allclose(raised.damping_ratio, gains.damping_ratio, rtol=1e-12)
    np.testing.assert_array_equal(raised.stiffness, gains.stiffness)
    for block in BLOCKS:  # each block is scaled up by one factor
        ratio = np.diag(raised.inertia)[block] / np.diag(gains.inertia)[block]
        assert ratio.min() >= 1.0 and np.ptp(ratio) < 1e-9 * ratio.max()


def test_floor_leaves_admissible_gains_untouched():
    own = np.diag([10.0, 10.0, 10.0, 1.0, 1.0, 1.0])
    gains = ImpedanceGains.from_diagonal(500.0, 1.0, [8.0, 8.0, 8.0, 0.7, 0.7, 0.7])  # rho = 1.43
    assert apply_inertia_floor(gains, own, 0.6, BLOCKS) is gains
    with pytest.raises(ValueError, match=r"ratio must be in \(0, 1\], got 0.0"):
        apply_inertia_floor(gains, own, 0.0)


def press_table(inertia, inertia_floor):
    """Push the Panda's fingertips 5 cm into Lift's table at K* = 500 N/m; return the last second's contact force."""
    env = make_robosuite_env("Lift", initialization_noise=None)
    env.reset()
    arm = make_impedance_arm(env, ArmControlConfig(ext_force_source="ideal", inertia_floor=inertia_floor))
    hold_other_actuators(arm)
    start, rotation = arm.target.position.copy(), arm.target.rotation.copy()
    gains = ImpedanceGains.from_diagonal([500.0] * 3 + [50.0] * 3, 1.0, [inertia] * 3 + [20.0] * 3)
    truth = IdealFeedback(arm.model, arm.data, arm.tool_body_ids)
    forces = []
    for step in range(60):  # the table is 20 cm below; the target stops 25 cm below
        arm.command((start + np.array([0.0, 0.0, -min(0.25, 0.01 * step)]), rotation), gains)
        for _ in range(25):
            physics_step(arm)
            if step >= 40:
                forces.append(truth.measure(arm.data.site_xpos[arm.site_id])[2])
    env.close()
    return np.array(forces), arm


@pytest.mark.slow  # over a second of CPU: the slow tier (make test-all)
def test_light_inertia_chatters_on_a_stiff_contact_and_the_floor_stops_it():
    """Lambda_zz is about 48 kg here: M* = 5 kg (rho ~ 10) chatters, the floored M* presses steadily.

    The steady force is K* times the 5 cm the target lies below the surface (25 N; measured 24.2 N)."""
    chatter, _ = press_table(5.0, inertia_floor=None)
    steady, arm = press_table(5.0, inertia_floor=0.6)
    assert np.diag(arm.gains.inertia)[2] > 20.0  # the floor raised M*
    assert steady.std() < 0.5 and steady.mean() == pytest.approx(-24.2, abs=1.5)
    assert chatter.std() > 10 * steady.std() + 2.0


@pytest.mark.parametrize("seed", range(5))
def test_a_relative_inertia_meets_the_floor_exactly_above_floor_times_coupling(seed):
    """docs/stability.md: M* = r diag(Lambda) satisfies M* >= 0.6 Lambda (matrix sense) iff r >= 0.6 c, with
    c = lambda_max(D^-1/2 Lambda D^-1/2) (gain_limits.coupling); below that the floor raises it to exactly 0.6 c."""
    from impedance_gym.envs.gain_limits import coupling

    rng = np.random.default_rng(seed)
    lam = random_spd(3, rng, 5.0, 60.0)
    c = coupling(lam)
    assert 1.0 <= c <= 3.0
    diagonal = np.diag(lam)
    for r in (0.6 * c * 1.01, 0.6 * c * 0.9, 0.75):
        gains = ImpedanceGains.from_diagonal(np.full(3, 300.0), 0.7, r * diagonal)
        floored = apply_inertia_floor(gains, lam, 0.6)
        if r >= 0.6 * c:
            assert floored is gains
        else:
            np.testing.assert_allclose(floored.inertia, 0.6 * c * np.diag(diagonal), rtol=1e-9)
            assert force_amplification(floored.inertia, lam) == pytest.approx(1 / 0.6, rel=1e-9)
