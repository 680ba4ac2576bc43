"""impedance_gym/UnitMass-v1: the two 15 Hz vibrations against the impedance's analytic response, failures, the gap.

The analytic claims (module docstring of ``envs/unit_mass_v1.py``): in free motion the tracking error is
``A / |Z(w)|``, ``Z(w) = K* - M* w^2 + i B* w``; pressed on the vibrating wall the force ripples by
``a |Z| |Z_w| / |Z + Z_w|``. The simulation (semi-implicit Euler at 500 Hz) is held to them within 8 %.
"""

import collections

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.control.exceptions import InvalidTaskArgumentError
from impedance_gym.policies import scripted_policy
from impedance_gym.policies.schedules import PhaseSchedule, ScheduledPolicy, hand_schedule

ENV_ID = "impedance_gym/UnitMass-v1"
OMEGA = 2.0 * np.pi * 15.0
M_STAR = 0.1
WALL = 1e4 + 1j * OMEGA * 10.0  # the wall's impedance: 1e4 N/m, 10 N·s/m
ANALYTIC_TOL = 0.08


def impedance(K: float, zeta: float) -> complex:
    return K - M_STAR * OMEGA**2 + 1j * 2.0 * zeta * np.sqrt(K * M_STAR) * OMEGA


def half_range(values: list[float]) -> float:
    return 0.5 * (max(values) - min(values))


@pytest.mark.parametrize(("K", "zeta"), [(100.0, 2.0), (300.0, 0.5), (1000.0, 1.0), (3000.0, 2.0)])
def test_free_motion_tracking_error_is_the_disturbance_over_the_impedance(K, zeta):
    env = gym.make(ENV_ID, gains="fixed", fixed_gains={"K": K, "damping_ratio": zeta}, tracking_tolerance=1.0)
    env.unwrapped.record_substeps = True
    env.reset(seed=0, options={"disturbance_amplitude": 2.0, "vibration_amplitude": 0.0})
    errors = []
    for step in range(30):  # the goal held still, far from the wall; the ramp is over by step 6
        env.step(np.zeros(1))
        if step >= 16:
            errors += [s.target.position[0] - s.q for s in env.unwrapped.substeps]
    assert half_range(errors) == pytest.approx(2.0 / abs(impedance(K, zeta)), rel=ANALYTIC_TOL)


@pytest.mark.parametrize(("K", "zeta"), [(100.0, 2.0), (300.0, 0.5), (1000.0, 1.0), (3000.0, 2.0)])
def test_contact_force_ripple_is_the_vibration_through_body_and_wall_in_series(K, zeta):
    env = gym.make(ENV_ID, gains="fixed", fixed_gains={"K": K, "damping_ratio": zeta})
    env.unwrapped.record_substeps = True
    env.reset(seed=0, options={"disturbance_amplitude": 0.0, "vibration_amplitude": 0.001, "surface_position": 0.1})
    goal = 0.1 + 10.0 / K
    forces = []
    for step in range(60):
        env.step(np.array([np.clip((goal - env.unwrapped.state["goal"]) / 0.02, -1.0, 1.0)]))
        if step >= 40:
            forces += [s.tau_ext[0] for s in env.unwrapped.substeps]
    Z = impedance(K, zeta)
    assert half_range(forces) == pytest.approx(0.001 * abs(Z) * abs(WALL) / abs(Z + WALL), rel=ANALYTIC_TOL)


def test_the_disturbance_ends_at_the_first_touch():
    env = gym.make(ENV_ID, gains="fixed", fixed_gains={"K": 3000.0, "damping_ratio": 2.0})
    env.unwrapped.record_substeps = True
    obs, _ = env.reset(seed=3, options={"disturbance_amplitude": 3.0, "vibration_amplitude": 0.0})
    policy = scripted_policy(env)
    policy.reset()
    touched = False
    for _ in range(60):
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        if touched:  # every physics step after the touch: tau_ext is the wall's force alone
            for sample in env.unwrapped.substeps:
                assert sample.tau_ext[0] == pytest.approx(env.unwrapped._wall_force(sample.q, sample.qd), abs=1e-12)
        touched = touched or info["touched"]
        if terminated or truncated:
            break
    assert touched and info["is_success"]


def test_a_tracking_violation_costs_the_penalty_on_each_violating_step_and_loses_success():
    env = gym.make(ENV_ID, gains="fixed", fixed_gains={"K": 50.0, "damping_ratio": 0.5})
    env.reset(seed=0, options={"disturbance_amplitude": 4.0})
    violations, truncated = 0, False
    while not truncated:  # the goal held far from the wall: free motion for the whole episode
        _, reward, terminated, truncated, info = env.step(np.zeros(1))
        assert not terminated
        violations += info["reward/tracking"] == -5.0
        assert reward == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward/")), rel=1e-12)
    # |Z| = 881 N/m: 4 N / |Z| = 4.5 mm once the 0.3 s ramp is past
    assert violations >= 70 and info["tracking_violated"] and info["tracking_error_max"] > 0.004
    assert info["failure"] is None and not info["is_success"]


def test_the_force_limit_is_a_failure_that_never_pays_better_than_going_on():
    env = gym.make(ENV_ID, gains="fixed", fixed_gains={"K": 3000.0, "damping_ratio": 2.0})
    env.reset(seed=0, options={"surface_position": 0.1, "disturbance_amplitude": 0.0})
    total, terminated, step = 0.0, False, 0
    while not terminated:  # full speed into the wall
        _, reward, terminated, _, info = env.step(np.ones(1))
        total += reward
        step += 1
    assert info["failure"] == "force_limit" and info["peak_contact_force"] > 25.0
    horizon = env.unwrapped.episode_steps  # 80, as registered
    assert reward == pytest.approx(env.unwrapped.worst_step_reward() * (horizon - step + 1), rel=1e-12)
    assert total < env.unwrapped.worst_step_reward() * (horizon - 10)  # as bad as the worst stable rate throughout


def test_a_seed_draws_v0s_surface_then_the_vibrations():
    v0 = gym.make("impedance_gym/UnitMass-v0", surface_range=(0.28, 0.32))  # v1's default range
    v1 = gym.make(ENV_ID)
    for seed in range(5):
        _, info0 = v0.reset(seed=seed)
        _, info1 = v1.reset(seed=seed)
        assert info1["surface_position"] == info0["surface_position"]
        assert 1.0 <= info1["disturbance_amplitude"] <= 4.0 and 0.0005 <= info1["vibration_amplitude"] <= 0.0015


def test_passes_gymnasiums_env_checker():
    check_env(gym.make(ENV_ID).unwrapped, skip_render_check=True)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"vibration_amplitude": (0.0, 0.09)}, r"vibration_amplitude must lie within \[0.0, 0.05\]"),
        ({"vibration_amplitude": (0.0, 0.04), "surface_range": (0.03, 0.05)}, "must stay below the nearest surface"),
        ({"disturbance_amplitude": (3.0, 1.0)}, "low <= high"),
        ({"tracking_tolerance": 0.0}, "tracking_tolerance must be positive"),
        ({"disturbance_freq": -1.0}, "disturbance_freq must be positive"),
    ],
)
def test_bad_arguments_are_typed_errors(kwargs, message):
    with pytest.raises(InvalidTaskArgumentError, match=message):
        gym.make(ENV_ID, **kwargs)


def test_unknown_reset_options_raise_and_name_the_valid_ones():
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError, match="valid keys are .*'disturbance_amplitude'"):
        env.reset(seed=0, options={"amplitude": 1.0})


def run(env: gym.Env, policy, episodes: int, **options) -> tuple[float, collections.Counter]:
    """Success rate and a count of how episodes went wrong (``tracking``, ``force_limit`` or None)."""
    successes, failures = [], collections.Counter()
    for seed in range(episodes):
        obs, _ = env.reset(seed=1000 + seed, options=options or None)
        policy.reset()
        while True:
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            if terminated or truncated:
                break
        successes.append(info["is_success"])
        failures["tracking" if info["tracking_violated"] else info["failure"]] += 1
    return float(np.mean(successes)), failures


@pytest.mark.parametrize(("K", "zeta"), [(200.0, 2.0), (1000.0, 2.0), (3000.0, 2.0)])
def test_without_the_vibrations_the_guarded_press_succeeds_at_any_fixed_gains(K, zeta):
    # The control: the scripted trajectory itself does not favour a stiffness.
    env = gym.make(ENV_ID, gains="fixed", fixed_gains={"K": K, "damping_ratio": zeta})
    success, _ = run(env, scripted_policy(env), 10, disturbance_amplitude=0.0, vibration_amplitude=0.0)
    assert success == 1.0


@pytest.mark.slow  # 5.6-7.3 s on 2 shared cores
def test_the_hand_schedule_beats_soft_and_stiff_fixed_gains_for_the_predicted_reasons():
    soft = gym.make(ENV_ID, gains="fixed", fixed_gains={"K": 300.0, "damping_ratio": 0.5})
    stiff = gym.make(ENV_ID, gains="fixed", fixed_gains={"K": 3000.0, "damping_ratio": 2.0})
    scheduled = gym.make(ENV_ID)
    soft_success, soft_failures = run(soft, scripted_policy(soft), 20)
    stiff_success, stiff_failures = run(stiff, scripted_policy(stiff), 20)
    hand_success, hand_failures = run(
        scheduled, ScheduledPolicy(scheduled, PhaseSchedule(scheduled, hand_schedule(scheduled))), 20
    )
    assert soft_failures["tracking"] >= 18 and soft_success <= 0.1  # |Z| = 783 N/m: A / |Z| > 1 mm for A > 0.8 N
    assert stiff_failures[None] == 20 and stiff_success == 0.0  # no failure, but the ripple leaves the band
    assert hand_success == 1.0 and hand_failures[None] == 20


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        pytest.param({"gains": "fixed", "fixed_gains": {"K": 3000.0, "damping_ratio": 2.0}}, marks=pytest.mark.slow),
        pytest.param({"force_noise": 0.3}, marks=pytest.mark.slow),
    ],  # the default in the fast tier, the variants (about 1.5 s each) in the slow one
)
def test_body_i_of_the_vector_env_is_a_single_env_seeded_seed_plus_i_bit_for_bit(kwargs):
    """Observations, rewards, flags and v1's info of every body equal a single env's exactly, across autoresets
    (failures by tracking and by the force limit, and time limits)."""
    n, seed, steps = 6, 3, 150
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    singles = [gym.make(ENV_ID, **kwargs) for _ in range(n)]
    obs, _ = venv.reset(seed=seed)
    for i, env in enumerate(singles):
        assert np.array_equal(obs[i], env.reset(seed=seed + i)[0])
    rng = np.random.default_rng(0)
    pending, ends = [False] * n, collections.Counter()
    for _ in range(steps):
        batch = rng.uniform(-0.6, 1.0, (n, venv.single_action_space.shape[0])).astype(np.float32)
        obs, reward, terminated, truncated, info = venv.step(batch)
        for i, env in enumerate(singles):
            if pending[i]:  # NEXT_STEP: the step after an episode's end resets that body
                expected, single_info = (env.reset()[0], 0.0, False, False), None
            else:
                single_obs, single_reward, single_term, single_trunc, single_info = env.step(batch[i])
                expected = (single_obs, single_reward, single_term, single_trunc)
            got = (obs[i], reward[i], terminated[i], truncated[i])
            assert np.array_equal(got[0], expected[0]) and got[1:] == expected[1:], (i, got, expected)
            if single_info is not None:
                for key in ("touched", "tracking_error_max", "tracking_violated", "is_success"):
                    assert info[key][i] == single_info[key], key
                assert info["task_failed"][i] == (single_info["failure"] is not None)
                if single_term or single_trunc:
                    ends[single_info["failure"] if single_term else "time limit"] += 1
                    ends["tracking"] += single_info["tracking_violated"]
            pending[i] = bool(terminated[i] or truncated[i])
    assert sum(ends.values()) >= n and (ends["tracking"] or ends["force_limit"])
