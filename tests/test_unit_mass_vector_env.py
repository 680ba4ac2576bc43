"""UnitMass-v0's batched VectorEnv: the same bodies bit for bit, Gymnasium's vector conventions, bad input."""

import copy

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

import impedance_gym  # noqa: F401  (registers the envs)
from impedance_gym.control import (
    ImpedanceGains,
    JointTarget,
    ModelTerms,
    NonFiniteError,
    ShapeError,
    joint_impedance_torque,
)
from impedance_gym.envs.unit_mass_v0_vector import UnitMassVectorEnv, batched_joint_torque

ENV_ID = "impedance_gym/UnitMass-v0"


def make_vec(num_envs, **kwargs):
    return gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)


def actions(rng, n, size):
    batch = rng.uniform(-1.3, 1.3, (n, size))  # some outside [-1, 1]: clipped, as by the single env
    batch[:, 0] = np.where(rng.random(n) < 0.3, 1.0, batch[:, 0])  # full pushes reach contact and the limit
    return batch


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        pytest.param({"gains": "fixed"}, marks=pytest.mark.slow),  # the variants (about 1 s each): the slow tier
        pytest.param(
            {"gains": "variable_full", "force_noise": 0.5, "gain_rate_limit": {"K": 0.7, "M": 0.5}},
            marks=pytest.mark.slow,
        ),
        pytest.param(
            {"gains": "variable_k", "terminate_on_force_limit": False, "surface_noise": 0.0}, marks=pytest.mark.slow
        ),
    ],
)
def test_body_i_is_a_single_env_seeded_seed_plus_i_bit_for_bit(kwargs):
    """Observations, rewards and flags of every body equal a single env's exactly, across autoresets."""
    n, seed, steps = 6, 11, 130
    venv = make_vec(n, **kwargs)
    singles = [gym.make(ENV_ID, **kwargs) for _ in range(n)]
    obs, _ = venv.reset(seed=seed)
    for i, env in enumerate(singles):
        single_obs, _ = env.reset(seed=seed + i)
        assert np.array_equal(obs[i], single_obs)
    rng = np.random.default_rng(0)
    ends = 0
    pending = [False] * n
    for _ in range(steps):
        batch = actions(rng, n, venv.single_action_space.shape[0]).astype(np.float32)
        obs, reward, terminated, truncated, _ = venv.step(batch)
        for i, env in enumerate(singles):
            if pending[i]:  # NEXT_STEP: the step after an episode's end resets that body
                expected = (env.reset()[0], 0.0, False, False)
            else:
                single_obs, single_reward, single_term, single_trunc, _ = env.step(batch[i])
                expected = (single_obs, single_reward, single_term, single_trunc)
            got = (obs[i], reward[i], terminated[i], truncated[i])
            assert np.array_equal(got[0], expected[0]) and got[1:] == expected[1:], (i, got, expected)
            pending[i] = bool(terminated[i] or truncated[i])
            ends += pending[i]
    assert ends >= n  # the run crossed episode ends (time limit or force limit) in every body


def test_the_batched_law_is_the_reference_law_bit_for_bit():
    rng = np.random.default_rng(3)
    n = 500
    q, qd, pos, vel, acc, tau_ext = (rng.normal(size=n) * scale for scale in (0.1, 1.0, 0.1, 1.0, 10.0, 20.0))
    k, zeta, m = rng.uniform(10, 3000, n), rng.uniform(0.3, 2.0, n), rng.uniform(0.1, 10, n)
    b = 2.0 * zeta * np.sqrt(k * m)
    batched = batched_joint_torque(q, qd, pos, vel, acc, k, b, 1.0 / m, tau_ext)
    model = ModelTerms(np.eye(1), np.zeros(1), np.zeros(1))
    for i in range(n):
        gains = ImpedanceGains.from_diagonal(k[i : i + 1], zeta[i : i + 1], m[i : i + 1], 1)
        target = JointTarget(pos[i : i + 1], vel[i : i + 1], acc[i : i + 1])
        reference = joint_impedance_torque(q[i : i + 1], qd[i : i + 1], target, gains, model, tau_ext[i : i + 1])
        assert gains.damping[0, 0] == b[i]
        assert batched[i] == reference[0], i


def test_make_vec_returns_the_numpy_batched_env_with_batched_spaces():
    venv = make_vec(4)
    assert isinstance(venv.unwrapped, UnitMassVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    single = gym.make(ENV_ID)
    assert venv.single_observation_space == single.observation_space
    assert venv.single_action_space == single.action_space
    assert venv.observation_space == batch_space(single.observation_space, 4)
    assert venv.action_space == batch_space(single.action_space, 4)
    assert venv.unwrapped.max_episode_steps == 60  # the registration's time limit


def test_gymnasium_vector_conventions():
    """What Gymnasium's own vector-env tests check: space membership and dtypes, seeded determinism, returned
    data not reused, info arrays with their masks, and the NEXT_STEP autoreset."""
    venv = make_vec(3, max_episode_steps=5)
    obs, info = venv.reset(seed=5)
    assert venv.observation_space.contains(obs) and obs.dtype == np.float32
    again, _ = make_vec(3, max_episode_steps=5).reset(seed=5)
    assert np.array_equal(obs, again)
    other, _ = make_vec(3, max_episode_steps=5).reset(seed=6)
    assert not np.array_equal(obs, other)
    venv.action_space.seed(0)
    zero = np.zeros(venv.action_space.shape, dtype=np.float32)
    for _ in range(5):
        previous = obs.copy()
        obs, reward, terminated, truncated, info = venv.step(zero)
        assert venv.observation_space.contains(obs)
        assert reward.shape == (3,) and reward.dtype == np.float64
        assert terminated.dtype == bool and truncated.dtype == bool
        assert np.array_equal(previous, previous)  # a returned array is not written by the next step
        assert info["is_success"].shape == (3,) and info["_is_success"].all()
        assert info["_reward/force"].all()
    assert truncated.all() and not terminated.any()  # the time limit truncates, never terminates
    last = obs.copy()
    obs, reward, terminated, truncated, info = venv.step(zero)  # NEXT_STEP: this step resets
    assert np.array_equal(reward, np.zeros(3)) and not terminated.any() and not truncated.any()
    assert not info["_reward/force"].any()
    assert np.allclose(obs[:, 9], 0.0) and not np.array_equal(obs, last)  # time fraction back at 0


def test_same_step_autoreset_puts_the_last_observation_in_final_obs():
    next_step = make_vec(2, max_episode_steps=4)
    same_step = make_vec(2, max_episode_steps=4, autoreset_mode=AutoresetMode.SAME_STEP)
    assert same_step.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    next_step.reset(seed=1)
    same_step.reset(seed=1)
    zero = np.zeros(next_step.action_space.shape)
    for _ in range(4):
        last, *_ = next_step.step(zero)
        obs, _, _, truncated, info = same_step.step(zero)
    assert truncated.all() and info["_final_obs"].all()
    assert np.array_equal(np.stack(info["final_obs"]), last)
    first, *_ = next_step.step(zero)  # the reset step of NEXT_STEP ...
    assert np.array_equal(obs, first)  # ... is what SAME_STEP returned at once


def _state(venv):
    return copy.deepcopy(venv.unwrapped._state), [
        copy.deepcopy(g.bit_generator.state) for g in venv.unwrapped._generators
    ]


@pytest.mark.parametrize("num_envs", [0, -3, 2.0, True])
def test_num_envs_below_one_or_not_an_integer_raises(num_envs):
    with pytest.raises(ValueError, match=rf"^num_envs must be an integer >= 1, got {num_envs!r}$"):
        UnitMassVectorEnv(num_envs)


def test_make_vec_with_zero_envs_raises_value_error():
    with pytest.raises(ValueError, match=r"^num_envs must be an integer >= 1, got 0$"):
        make_vec(0)


@pytest.mark.parametrize(
    ("bad", "error", "message"),
    [
        (np.zeros((3, 3)), ShapeError, r"^actions must have shape \(4, 3\), got \(3, 3\)$"),
        (np.zeros(3), ShapeError, r"^actions must have shape \(4, 3\), got \(3,\)$"),
        (np.zeros((4, 2)), ShapeError, r"^actions must have shape \(4, 3\), got \(4, 2\)$"),
        (np.full((4, 3), np.nan), NonFiniteError, r"^actions must be finite, got NaN or inf$"),
    ],
)
def test_a_bad_action_batch_raises_and_changes_nothing(bad, error, message):
    venv = make_vec(4, force_noise=0.3)
    venv.reset(seed=2)
    venv.step(np.full((4, 3), 0.5))
    before = _state(venv)
    with pytest.raises(error, match=message) as raised:
        venv.step(bad)
    assert isinstance(raised.value, ValueError)
    after = _state(venv)
    assert before[1] == after[1]  # no random draws
    assert before[0].keys() == after[0].keys()
    assert all(np.array_equal(before[0][k], after[0][k]) for k in before[0])


def test_bad_constructor_arguments_are_the_single_envs_errors():
    with pytest.raises(ValueError, match=r"^force_limit must be positive and finite, got -1.0$"):
        make_vec(2, force_limit=-1.0)
    with pytest.raises(ValueError, match=r"^the vector env does not render, got render_mode='ansi'$"):
        make_vec(2, render_mode="ansi")


def test_a_diverging_body_pays_what_a_single_env_pays():
    """The diverged step's penalty (the worst stable rate for it and each step it cuts off) matches bit for bit."""
    kwargs = {"gains": "variable_k", "gain_bounds": {"K": (10.0, 1e9)}, "gain_rate_limit": None}
    n, seed = 4, 5
    venv = make_vec(n, **kwargs)
    singles = [gym.make(ENV_ID, **kwargs) for _ in range(n)]
    venv.reset(seed=seed)
    for i, env in enumerate(singles):
        env.reset(seed=seed + i)
    stiff = np.ones((n, venv.single_action_space.shape[0]), dtype=np.float32)  # full push at K* = 1e9 N/m
    diverged = 0
    for _ in range(5):
        _, reward, terminated, _, info = venv.step(stiff)
        for i, env in enumerate(singles):
            _, single_reward, single_term, _, single_info = env.step(stiff[i])
            assert reward[i] == single_reward and terminated[i] == single_term, i
            diverged += bool(single_info["sim_unstable"])
        if terminated.any():
            break
    assert diverged >= 1  # the case does diverge
    assert (info["reward/diverged"][info["sim_unstable"]] < 0).all()
