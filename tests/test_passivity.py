"""The energy tank keeps variable impedance passive; without it, gain changes pump energy in.

Harness: the designed closed loop in free space with no external input (what the seed's law
realises exactly on a dynamics-free body, see test_law.py), integrated exactly (matrix
exponential) over each 2 ms physics step; gains change every 50 ms policy step.
"""

import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, find, given, settings
from hypothesis import strategies as st

import impedance_gym  # noqa: F401
from impedance_gym.control import ImpedanceGains
from impedance_gym.control.passivity import (
    EnergyTank,
    impedance_energy,
    passive_saturation,
    with_damping_ratio_at_least,
)

CAPACITY = 0.5  # J
POLICY_PERIOD, DT = 0.05, 0.002
BOUNDS = {"K": (10.0, 3000.0), "damping_ratio": (0.3, 2.0), "M": (0.1, 10.0)}  # UnitMass-v0's defaults

gain_triples = st.tuples(
    st.floats(*BOUNDS["K"]), st.floats(*BOUNDS["damping_ratio"]), st.floats(*BOUNDS["M"])
)  # fmt: skip
sequences = st.lists(gain_triples, min_size=2, max_size=30)
initial_states = st.tuples(st.floats(-0.05, 0.05), st.floats(-0.5, 0.5))


def peak_energy_excess(sequence, initial_state, tank):
    """max_t V(t) - (V(0) + capacity), for the gain ``sequence`` applied one per policy step."""
    state = np.array(initial_state)  # (q, qd); the virtual target is at rest at 0, so e = -q
    gains = ImpedanceGains.from_diagonal(*sequence[0], dim=1)
    start = impedance_energy(gains, -state[:1], -state[1:])
    peak = start
    for stiffness, zeta, inertia in sequence[1:]:
        requested = ImpedanceGains.from_diagonal(stiffness, zeta, inertia, dim=1)
        gains = tank.admit(gains, requested, -state[:1], -state[1:]) if tank else requested
        k, b, m = gains.stiffness[0, 0], gains.damping[0, 0], gains.inertia[0, 0]
        step = scipy.linalg.expm(np.array([[0.0, 1.0], [-k / m, -b / m]]) * DT)
        for _ in range(round(POLICY_PERIOD / DT)):
            before = impedance_energy(gains, -state[:1], -state[1:])
            state = step @ state
            after = impedance_energy(gains, -state[:1], -state[1:])
            if tank:
                tank.store(before - after)  # exactly what the damper dissipated in this step
            peak = max(peak, after)
    return peak - (start + CAPACITY)


@pytest.mark.slow
@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sequences, initial_states, st.floats(0.0, CAPACITY))
def test_with_the_tank_energy_never_exceeds_initial_plus_capacity(sequence, initial_state, tank_energy):
    tank = EnergyTank(CAPACITY, initial=tank_energy)
    assert peak_energy_excess(sequence, initial_state, tank) <= 1e-9 * CAPACITY
    assert 0.0 <= tank.energy <= CAPACITY


@pytest.mark.slow
def test_without_the_tank_some_gain_sequence_pumps_energy_in():
    counterexample = find(
        st.tuples(sequences, initial_states),
        lambda case: peak_energy_excess(case[0], case[1], tank=None) > 0.0,
        settings=settings(max_examples=2000, database=None, derandomize=True),
    )
    sequence, initial_state = counterexample
    assert peak_energy_excess(sequence, initial_state, None) > 0.0
    # The same sequence under the guard stays within the bound.
    assert peak_energy_excess(sequence, initial_state, EnergyTank(CAPACITY)) <= 1e-9 * CAPACITY


def test_admit_books_cost_and_scales_back_what_it_cannot_pay():
    tank = EnergyTank(1.0, initial=0.25)
    soft = ImpedanceGains.from_diagonal(100.0, 1.0, 1.0, dim=1)
    stiff = ImpedanceGains.from_diagonal(1100.0, 1.0, 1.0, dim=1)
    error, rate = np.array([0.05]), np.array([0.0])
    # Stiffening by 1000 N/m at 5 cm costs 1.25 J; the tank has 0.25 J: a fifth of the change goes through.
    admitted = tank.admit(soft, stiff, error, rate)
    assert admitted.stiffness[0, 0] == pytest.approx(300.0)
    assert tank.energy == 0.0
    # Softening gives the energy back (up to the capacity).
    assert tank.admit(admitted, soft, error, rate) is soft
    assert tank.energy == pytest.approx(0.25)
    with pytest.raises(ValueError, match="capacity must be positive and finite, got 0.0"):
        EnergyTank(0.0)
    with pytest.raises(ValueError, match=r"initial must be in \[0, capacity\], got 2.0"):
        EnergyTank(1.0, initial=2.0)


def test_env_reports_tank_energy_and_limits_stiffening():
    env = gym.make(  # no rate limit: the tank alone must refuse the stiffening
        "impedance_gym/Reach-v0", passivity="tank", tank_capacity=0.05, gains="variable_k", gain_rate_limit=None
    )
    env.reset(seed=0)
    layout = env.unwrapped.layout
    energies, stiffness = [], []
    for step in range(20):  # a large offset, then alternate the softest and the stiffest gains
        action = layout.encode(
            trajectory=np.r_[1.0, 0, 0, 0, 0, 0] if step < 2 else None, K=[3000.0] * 6 if step % 2 else [5.0] * 6
        )
        _, _, terminated, _, info = env.step(action)
        energies.append(info["tank_energy"])
        stiffness.append(info["K"][0])
        assert not terminated
    # Never above the capacity; below zero only as a debt the tank recorded (the saturated arm gained energy).
    assert all(e <= 0.05 for e in energies)
    assert min(energies) >= -env.unwrapped.arm.tank.largest_debt
    assert min(stiffness[1::2]) < 2000.0  # the tank refused part of some stiffening
    env.close()


def test_a_tank_in_debt_refuses_costly_changes_and_a_softening_pays_the_debt_back():
    tank = EnergyTank(1.0, initial=0.5)
    soft = ImpedanceGains.from_diagonal(100.0, 0.05, 1.0, dim=1)
    stiff = ImpedanceGains.from_diagonal(300.0, 0.05, 1.0, dim=1)
    error, rate = np.array([0.1]), np.array([0.0])
    tank.book(-2.0)  # the loop gained 2 J that no gain change paid for
    assert tank.energy == pytest.approx(-1.5) and tank.in_debt and tank.largest_debt == pytest.approx(1.5)
    assert tank.admit(soft, stiff, error, rate) is soft  # stiffening costs 1 J: refused outright
    assert tank.energy == pytest.approx(-1.5)
    # Softening 300 -> 100 N/m at 10 cm returns 1 J: admitted, and it pays the debt down.
    assert tank.admit(stiff, soft, error, rate) is soft
    assert tank.energy == pytest.approx(-0.5)
    tank.book(5.0)
    assert tank.energy == 1.0 and not tank.in_debt and tank.largest_debt == pytest.approx(1.5)
    tank.reset()
    assert tank.energy == 0.5 and tank.largest_debt == 0.0


def test_raising_the_damping_ratio_keeps_k_and_m_and_costs_the_tank_nothing():
    gains = ImpedanceGains.from_diagonal([400.0, 100.0], [0.05, 2.0], [4.0, 1.0])
    raised = with_damping_ratio_at_least(gains, 1.0)
    # B* = 2 zeta sqrt(K* M*): 2 * sqrt(1600) = 80 on the first axis; the second is above already.
    np.testing.assert_allclose(np.diag(raised.damping), [80.0, 2.0 * 2.0 * 10.0], rtol=1e-12)
    assert np.array_equal(raised.stiffness, gains.stiffness)
    assert np.array_equal(raised.inertia, gains.inertia)
    error, rate = np.array([0.1, -0.2]), np.array([0.3, 0.1])
    assert impedance_energy(raised, error, rate) == impedance_energy(gains, error, rate)
    assert with_damping_ratio_at_least(raised, 1.0) is raised


def test_passive_saturation_is_the_nearest_torque_in_range_that_feeds_the_loop_no_power():
    low, high = np.full(3, -10.0), np.full(3, 10.0)
    torque = np.array([32.0, -7.0, 15.0])
    clipped = np.clip(torque, low, high)  # differs from the command by (-22, 0, -5)
    dissipating = np.array([1.0, 0.5, -0.2])  # the clip's power 1 * -22 + 0.2 * 5 < 0: the clip is passive
    np.testing.assert_array_equal(passive_saturation(torque, low, high, dissipating), clipped)
    feeding = np.array([-0.4, 1.0, 0.5])  # the clip's power 8.8 - 2.5 > 0: it would feed the loop
    saturated = passive_saturation(torque, low, high, feeding)
    assert (saturated >= low).all() and (saturated <= high).all()
    assert feeding @ (saturated - torque) <= 1e-9
    # optimality (KKT of the convex problem min |tau - torque|^2 over the box and the half-space): tau is
    # clip(torque - mu feeding) for one mu >= 0, with the half-space's bound active
    free = (saturated > low + 1e-9) & (saturated < high - 1e-9) & (feeding != 0.0)
    assert free.any()
    mu = float(np.mean((torque[free] - saturated[free]) / feeding[free]))
    assert mu > 0.0
    np.testing.assert_allclose(saturated, np.clip(torque - mu * feeding, low, high), atol=1e-9)
    assert abs(feeding @ (saturated - torque)) <= 1e-9
    inside = np.array([3.0, -4.0, 9.0])
    np.testing.assert_array_equal(passive_saturation(inside, low, high, feeding), inside)  # nothing to saturate
    hopeless = np.array([-1.0, 0.0, 0.5])  # no torque in range feeds no power: the most dissipative one
    np.testing.assert_array_equal(passive_saturation(torque, low, high, hopeless), [10.0, -7.0, -10.0])


def test_a_tank_asked_for_no_change_leaves_a_saturating_constant_gain_loop_bit_for_bit():
    # The control: constant K* = 500 N/m, zeta 0.05, a 20 N push; M* = 2 kg against Lambda 20-60 kg clips
    # the torques, which puts the tank's books in debt. No gain change caused that, so the tank must not act.
    kwargs = {
        "gains": "variable_k",
        "ext_force_source": "ideal",
        "fixed_gains": {"K": [500.0] * 3 + [50.0] * 3, "damping_ratio": 0.05},
    }
    runs = {}
    for passivity in ("none", "tank"):
        env = gym.make("impedance_gym/Reach-v0", passivity=passivity, **kwargs)
        base = env.unwrapped
        obs, _ = env.reset(seed=1)
        action = base.layout.encode(K=[500.0] * 3 + [50.0] * 3)
        record = [obs]
        for step in range(60):
            base.set_external_wrench(np.r_[20.0, 0.0, 0.0, 0.0, 0.0, 0.0] if step < 10 else None)
            obs, _, _, _, info = env.step(action)
            record += [obs, info["K"], info["B"], info["M"], base.arm.tau_cmd.copy(), base.arm.tau_applied.copy()]
        runs[passivity] = (record, base.arm)
        env.close()
    tank = runs["tank"][1].tank
    assert tank.largest_debt > 0.0 and not tank.asked_to_change  # saturation drove it into debt; no change did
    assert runs["tank"][1].clipped_steps > 0
    for plain, guarded in zip(runs["none"][0], runs["tank"][0], strict=True):
        np.testing.assert_array_equal(plain, guarded)
