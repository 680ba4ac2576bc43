"""Physics fidelity through ``gym.make`` (issue 10): the env is the impedance it says it is, in every task.

1. The spring-wrench bound (``max_spring_wrench``) replaces the fixed 5 cm / 0.3 rad virtual-target clamp:
   a constant push deflects the arm by F/K* (within 3 %), the ringing has the designed frequency and damping
   ratio (within 10 %), and a bound that is set does limit the spring's wrench.
2. No fluid drag in the scenes; the ``mujoco`` and ``pinocchio`` model sources give the same ``tau_cmd``.
3. The inertia action moves M* in contact.
4. One ``peak_contact_force`` key, a ``force_limit`` attribute, the episode length from the time limit.
5. Only real simulation failures are ``sim_unstable``; a fresh ``ee_wrench``; diverging never pays.
"""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import impedance_gym  # noqa: F401  (registers the ids)
from impedance_gym.control import cartesian_impedance_torque, joint_impedance_torque
from impedance_gym.control.exceptions import InvalidGainsError, NonFiniteError, ShapeError
from impedance_gym.envs import ENVIRONMENTS
from impedance_gym.envs.action_space import GAINS_MODES
from impedance_gym.envs.dynamics.pinocchio_model import build_pinocchio_model
from impedance_gym.eval.physics.check import (
    ROBOSUITE_AIR,
    arm_ids,
    contact_inertia,
    model_source_difference,
    push_response,
    ringing,
    steady_deflection_ratio,
)

ALL_IDS = [row.id for row in ENVIRONMENTS]
REACH = "impedance_gym/Reach-v0"
UNIT_MASS = "impedance_gym/UnitMass-v0"
UNIT_MASS_IDS = (UNIT_MASS, "impedance_gym/UnitMass-v1")  # one numpy body: no robot, space or model
STATIC_TOL, DYNAMIC_TOL, MODEL_TOL = 0.03, 0.10, 1e-4


class DefaultEnvs:
    """``gym.make(env_id)`` with no keyword arguments, built once per id for this module (a robosuite scene costs
    0.2-0.5 s to build). Every test that takes one resets it first; reset clears the external wrench and any
    divergence (test_env_conformance's module-scoped env relies on the same)."""

    def __init__(self) -> None:
        self.envs: dict[str, gym.Env] = {}

    def __call__(self, env_id: str) -> gym.Env:
        if env_id not in self.envs:
            self.envs[env_id] = gym.make(env_id)
        return self.envs[env_id]


@pytest.fixture(scope="module")
def default_env():
    envs = DefaultEnvs()
    yield envs
    for env in envs.envs.values():
        env.close()


# -- 1. the spring-wrench bound ----------------------------------------------------------------------------
@pytest.mark.parametrize("stiffness", [50.0, 150.0, 500.0, 2000.0])
def test_a_constant_push_deflects_by_force_over_stiffness(stiffness):
    """10 N along x, zeta 1, M* 4 kg: on main the 5 cm clamp made K* = 50 and 150 creep far past F/K*."""
    assert steady_deflection_ratio(stiffness) == pytest.approx(1.0, abs=STATIC_TOL)


@pytest.mark.slow
def test_ringing_has_the_designed_frequency_and_damping_ratio():
    """K* = 100 N/m, M* = 8 kg (the Panda's Lambda_xx here is over 2.5 times that), zeta = 0.05."""
    env = gym.make(REACH)
    env.reset(seed=0)
    assert env.unwrapped.inertia_scale[0] > 2.5 * 8.0  # M* far from the arm's own inertia
    env.close()
    frequency, damping = ringing(100.0, 8.0, 0.05)
    assert frequency == pytest.approx(1.0, abs=DYNAMIC_TOL)
    assert damping == pytest.approx(1.0, abs=DYNAMIC_TOL)


def test_the_default_bound_does_not_bite_at_the_softest_gains_under_20_N_and_2_Nm():
    """K* at the bounds' low (50 N/m, 5 N·m/rad): the 20 N and 2 N·m push needs 0.4 m and 0.4 rad of spring,
    within (40 N, 4 N·m) / K*: the target never moves from where zero actions hold it."""
    soft = {"K": [50.0] * 3 + [5.0] * 3, "damping_ratio": 1.0, "M": [4.0] * 3 + [0.1] * 3}
    env = gym.make(REACH, gains="fixed", ext_force_source="ideal", max_episode_steps=-1, fixed_gains=soft)
    env.reset(seed=0)
    arm = env.unwrapped.arm
    start_p, start_r = arm.target.position.copy(), arm.target.rotation.copy()
    env.unwrapped.set_external_wrench(np.array([20.0, 0.0, 0.0, 0.0, 0.0, 2.0]))
    for _ in range(40):
        *_, terminated, _, info = env.step(np.zeros(env.action_space.shape))
        assert not terminated
    np.testing.assert_allclose(arm.target.position, start_p, atol=1e-12)
    np.testing.assert_allclose(arm.target.rotation, start_r, atol=1e-12)
    assert info["ee_pos"][0] - start_p[0] > 0.3  # it did swing most of the 0.4 m out
    env.close()


def test_a_set_bound_limits_the_spring_wrench():
    """max_spring_wrench = 5 N against a 10 N push at K* = 150: the spring cannot hold it, the arm gives way."""
    bound = 5.0
    _, x = push_response(150.0, 4.0, 1.0, seconds=3.0, max_spring_wrench=(bound, 4.0))
    assert x[-1] > 3 * 10.0 / 150.0  # far past F/K*: the bounded spring does not hold the push
    env = gym.make(REACH, gains="fixed", ext_force_source="ideal", max_spring_wrench=(bound, 4.0),
                   fixed_gains={"K": [150.0] * 3 + [50.0] * 3, "M": [4.0] * 3 + [0.1] * 3})  # fmt: skip
    env.reset(seed=0)
    arm = env.unwrapped.arm
    env.unwrapped.set_external_wrench(np.array([10.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(30):
        action = rng.uniform(-1, 1, env.action_space.shape)
        position = arm.data.site_xpos[arm.site_id].copy()  # the measured pose the command bounds against
        env.step(action)
        goal = arm.segment.sample(arm.segment.duration).position
        spring = 150.0 * np.abs(goal - position)
        worst = max(worst, spring.max())
        assert (spring <= bound * (1 + 1e-9)).all()
    assert worst > 0.99 * bound  # the bound was reached, so the check above could fail
    env.close()


def test_bad_spring_bounds_raise_typed_errors():
    with pytest.raises(ShapeError, match=r"^max_spring_wrench must have shape \(2,\) or \(6,\), got \(3,\)$"):
        gym.make(REACH, max_spring_wrench=(1.0, 2.0, 3.0))
    with pytest.raises(InvalidGainsError, match=r"^max_spring_wrench must be positive, got 0 on axis 0$"):
        gym.make(REACH, max_spring_wrench=(0.0, 4.0))
    with pytest.raises(NonFiniteError, match=r"^max_spring_wrench must be finite, got NaN or inf$"):
        gym.make(REACH, max_spring_wrench=(np.inf, 4.0))
    with pytest.raises(ShapeError, match=r"^max_spring_wrench must have shape \(\) or \(7,\), got \(2,\)$"):
        gym.make(REACH, space="joint", max_spring_wrench=(1.0, 2.0))
    with pytest.raises(ValueError, match=r"^max_spring_wrench must be 'default', None or numbers, got 'big'$"):
        gym.make(REACH, max_spring_wrench="big")
    env = gym.make(REACH, max_spring_wrench=np.array([30.0, 30.0, 30.0, 3.0, 3.0, 3.0]))  # an array is fine
    np.testing.assert_array_equal(env.unwrapped.max_spring_wrench, [30.0] * 3 + [3.0] * 3)
    env.close()
    env = gym.make(REACH, max_spring_wrench=None)
    assert env.unwrapped.max_spring_wrench is None
    env.close()
    env = gym.make(REACH, space="joint")
    np.testing.assert_array_equal(env.unwrapped.max_spring_wrench, np.full(7, 40.0))
    env.close()


# -- 2. fluid drag and the model sources -------------------------------------------------------------------
@pytest.mark.parametrize("env_id", arm_ids())
def test_scenes_have_no_fluid_drag(env_id, default_env):
    env = default_env(env_id)
    env.reset(seed=0)
    env.step(np.random.default_rng(0).uniform(-1, 1, env.action_space.shape))
    base = env.unwrapped
    assert base.model.opt.density == 0.0 and base.model.opt.viscosity == 0.0
    assert not base.data.qfrc_fluid.any()


def _law_torque(arm, dynamics):
    """The reference law's torque at the data's state with ``dynamics`` as the model portion."""
    d = arm.data
    q, qd = d.qpos[arm.qpos_ids].copy(), d.qvel[arm.dof_ids].copy()
    terms, kinematics = dynamics.compute(q, qd)
    if arm.config.space == "cartesian":
        return cartesian_impedance_torque(
            q, qd, kinematics, arm.target, arm.gains, terms, arm.wrench_feedback, arm.posture
        )
    return joint_impedance_torque(q, qd, arm.target, arm.gains, terms, kinematics.jacobian.T @ arm.wrench_feedback)


def _model_source_cases() -> list:
    """Every (id, gains mode). The fast tier keeps variable_full (every gain varies) on every id and all modes on
    Reach-v0 and the numpy ids; the slow tier has the rest (each arm case builds three scenes: 2-5 s)."""
    cases = []
    for env_id in ALL_IDS:
        for gains in GAINS_MODES:
            fast = gains == "variable_full" or env_id in (REACH, *UNIT_MASS_IDS)
            cases.append(pytest.param(env_id, gains, marks=() if fast else pytest.mark.slow))
    return cases


@pytest.mark.parametrize(("env_id", "gains"), _model_source_cases())
def test_model_sources_give_the_same_torque(env_id, gains):
    """At the same state (each of a seeded rollout's first steps), and over the first steps of the same seeded
    rollout run once with each source. On main robosuite's air drag made them differ by up to 8 %."""
    if env_id in UNIT_MASS_IDS:  # one exact model by construction: there is no source to choose
        with pytest.raises(TypeError, match="unexpected keyword"):
            gym.make(env_id, model="pinocchio")
        return
    env = gym.make(env_id, gains=gains)
    base = env.unwrapped
    arm = base.arm
    pinocchio = build_pinocchio_model(base.model, arm.binding.joint_ids, arm.site_id, base.data)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        env.step(rng.uniform(-1, 1, env.action_space.shape))
        mujoco.mj_forward(base.model, base.data)  # the model portions read MuJoCo's position/velocity stages
        exact = _law_torque(arm, arm.dynamics)
        np.testing.assert_allclose(_law_torque(arm, pinocchio), exact, rtol=0, atol=MODEL_TOL * np.linalg.norm(exact))
    env.close()
    assert model_source_difference(env_id, gains, steps=5).max() < MODEL_TOL


def test_with_robosuites_air_the_sources_differed():
    """The figure the fix removed: with density 1.2 back in Reach-v0's model the sources differ by > 1 %."""
    assert model_source_difference(REACH, steps=3, air=ROBOSUITE_AIR).max() > 0.01


# -- 3. the inertia action in contact ----------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["impedance_gym/Wipe-v0", "impedance_gym/PegInHole-v0"])
def test_the_inertia_action_moves_the_contact_inertia_by_at_least_two(env_id):
    """variable_full, F/T feedback, scripted baseline: M* in force in contact at inertia action -1 and +1.
    On main the 0.6 Lambda floor sat above the whole 0.5-10 kg range: the same ~43 kg at both ends."""
    low, high = contact_inertia(env_id, -1.0), contact_inertia(env_id, 1.0)
    assert len(low) >= 5 and len(high) >= 5, (len(low), len(high))
    ratio = np.median(high, axis=0) / np.median(low, axis=0)
    assert (ratio >= 2.0).all(), ratio


# -- 4. one definition of each measured thing --------------------------------------------------------------
FORCE_LIMITS = {UNIT_MASS: 25.0, "impedance_gym/UnitMass-v1": 25.0, REACH: None, "impedance_gym/Door-v0": 50.0,
                "impedance_gym/Wipe-v0": 40.0,
                "impedance_gym/Wipe-v1": 70.0, "impedance_gym/PegInHole-v0": 40.0,
                "impedance_gym/PegInHole-v1": 60.0, "impedance_gym/FeederInsert-v0": 40.0,
                "impedance_gym/Polish-v0": 200.0}  # fmt: skip


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_every_task_reports_its_force_limit_and_the_per_physics_step_peak_force(env_id, default_env):
    env = default_env(env_id)
    assert env.unwrapped.force_limit == FORCE_LIMITS[env_id]
    # FeederInsert's tool vibration is a true external force on the tool too: pinned off, the push is the only one
    options = {"disturbance_amplitude": 0.0} if env_id == "impedance_gym/FeederInsert-v0" else None
    _, info = env.reset(seed=0, options=options)
    assert info["peak_contact_force"] == 0.0
    push = 15.0
    env.unwrapped.set_external_wrench(np.array([push, 0.0, 0.0, 0.0, 0.0, 0.0]))
    *_, info = env.step(np.zeros(env.action_space.shape))
    if env_id in UNIT_MASS_IDS:  # the push is no contact force there; the wall is far: zero
        assert info["peak_contact_force"] == info["contact_force_max"] == 0.0
    else:  # the push is part of the true external force on the tool at every physics step
        assert info["peak_contact_force"] == pytest.approx(push, rel=1e-6)
        assert info["peak_contact_force"] >= np.linalg.norm(info["contact_wrench"][:3]) - 1e-9


def test_the_peak_is_over_physics_steps_not_a_sample_at_the_step_end():
    """PegInHole with random actions hits the fixture: the peak exceeds the step-mean and the end sample."""
    env = gym.make("impedance_gym/PegInHole-v0")
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    above = 0
    for _ in range(40):
        *_, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        assert info["peak_contact_force"] >= info["contact_force"] - 1e-9
        end_of_step = max(info["contact_force"], np.linalg.norm(info["contact_wrench"][:3]))
        above += info["peak_contact_force"] > 1.5 * end_of_step
    assert above > 0
    env.close()


def test_the_door_force_limit_follows_its_argument():
    env = gym.make("impedance_gym/Door-v0", force_limit=70.0)
    assert env.unwrapped.force_limit == 70.0
    env.close()


def time_fraction(env, obs):
    """The episode-time-fraction observation of ``env`` (None for Door, which has none), by its named slice."""
    base = env.unwrapped
    if base.observation_layout.names[-1] != "task":  # UnitMass: one flat layout
        return obs[base.observation_layout["time"]][0]
    task = base.task_observation_layout
    return obs[base.observation_layout["task"]][task["time"]][0] if "time" in task.names else None


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_the_episode_length_follows_max_episode_steps(env_id, default_env):
    steps = 12
    # UnitMass-v0 and -v1 have a vector entry point, so no registered wrapper can tell them the limit: episode_steps
    extra = {"episode_steps": steps} if env_id in UNIT_MASS_IDS else {}
    if env_id == "impedance_gym/Wipe-v1":  # its fragile table would end the episode on the push's first step
        extra = {"force_limit": 1e30}
    env = gym.make(env_id, max_episode_steps=steps, **extra)
    base = env.unwrapped
    assert base.episode_steps == steps
    obs, _ = env.reset(seed=0)
    for k in range(1, steps + 1):
        obs, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
        assert not terminated and truncated == (k == steps)
        if env_id != "impedance_gym/Door-v0":
            assert time_fraction(env, obs) == pytest.approx(k / steps, abs=1e-6)
    if env_id == REACH:  # one lap of the circle takes the episode
        np.testing.assert_allclose(base.path(steps / base.control_freq)[0], base.path(0.0)[0], atol=1e-12)
    env.close()
    assert default_env(env_id).unwrapped.episode_steps == gym.spec(env_id).max_episode_steps


# -- 5. divergence and errors ------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", arm_ids())
def test_a_value_error_in_our_code_propagates(env_id, default_env, monkeypatch):
    """On main any ValueError in the physics step was reported as sim_unstable."""
    env = default_env(env_id)
    env.reset(seed=0)

    def broken():
        raise ShapeError("tau", (7,), (6,))

    monkeypatch.setattr(env.unwrapped.arm, "compute_torque", broken)  # undone after the test: the env is shared
    with pytest.raises(ShapeError, match=r"^tau must have shape \(7,\), got \(6,\)$"):
        env.step(np.zeros(env.action_space.shape))


def _diverge(env, action_rng, prefix: int):
    """``prefix`` (>= 1) random steps, then a 1e9 N push until the episode diverges: (rewards, the diverged
    step's info, the info of the step before it)."""
    rewards, previous = [], None
    for _ in range(prefix):
        _, reward, _, _, previous = env.step(action_rng.uniform(-1, 1, env.action_space.shape))
        rewards.append(reward)
    env.unwrapped.set_external_wrench(np.array([1e9, 0.0, 0.0, 0.0, 0.0, 0.0]))
    for _ in range(5):
        _, reward, terminated, _, info = env.step(np.zeros(env.action_space.shape))
        rewards.append(reward)
        if terminated:
            return rewards, info, previous
        previous = info
    raise AssertionError("a 1e9 N push did not diverge")


@pytest.mark.parametrize("env_id", arm_ids())
def test_ee_wrench_is_fresh_on_a_diverged_step(env_id, default_env):
    env = default_env(env_id)
    env.reset(seed=0)
    _, info, previous = _diverge(env, np.random.default_rng(0), 2)
    assert info["sim_unstable"] and not info["is_success"]
    np.testing.assert_array_equal(info["ee_wrench"], env.unwrapped._measure_wrench())
    # On main the diverged step's ee_wrench was a copy of the step before's.
    assert not np.array_equal(info["ee_wrench"], previous["ee_wrench"], equal_nan=True)


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_diverging_never_pays_better_than_going_on(env_id):
    """The diverged step pays the worst stable rate for itself and every step it cuts off, so the same prefix
    continued stably (random actions) always earns at least as much; and no stable step earns less than the
    bound (on main a diverged step paid 0, better than any Reach step)."""
    steps, prefix = 20, 3
    extra = {"episode_steps": steps} if env_id in UNIT_MASS_IDS else {}
    # A fragile part ends the episode on the push's first step, or breaks in the random stable continuation
    if env_id in ("impedance_gym/Wipe-v1", "impedance_gym/PegInHole-v1", "impedance_gym/Polish-v0"):
        extra = {"force_limit": 1000.0}
    env = gym.make(env_id, max_episode_steps=steps, **extra)
    base = env.unwrapped
    worst = base.worst_step_reward()
    env.reset(seed=0)
    if env_id in UNIT_MASS_IDS:  # 1e9 N is "huge" for the arms; the body diverges under K* = 1e9 N/m instead
        env = gym.make(env_id, max_episode_steps=steps, episode_steps=steps, gains="variable_k",
                       gain_bounds={"K": (10.0, 1e9)})  # fmt: skip
        base = env.unwrapped
        env.reset(seed=0, options={"surface_position": 5.0})
        rng = np.random.default_rng(0)
        rewards = []
        for _ in range(prefix):
            action = rng.uniform(-1, 1, env.action_space.shape)
            action[1] = -1.0  # the soft end of its 1e9 K* range
            rewards.append(env.step(action)[1])
        for _ in range(steps):
            _, reward, terminated, _, info = env.step(np.array([1.0, 1.0]))
            rewards.append(reward)
            if terminated:
                break
        assert info["sim_unstable"]
    else:
        rewards, info, _ = _diverge(env, np.random.default_rng(0), prefix)
    t = len(rewards)
    assert rewards[-1] == pytest.approx(worst * (steps - t + 1), rel=1e-12)
    terms = sum(value for key, value in info.items() if key.startswith("reward/"))
    assert "reward/diverged" in info and terms == pytest.approx(rewards[-1], rel=1e-12)
    diverged_return = sum(rewards)
    # The same prefix, then stable steps to the end.
    env.reset(seed=0, options={"surface_position": 5.0} if env_id in UNIT_MASS_IDS else None)
    rng = np.random.default_rng(0)
    stable = []
    for _ in range(steps):
        action = rng.uniform(-1, 1, env.action_space.shape)
        if env_id in UNIT_MASS_IDS:
            action[1] = -1.0  # the soft end of its 1e9 K* range
        _, reward, terminated, truncated, info = env.step(action)
        assert not info["sim_unstable"]
        assert reward >= worst
        stable.append(reward)
        if terminated or truncated:
            break
    stable_return = sum(stable) + worst * (steps - len(stable))  # a safety stop (UnitMass) counts the rest at worst
    assert diverged_return <= stable_return
    env.close()
