"""FeederInsert-v0 (issue 27): the vibrations, the formulas of its spec, its failures and its card, through gym.make."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.control.exceptions import ImpedanceGymError, InvalidTaskArgumentError
from impedance_gym.envs import task_card
from impedance_gym.envs.scenes.vibration import SHAKER_INERTIA
from impedance_gym.policies import PhaseSchedule, ScheduledPolicy, hand_schedule, scripted_policy
from impedance_gym.policies.scripted import FeederGuardedInsert

ENV_ID = "impedance_gym/FeederInsert-v0"
OMEGA = 2.0 * math.pi * 15.0


def fixed_env(K: float, zeta: float, M: float, **kwargs) -> gym.Env:
    """FeederInsert-v0 in gains='fixed' with these lateral gains (M* in kg, above the inertia floor), vertically
    5000 N/m, zeta 1, 16 kg (about Lambda_zz: the press)."""
    return gym.make(ENV_ID, gains="fixed",
                    fixed_gains={"K": [K, K, 5000.0] + [50.0] * 3, "damping_ratio": [zeta, zeta, 1.0] + [1.0] * 3,
                                 "M": [M, M, 16.0] + [0.1] * 3}, **kwargs)  # fmt: skip


def impedance(info: dict) -> float:
    """|Z(w)| = |K* - M* w^2 + i B* w| on x with the gains in force (N/m)."""
    return abs(info["K"][0] - info["M"][0] * OMEGA**2 + 1j * info["B"][0] * OMEGA)


def hold(env: gym.Env, steps: int) -> list[dict]:
    infos = []
    for _ in range(steps):
        infos.append(env.step(np.zeros(env.action_space.shape))[4])
    return infos


@pytest.mark.slow
def test_the_feeder_moves_the_fixture_on_an_exact_sinusoid_whatever_touches_it() -> None:
    env = gym.make(ENV_ID)
    env.reset(seed=3, options={"feeder_amplitude": 0.0006, "feeder_direction": 0.4, "feeder_phase": 1.0})
    base = env.unwrapped
    policy = ScheduledPolicy(env, PhaseSchedule(env, hand_schedule(env)))
    policy.reset()
    obs = base._observation()
    worst, touched = 0.0, False
    for _ in range(60):  # through the contact phase: the peg engaged in the moving hole
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        assert not terminated
        expected = base.shaker.expected(base.data.time)
        worst = max(worst, float(np.max(np.abs(base.feeder_offset()[:2] - expected))))
        touched = touched or info["touched"]
    assert touched and info["insertion_depth"] > 0.02
    # The engaged peg's ripple drives the undamped drive at its resonance: F t / (2 m w) = 0.3 µm for 30 N over
    # 2 s on 1e6 kg, i.e. 1e-3 of the 0.6 mm amplitude at most.
    assert worst < 1e-3 * 0.0006
    assert np.allclose(np.abs(base.shaker.amplitude), 0.0006 * np.abs([math.cos(0.4), math.sin(0.4)]))
    assert base.shaker.inertia.min() > SHAKER_INERTIA


@pytest.mark.parametrize(
    ("K", "zeta", "M", "low", "high"),
    [(5000.0, 1.0, 13.0, 1.0, 1.2), (2000.0, 0.5, 17.0, 1.0, 1.2), (5000.0, 2.0, 35.0, 1.2, 1.6)],
)
def test_free_motion_tracking_error_is_the_tool_vibration_over_the_impedance(K, zeta, M, low, high) -> None:
    """The error circle's radius against A / |Z(w)| (after 1 s: the fade-in's slow transient has decayed). Up to
    M* = 2 Lambda it is the formula within +20 %; at 4 Lambda 1.2-1.6 x the formula: the force feedback lags one
    physics step (0.19 rad at 15 Hz), and a heavy M* cancels most of the measured force with that lagging copy."""
    env = fixed_env(K, zeta, M)
    env.reset(seed=5, options={"disturbance_amplitude": 6.0})
    infos = hold(env, 40)
    radius = np.mean([info["tracking_error_step"] for info in infos[20:]])
    spread = np.std([info["tracking_error_step"] for info in infos[20:]])
    ratio = radius / (6.0 / impedance(infos[-1]))
    print(f"M* {infos[-1]['M'][0]:.1f} kg: radius {radius * 1e6:.1f} um, ratio to A/|Z| {ratio:.3f}")
    assert low <= ratio <= high, ratio
    assert spread < 0.05 * radius  # a circle: the same radius at every step
    assert not infos[-1]["touched"] and infos[-1]["tracking_violated"] == (infos[-1]["tracking_error_max"] > 8e-5)


def test_the_f_t_sensor_measures_the_tool_vibration() -> None:
    env = fixed_env(5000.0, 1.0, 13.0)
    env.reset(seed=5, options={"disturbance_amplitude": 7.0})
    infos = hold(env, 12)
    readings = [np.linalg.norm(info["ee_wrench"][:3]) for info in infos[6:]]
    assert np.allclose(readings, 7.0, rtol=0.05)  # a rotating force: its norm is A at every sample


@pytest.mark.slow
@pytest.mark.parametrize(("M", "low", "high"), [(7.0, 0.9, 1.5), (13.0, 0.8, 1.3), (35.0, 0.3, 0.8)])
def test_engaged_step_mean_lateral_force_is_the_vibration_through_the_impedance(M, low, high) -> None:
    """The step-mean lateral contact force of a peg pressed home in the moving hole against (2 / pi) a |Z(w)|:
    near it for a light M* (the walls much stiffer than the arm), below it for a heavy one (the walls' own
    compliance is then in series)."""
    env = fixed_env(500.0, 1.0, M, jam_force=1000.0)
    env.reset(seed=7, options={"disturbance_amplitude": 0.0, "feeder_amplitude": 0.0005})
    policy = FeederGuardedInsert(env)
    policy.reset()
    obs = env.unwrapped._observation()
    infos = []
    for _ in range(70):
        obs, *_, info = env.step(policy.predict(obs)[0])
        infos.append(info)
    assert infos[-1]["insertion_depth"] > 0.03
    measured = np.median([info["lateral_force_mean"] for info in infos[-20:]])
    ratio = measured / (2.0 / math.pi * 0.0005 * impedance(infos[-1]))
    print(f"M* {infos[-1]['M'][0]:.1f} kg: step-mean {measured:.1f} N, ratio to (2/pi) a |Z| {ratio:.3f}")
    assert low <= ratio <= high, ratio


def test_the_vibrations_are_not_observed_before_contact() -> None:
    env = gym.make(ENV_ID)
    observations = []
    for a in (0.00045, 0.00065):
        obs, _ = env.reset(seed=9, options={"feeder_amplitude": a, "disturbance_amplitude": 8.0})
        run = [obs]
        for _ in range(5):  # the peg is 5 cm above the hole: no contact yet
            obs, *_, info = env.step(np.zeros(env.action_space.shape))
            run.append(obs)
        assert not info["touched"]
        observations.append(np.array(run))
    np.testing.assert_array_equal(observations[0], observations[1])


def test_a_jam_ends_the_episode_and_is_paid_as_a_divergence() -> None:
    env = fixed_env(5000.0, 2.0, 35.0, jam_force=5.0)
    obs, _ = env.reset(seed=2, options={"disturbance_amplitude": 0.0, "feeder_amplitude": 0.0006})
    policy = FeederGuardedInsert(env)
    policy.reset()
    for step in range(80):  # noqa: B007  (the step is read after the loop)
        obs, reward, terminated, _, info = env.step(policy.predict(obs)[0])
        if terminated:
            break
    assert terminated and info["jammed"] and not info["is_success"] and info["lateral_force_mean"] > 5.0
    base = env.unwrapped
    assert reward == pytest.approx(base.worst_step_reward() * (base.episode_steps - (step + 1) + 1))
    assert info["reward/jammed"] == reward


def test_a_tracking_violation_costs_the_penalty_and_the_success() -> None:
    env = fixed_env(500.0, 0.5, 7.0)  # light: the error circle is A / 6e4 N/m, 0.15 mm at 9 N
    env.reset(seed=4, options={"disturbance_amplitude": 9.0})
    infos = hold(env, 10)
    assert infos[-1]["tracking_violated"] and infos[-1]["reward/tracking"] == -5.0
    assert not infos[-1]["is_success"]


def test_a_seed_draws_v0s_hole_estimate_then_the_vibrations() -> None:
    env = gym.make(ENV_ID)
    v0 = gym.make("impedance_gym/PegInHole-v0", hole_randomisation=0.0, hole_position_noise=0.0005,
                  clearance=0.0001)  # fmt: skip
    env.reset(seed=13)
    v0.reset(seed=13)
    np.testing.assert_allclose(env.unwrapped.hole_estimate, v0.unwrapped.hole_estimate, atol=1e-12)
    a, A = env.unwrapped.feeder_amplitude, env.unwrapped.disturbance_amplitude
    assert 0.00045 <= a <= 0.00065 and 6.0 <= A <= 11.0
    env.reset(seed=13)
    assert (env.unwrapped.feeder_amplitude, env.unwrapped.disturbance_amplitude) == (a, A)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"feeder_amplitude": (0.001, 0.0005)}, "feeder_amplitude"), ({"jam_force": 0.0}, "jam_force"),
     ({"tracking_tolerance": -1.0}, "tracking_tolerance"), ({"feeder_freq": 300.0}, "feeder_freq")],
)  # fmt: skip
def test_bad_arguments_are_typed_errors(kwargs, message) -> None:
    with pytest.raises(InvalidTaskArgumentError, match=message):
        gym.make(ENV_ID, **kwargs)


def test_bad_reset_options_are_typed_errors_and_change_nothing() -> None:
    env = gym.make(ENV_ID)
    env.reset(seed=1)
    before = (env.unwrapped.feeder_amplitude, env.unwrapped.disturbance_amplitude, env.unwrapped.data.time)
    for options, message in (({"feeder_amplitud": 0.001}, "valid keys"), ({"feeder_phase": float("nan")}, "finite"),
                             ({"disturbance_amplitude": -1.0}, ">= 0")):  # fmt: skip
        with pytest.raises(InvalidTaskArgumentError, match=message) as raised:
            env.reset(seed=2, options=options)
        assert isinstance(raised.value, ImpedanceGymError) and isinstance(raised.value, ValueError)
        assert (env.unwrapped.feeder_amplitude, env.unwrapped.disturbance_amplitude, env.unwrapped.data.time) == before


def test_the_card_names_a_force_aware_trajectory_with_a_search_space() -> None:
    card = task_card(ENV_ID)
    assert card.scripted_policy == card.force_aware_trajectory == "impedance_gym.policies.scripted:FeederGuardedInsert"
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    policy = scripted_policy(env)
    assert isinstance(policy, FeederGuardedInsert)
    for name, bounds in FeederGuardedInsert.SEARCH_SPACE.items():
        low, high = bounds[:2]
        assert low <= getattr(policy, name) <= high, name
    # It leaves every gain slice at the env's fixed gains (clipped to the bounds), so a schedule can overwrite them.
    action = policy.action(env.unwrapped._observation())
    fixed = env.unwrapped.layout.encode()
    np.testing.assert_array_equal(action[6:], fixed[6:])
    schedule = ScheduledPolicy(env, PhaseSchedule(env, hand_schedule(env)))
    assert schedule.schedule.params.contact_threshold > 11.0  # above the tool vibration's F/T reading


@pytest.mark.slow
def test_the_hand_schedule_inserts_where_the_heavy_and_the_light_fixed_gains_fail() -> None:
    """One draw (A = 9 N, a = 0.55 mm), the predicted failure of each fixed extreme: the schedule's free gains held
    throughout jam the part, its contact gains held throughout violate the tracking tolerance."""
    env = gym.make(ENV_ID)
    outcomes = {}
    for name in ("hand", "heavy", "light"):
        if name == "hand":
            params = hand_schedule(env)
        else:
            params_hand = hand_schedule(env)
            phase = params_hand.free if name == "heavy" else params_hand.contact
            params = type(params_hand)(free=phase, contact=phase, contact_threshold=params_hand.contact_threshold)
        policy = ScheduledPolicy(env, PhaseSchedule(env, params))
        obs, _ = env.reset(seed=1001, options={"disturbance_amplitude": 9.0, "feeder_amplitude": 0.00055})
        policy.reset()
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            done = terminated or truncated
        outcomes[name] = info
    assert outcomes["hand"]["is_success"]
    assert outcomes["heavy"]["jammed"] and not outcomes["heavy"]["tracking_violated"]
    assert outcomes["light"]["tracking_violated"] and not outcomes["light"]["jammed"]


@pytest.mark.parametrize("env_id", ["impedance_gym/FeederInsert-v0", "impedance_gym/Polish-v0"])
def test_a_cartesian_only_task_refuses_joint_space_before_it_builds(env_id):
    from impedance_gym.envs.robosuite_env import UnsupportedSpaceError

    with pytest.raises(UnsupportedSpaceError, match=r"space must be one of \['cartesian'\], got 'joint'"):
        gym.make(env_id, space="joint")
    with pytest.raises(ValueError):  # a ValueError, as every bad argument
        gym.make(env_id, space="joint")
