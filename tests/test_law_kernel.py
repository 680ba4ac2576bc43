"""The compiled Cartesian law (envs/law_kernel.py) against the reference law and trajectory (control/)."""

import numpy as np
import pytest

from impedance_gym.control import (
    EndEffectorKinematics,
    ImpedanceGains,
    ModelTerms,
    NullSpacePosture,
    cartesian_impedance_torque,
    so3_exp,
)
from impedance_gym.control.trajectory import CartesianSegment
from impedance_gym.envs.law_kernel import FACTORISATION_FAILED, NOT_FINITE, OK, cartesian_torque


def random_spd(n, rng, low, high):
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return q @ np.diag(rng.uniform(low, high, n)) @ q.T


def random_problem(rng, n=7):
    model = ModelTerms(random_spd(n, rng, 0.5, 5.0), rng.normal(size=n), rng.normal(size=n))
    kinematics = EndEffectorKinematics(
        rng.normal(size=3), so3_exp(rng.normal(size=3)), rng.normal(size=(6, n)), rng.normal(size=6)
    )
    start_rotation = so3_exp(0.3 * rng.normal(size=3)) @ kinematics.rotation
    # An angle near pi exercises so3_log's third branch.
    turn = rng.normal(size=3)
    turn *= (np.pi - 1e-6 if rng.uniform() < 0.3 else 0.5) / np.linalg.norm(turn)
    segment = CartesianSegment(
        kinematics.position + 0.1 * rng.normal(size=3), start_rotation,
        kinematics.position + 0.1 * rng.normal(size=3), so3_exp(turn) @ start_rotation, 0.05, rng.normal(size=6),
    )  # fmt: skip
    gains = ImpedanceGains(random_spd(6, rng, 100, 1000), random_spd(6, rng, 5, 50), random_spd(6, rng, 0.5, 5))
    posture = NullSpacePosture(rng.normal(size=n), np.full(n, 25.0), np.full(n, 10.0))
    q, qd = rng.normal(size=(2, n))
    return q, qd, kinematics, segment, gains, model, rng.normal(size=6), posture


def run_kernel(q, qd, kinematics, segment, gains, model, wrench, posture, elapsed, low, high):
    tau, clipped_tau = np.empty(len(q)), np.empty(len(q))
    status, clipped = cartesian_torque(
        q, qd, model.mass_matrix, model.bias, model.friction, kinematics.jacobian, kinematics.jacobian_dot_qd,
        kinematics.position, kinematics.rotation, segment.sample_knots, segment.start_rotation, segment.skew_start,
        segment.skew2_start, segment.duration, elapsed, gains.stiffness, gains.damping, gains.inertia_inv, wrench,
        posture.position, posture.stiffness, posture.damping, low, high, tau, clipped_tau,
    )  # fmt: skip
    return status, clipped, tau, clipped_tau


@pytest.mark.parametrize("seed", range(20))
def test_kernel_equals_the_reference_law_on_its_trajectory_sample(seed):
    rng = np.random.default_rng(seed)
    q, qd, kin, segment, gains, model, wrench, posture = random_problem(rng)
    for elapsed in (0.0, 0.013, 0.05, 0.08):  # start, inside, end, past the end (held goal)
        reference = cartesian_impedance_torque(q, qd, kin, segment.sample(elapsed), gains, model, wrench, posture)
        limit = np.full(7, np.inf)
        status, clipped, tau, clipped_tau = run_kernel(q, qd, kin, segment, gains, model, wrench, posture, elapsed,
                                                       -limit, limit)  # fmt: skip
        assert status == OK and not clipped
        np.testing.assert_allclose(tau, reference, rtol=1e-9, atol=1e-9 * np.abs(reference).max())
        np.testing.assert_array_equal(clipped_tau, tau)
        low, high = np.full(7, -1.0), np.full(7, 1.0)
        status, clipped, tau, clipped_tau = run_kernel(q, qd, kin, segment, gains, model, wrench, posture, elapsed,
                                                       low, high)  # fmt: skip
        np.testing.assert_array_equal(clipped_tau, np.clip(tau, low, high))
        assert clipped == bool((np.clip(tau, low, high) != tau).any())


def test_kernel_defers_singular_and_non_finite_cases():
    rng = np.random.default_rng(0)
    q, qd, kin, segment, gains, model, wrench, posture = random_problem(rng)
    limit = np.full(7, 80.0)
    singular = kin._replace(jacobian=np.vstack((kin.jacobian[:5], kin.jacobian[:1])))  # two equal task rows
    assert run_kernel(q, qd, singular, segment, gains, model, wrench, posture, 0.01, -limit, limit)[0] == (
        FACTORISATION_FAILED
    )
    bad_mass = model._replace(mass_matrix=-model.mass_matrix)
    assert run_kernel(q, qd, kin, segment, gains, bad_mass, wrench, posture, 0.01, -limit, limit)[0] == (
        FACTORISATION_FAILED
    )
    bad_wrench = np.full(6, np.nan)
    assert run_kernel(q, qd, kin, segment, gains, model, bad_wrench, posture, 0.01, -limit, limit)[0] == NOT_FINITE


def test_compiled_tool_load_compensation_equals_its_numpy_form():
    """feedback._compensate against the same rigid-body algebra written with numpy."""
    from impedance_gym.envs.feedback import _compensate

    rng = np.random.default_rng(1)
    for _ in range(10):
        site, body = so3_exp(rng.normal(size=3)), so3_exp(rng.normal(size=3))
        reading, acc, vel = rng.normal(size=(3, 6))
        com_local, body_position, sensor_position, ee_position = rng.normal(size=(4, 3))
        inertia_local, mass = random_spd(3, rng, 0.001, 0.01), 0.7
        out = np.empty(6)
        _compensate(reading, site.reshape(9), body.reshape(9), acc, vel, com_local, inertia_local, mass,
                    body_position, sensor_position, ee_position, out)  # fmt: skip
        force_on_tool, torque_on_tool = reading.reshape(2, 3) @ site.T
        alpha, accel_origin, omega = acc[:3], acc[3:], vel[:3]
        com = body @ com_local
        accel_com = accel_origin + np.cross(alpha, com) + np.cross(omega, np.cross(omega, com))
        alpha_b, omega_b = body.T @ alpha, body.T @ omega
        momentum_rate = inertia_local @ alpha_b + np.cross(omega_b, inertia_local @ omega_b)
        tool_force = mass * accel_com
        tool_torque = np.cross(body_position + com - sensor_position, tool_force) + body @ momentum_rate
        force = force_on_tool - tool_force
        torque = torque_on_tool - tool_torque + np.cross(sensor_position - ee_position, force)
        np.testing.assert_allclose(out, np.concatenate((force, torque)), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("impedance_gym/PegInHole-v1", {}),  # F/T feedback, in contact after a few steps
        ("impedance_gym/Door-v0", {"ext_force_source": "none", "gains": "variable_full"}),
        ("impedance_gym/Wipe-v0", {"model": "pinocchio"}),  # the model portion from pinocchio, the rest compiled
        ("impedance_gym/Polish-v0", {}),  # a wrench profile (the spindle) at every physics step
        ("impedance_gym/Door-v0", {"wrench": [3.0, -2.0, 5.0, 0.2, -0.1, 0.3]}),  # set_external_wrench's
        ("impedance_gym/Polish-v0", {"model": "pinocchio", "wrench": [1.0, 0.5, -2.0, 0.0, 0.1, 0.0]}),  # both
    ],
)
def test_compiled_physics_step_is_used_and_equals_the_python_path_bit_for_bit(env_id, kwargs):
    """envs/law_kernel.cartesian_physics_step (what ImpedanceArm runs after a policy step's first physics step)
    against ImpedanceArm's Python path at the same live states, through gym.make: identical torques, wrench
    feedback, contact-force record and, with an applied wrench, ``xfrc_applied``."""
    import gymnasium as gym

    import impedance_gym  # noqa: F401

    kwargs = dict(kwargs)
    wrench = kwargs.pop("wrench", None)
    env = gym.make(env_id, **kwargs)
    env.reset(seed=1)
    if wrench is not None:
        env.unwrapped.set_external_wrench(np.array(wrench))
    arm = env.unwrapped.arm
    if wrench is not None or env_id.endswith("Polish-v0"):
        assert arm.external_wrench is not None
    rng = np.random.default_rng(1)
    fields = ("tau_cmd", "tau_applied", "wrench_feedback", "peak_contact_force", "_contact_force_sum", "clipped_steps")
    compared = 0
    for _ in range(6):
        env.step(rng.uniform(-1, 1, env.action_space.shape))
        compiled = arm._compiled
        assert compiled is not None and compiled.verified  # in use on this env
        state = [getattr(arm, name) for name in compiled._STATE]
        xfrc = arm.data.xfrc_applied[arm.tool_body_id]
        xfrc[:] = np.nan  # each path writes it in full (with a wrench)
        assert compiled.step(arm) is not None
        mine = [np.copy(getattr(arm, name)) for name in fields]
        mine_xfrc = xfrc.copy()
        for name, value in zip(compiled._STATE, state, strict=True):
            setattr(arm, name, value)
        xfrc[:] = np.nan
        arm._compiled = None
        arm._physics_step_torque()  # the Python path, this physics step's external_wrench already evaluated
        arm._compiled = compiled
        for name, value in zip(fields, mine, strict=True):
            np.testing.assert_array_equal(value, getattr(arm, name), err_msg=name)
        np.testing.assert_array_equal(mine_xfrc, xfrc, err_msg="xfrc_applied")
        if arm.external_wrench is not None:
            assert np.isfinite(xfrc).all() and xfrc.any()
        for name, value in zip(compiled._STATE, state, strict=True):
            setattr(arm, name, value)
        compared += 1
    assert compared == 6
    env.close()


@pytest.mark.parametrize("env_id", ["impedance_gym/Door-v0", "impedance_gym/Polish-v0"])
def test_rollouts_with_an_applied_wrench_are_bit_identical_on_the_compiled_and_the_python_path(env_id):
    """A seeded rollout with a constant set_external_wrench (and, on Polish-v0, its spindle profile) on the compiled
    step and with the compiled step switched off: the same observations, rewards, info and MuJoCo state."""
    import gymnasium as gym
    import mujoco

    import impedance_gym  # noqa: F401

    def rollout(compiled: bool):
        env = gym.make(env_id)
        env.reset(seed=4)
        inner = env.unwrapped
        inner.set_external_wrench(np.array([2.0, -1.0, -4.0, 0.1, 0.2, -0.05]))
        if not compiled:
            inner.arm._compiled = None
        rng = np.random.default_rng(4)
        rows = []
        for _ in range(5):
            obs, reward, terminated, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
            numeric = [v for _, v in sorted(info.items()) if isinstance(v, (float, int, np.ndarray))]
            rows.append((obs, reward, terminated, *numeric))
        assert (inner.arm._compiled is not None and inner.arm._compiled.verified) == compiled
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(inner.model, spec))
        mujoco.mj_getState(inner.model, inner.data, state, spec)
        env.close()
        return rows, state

    (fast, fast_state), (slow, slow_state) = rollout(True), rollout(False)
    for fast_row, slow_row in zip(fast, slow, strict=True):
        for a, b in zip(fast_row, slow_row, strict=True):
            np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(fast_state, slow_state)
    assert np.abs(fast_state).sum() > 0


def test_compiled_physics_step_is_not_used_where_it_does_not_apply():
    import gymnasium as gym

    import impedance_gym  # noqa: F401
    from impedance_gym.envs.feedback import SensorRealism

    NOISY = SensorRealism(noise_std=0.1)

    for kwargs in ({"space": "joint"}, {"ext_force_source": "ideal"}, {"mass_scale": 1.2}, {"sensor": NOISY}):
        env = gym.make("impedance_gym/Reach-v0", **kwargs)
        assert env.unwrapped.arm._compiled is None, kwargs
        env.close()


@pytest.mark.slow
def test_impedance_gym_compile_fills_the_on_disk_cache_of_every_kernel(tmp_path):
    import os
    import subprocess
    import sys

    # A cache folder of the test's own: the package's __pycache__ may already hold the kernels (make venv).
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    command = [sys.executable, "-m", "impedance_gym.cli", "compile"]
    run = subprocess.run(command, capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("compiled kernels cached in ")
    cached = {path.name.split("-")[0] for path in tmp_path.rglob("*.nbi")}
    assert {"law_kernel.physics_step", "law_kernel.cartesian_physics_step", "wipe_markers.active_markers"} <= cached
