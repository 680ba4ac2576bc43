"""The force-aware trajectory interface (issue 27): the card's field, the class contract, its typed errors, and the
UnitMass family through ``gym.make``."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import gymnasium as gym
import numpy as np
import pytest

import impedance_gym  # noqa: F401  (registers the envs)
from impedance_gym.control.exceptions import ImpedanceGymError
from impedance_gym.envs import TaskCardError, register_task, task_card, unregister_task
from impedance_gym.policies import FixedGainsPolicy, ScheduledPolicy, rollout
from impedance_gym.policies.force_aware import (
    ForceAwareError,
    NoForceAwareTrajectoryError,
    NoSearchSpaceError,
    TrajectoryParamRangeError,
    UnitMassGuardedAdmittance,
    UnknownTrajectoryParamError,
    admittance_step,
    check_trajectory_params,
    force_aware_class,
    force_aware_policy,
    search_space,
    trajectory_defaults,
)
from impedance_gym.policies.schedules import PhaseGains, ScheduleError, ScheduleParams
from impedance_gym.policies.scripted import ScriptedPolicy, UnitMassApproachPress

UNIT_MASS = "impedance_gym/UnitMass-v0"
TEST_ID = "impedance_gym_test/NoSpace-v0"


class NoSpace(ScriptedPolicy):
    """A scripted policy without SEARCH_SPACE."""

    def __init__(self, env: gym.Env, speed: float = 1.0) -> None:
        super().__init__(env)


class NoDefault(ScriptedPolicy):
    SEARCH_SPACE: ClassVar = {"speed": (0.0, 1.0)}

    def __init__(self, env: gym.Env, speed: float) -> None:
        super().__init__(env)


class DefaultOutside(ScriptedPolicy):
    SEARCH_SPACE: ClassVar = {"speed": (0.0, 1.0)}

    def __init__(self, env: gym.Env, speed: float = 2.0) -> None:
        super().__init__(env)


class BadLog(ScriptedPolicy):
    SEARCH_SPACE: ClassVar = {"speed": (0.0, 1.0, "log")}

    def __init__(self, env: gym.Env, speed: float = 0.5) -> None:
        super().__init__(env)


@pytest.fixture
def env():
    env = gym.make(UNIT_MASS, gains="variable_kd")
    yield env
    env.close()


def test_every_contact_card_names_a_family_with_a_search_space() -> None:
    for env_id in ("UnitMass-v0", "UnitMass-v1", "PegInHole-v0", "PegInHole-v1", "Wipe-v0", "Wipe-v1"):
        cls = force_aware_class(f"impedance_gym/{env_id}")
        space = search_space(cls)
        defaults = trajectory_defaults(cls)
        assert {"approach_speed", "contact_threshold", "admittance_gain", "force_ref", "max_speed"} <= set(space)
        for name, (low, high, _) in space.items():
            assert low <= defaults[name] <= high


def test_the_card_field_is_checked_like_scripted_policy() -> None:
    card = task_card(UNIT_MASS)
    with pytest.raises(TaskCardError, match="force_aware_trajectory must be a 'module:name'"):
        dataclasses.replace(card, id="impedance_gym_test/Bad-v0", force_aware_trajectory="no colon")
    with pytest.raises(NoForceAwareTrajectoryError, match="no force-aware trajectory for 'impedance_gym/Reach-v0'"):
        force_aware_class("impedance_gym/Reach-v0")


def test_a_card_naming_a_class_without_search_space_is_refused() -> None:
    card = dataclasses.replace(
        task_card(UNIT_MASS), id=TEST_ID, force_aware_trajectory=f"{__name__}:NoSpace", campaigns=()
    )
    register_task(card)
    try:
        env = gym.make(TEST_ID)
        with pytest.raises(NoSearchSpaceError, match="NoSpace has no SEARCH_SPACE") as caught:
            force_aware_policy(env)
        assert isinstance(caught.value, ImpedanceGymError) and isinstance(caught.value, ValueError)
        with pytest.raises(NoSearchSpaceError):
            ScheduledPolicy(env, lambda obs: None, baseline="force_aware")
    finally:
        unregister_task(TEST_ID)


@pytest.mark.parametrize(
    ("cls", "message"),
    [
        (NoDefault, "param 'speed' has no default"),
        (DefaultOutside, "default speed = 2.0 is outside"),
        (BadLog, "log-scaled and needs low > 0"),
        (UnitMassApproachPress, "has no SEARCH_SPACE"),
        (int, "must be a ScriptedPolicy subclass"),
    ],
)
def test_malformed_search_spaces_raise(cls, message) -> None:
    with pytest.raises(NoSearchSpaceError, match=message):
        search_space(cls)


def test_unknown_and_out_of_range_params_raise_typed_errors_and_build_nothing(env) -> None:
    with pytest.raises(UnknownTrajectoryParamError, match="has no param 'speed'") as caught:
        force_aware_policy(env, speed=1.0)
    assert isinstance(caught.value, ForceAwareError) and isinstance(caught.value, ValueError)
    with pytest.raises(TrajectoryParamRangeError, match=r"force_ref = 30.0 is outside SEARCH_SPACE \[6, 14\]"):
        force_aware_policy(env, force_ref=30.0)
    with pytest.raises(TrajectoryParamRangeError, match="admittance_gain"):
        check_trajectory_params(UnitMassGuardedAdmittance, {"admittance_gain": float("nan")})
    schedule = ScheduleParams(PhaseGains(K={"axis": 300.0}), PhaseGains(K={"axis": 300.0}))
    from impedance_gym.policies import PhaseSchedule

    with pytest.raises(TrajectoryParamRangeError):
        ScheduledPolicy(env, PhaseSchedule(env, schedule), {"max_speed": 5.0}, baseline="force_aware")
    with pytest.raises(ScheduleError, match="baseline must be None, 'force_aware'"):
        ScheduledPolicy(env, PhaseSchedule(env, schedule), baseline="scripted")
    # In range: every given value reaches the instance, the rest are the defaults.
    policy = force_aware_policy(env, force_ref=12.0)
    assert policy.force_ref == 12.0 and policy.max_speed == trajectory_defaults(UnitMassGuardedAdmittance)["max_speed"]


def test_admittance_step_regulates_and_approaches_again_without_contact() -> None:
    # gain 1e-3 m/N, 4 N short of 10 N: 4 mm towards contact; 30 N over: clipped to -5 mm; 0.1 N (lost): 1 mm.
    assert admittance_step(6.0, 0.001, 0.5, 1e-3, 10.0, 0.005) == pytest.approx(0.004)
    assert admittance_step(40.0, 0.001, 0.5, 1e-3, 10.0, 0.005) == pytest.approx(-0.005)
    assert admittance_step(0.1, 0.001, 0.5, 1e-3, 10.0, 0.005) == pytest.approx(0.001)


def test_unit_mass_family_regulates_the_force_at_any_moderate_fixed_stiffness() -> None:
    # At fixed K* 300 or 1000 N/m the guarded approach and the admittance on the force reading hold 10 N
    # wherever the surface is (the estimate's error does not matter): every episode succeeds, the final force
    # is within 0.5 N of force_ref, and the gain slices are the fixed ones (the family leaves them alone).
    env = gym.make(UNIT_MASS, gains="variable_kd")
    try:
        layout = env.unwrapped.layout
        policy = force_aware_policy(env)
        obs, _ = env.reset(seed=3)
        action, _ = policy.predict(obs)
        assert np.allclose(action[1:], layout.encode()[1:].astype(np.float32))
        for stiffness in (300.0, 1000.0):
            held = FixedGainsPolicy(force_aware_policy(env), layout, K=stiffness, damping_ratio=1.0)
            records = rollout(held, env, [7], 10)
            assert all(r.success[-1] for r in records)
            assert all(abs(r.force[-1] - 10.0) < 0.5 for r in records)
    finally:
        env.close()


def test_scheduled_policy_runs_the_family_as_its_trajectory(env) -> None:
    # A constant schedule at K* 300 N/m on the force-aware trajectory gives the fixed-gain episodes exactly.
    gains = PhaseGains(K={"axis": 300.0}, damping_ratio={"axis": 1.0})
    from impedance_gym.policies import PhaseSchedule

    params = ScheduleParams(free=gains, contact=gains)
    scheduled = ScheduledPolicy(env, PhaseSchedule(env, params), {"force_ref": 11.0}, baseline="force_aware")
    held = FixedGainsPolicy(force_aware_policy(env, force_ref=11.0), env.unwrapped.layout, K=300.0, damping_ratio=1.0)
    a, b = rollout(scheduled, env, [4], 3), rollout(held, env, [4], 3)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x.force, y.force, rtol=0, atol=1e-6)
    by_class = ScheduledPolicy(env, PhaseSchedule(env, params), {"force_ref": 11.0}, baseline=UnitMassGuardedAdmittance)
    assert isinstance(by_class.baseline, UnitMassGuardedAdmittance) and by_class.baseline.force_ref == 11.0
