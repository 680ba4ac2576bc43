"""The energy tank bounds the impedance energy under adversarial gain schedules (issue 26), through ``gym.make``.

The bound: ``V(t) + T(t) <= V(0) + T(0) + W(t) + TOL``, with V the impedance energy from the observation and
``info`` (translational and rotational), T the tank's energy (a tank in debt counts as empty), W the push's work on
the arm integrated over the physics steps (``tank_energy.py``). TOL is 10 % of ``V(0) + T(0) + W`` plus 0.05 J: it
covers what the arm gains from torque saturation within the physics steps before the tank's debt raises the damping
(measured 0.22 J on the issue's schedule, bound 7.0 J), the one-physics-step-old ideal feedback, and the observation's
float32 rounding. On 737b34c's tank the fast case exceeds the bound by 51.6 J over 200 steps.
"""

import gymnasium as gym
import numpy as np
import pytest
from tank_energy import ISSUE_KWARGS, pumping, rollout

from impedance_gym.control.stability import DEFAULT_INERTIA_FLOOR, force_amplification

RELATIVE_TOL, ABSOLUTE_TOL = 0.1, 0.05  # J


def excess_over_tolerance(result, debt_counts: bool = False) -> float:
    """Largest ``V + T - (V(0) + W + T(0)) - TOL`` over the rollout, J (> 0: the bound is broken). A tank in debt
    counts as empty, unless ``debt_counts``: then the tank's books are checked (``V + T`` with T signed) against the
    independently measured V and W."""
    rhs = result.impedance[0] + max(result.tank[0], 0.0) + result.work
    excess = result.excess() + (np.minimum(result.tank, 0.0) if debt_counts else 0.0)
    return float((excess - (RELATIVE_TOL * rhs + ABSOLUTE_TOL)).max())


def test_the_issues_pumping_schedule_stays_within_the_bound():
    # The issue's setup: 20 N along x for 10 steps, K* 100 N/m moving away and 1600 N/m returning, zeta 0.05.
    result = rollout(schedule=pumping(), passivity="tank", steps=40)
    assert not result.diverged
    assert result.work[-1] > 1.0  # the push did work: the bound is not trivially V(0) + T(0)
    assert excess_over_tolerance(result) <= 0.0


@pytest.mark.slow
@pytest.mark.parametrize(
    "kwargs",
    [{}, {"max_spring_wrench": None}, {"fixed_gains": {"K": [500.0] * 3 + [50.0] * 3, "damping_ratio": 1.0}}],
    ids=["default-max-spring-wrench", "no-spring-wrench-bound", "zeta-1"],
)
def test_the_issues_pumping_rows_stay_within_the_bound_over_10_s(kwargs):
    # The issue's table, 200 steps: at 77f6e7d the row without the spring-wrench bound exceeded it by 100 J
    # (torque saturation feeding the loop while the tank was in debt), the default row by 0.2 J.
    result = rollout(schedule=pumping(), passivity="tank", steps=200, **kwargs)
    assert not result.diverged
    assert excess_over_tolerance(result) <= 0.0
    assert excess_over_tolerance(result, debt_counts=True) <= 0.0  # and the tank's books balance


def test_a_scaled_back_change_never_leaves_m_below_the_inertia_floor():
    # PegInHole-v0 has the 0.6 floor; on 737b34c the tank's lam scaling took M* below it (rho up to 5.4 here).
    env = gym.make("impedance_gym/PegInHole-v0", passivity="tank", **ISSUE_KWARGS)
    base = env.unwrapped
    layout, schedule = base.observation_layout, pumping()
    obs, _ = env.reset(seed=1)
    worst = 0.0
    for step in range(100):
        base.set_external_wrench(np.r_[20.0, 0.0, 0.0, 0.0, 0.0, 0.0] if step < 10 else None)
        offset, velocity = obs[layout["target_offset"]][:3], obs[layout["linear_velocity"]]
        stiffness = schedule(offset.astype(np.float64), velocity.astype(np.float64))
        own_inertia = base.arm.own_inertia()  # at the state the command is admitted at
        obs, _, terminated, _, _ = env.step(base.layout.encode(K=[stiffness] * 3 + [50.0] * 3))
        assert not terminated
        blocks = (slice(0, 3), slice(3, 6))
        worst = max(worst, *(force_amplification(base.arm.gains.inertia[b, b], own_inertia[b, b]) for b in blocks))
    env.close()
    assert worst <= 1.0 / DEFAULT_INERTIA_FLOOR + 1e-9


def _switching_law(params):
    """A pumping law parameterised by its two stiffnesses (N/m) and the phase at which it stiffens: stiff while
    ``offset · v > threshold * |offset| |v|`` (threshold in (-1, 1); the issue's law is threshold 0)."""
    soft, stiff, threshold = params

    def schedule(offset, velocity):
        scale = float(np.linalg.norm(offset) * np.linalg.norm(velocity))
        return stiff if float(offset @ velocity) > threshold * scale else soft

    return schedule


@pytest.mark.slow
@pytest.mark.parametrize(("env_id", "trials"), [("impedance_gym/Reach-v0", 40), ("impedance_gym/PegInHole-v0", 20)])
def test_cma_es_finds_no_schedule_that_breaks_the_bound(env_id, trials):
    optuna = pytest.importorskip("optuna")
    optuna.logging.set_verbosity(optuna.logging.WARNING)

    def objective(trial):
        params = (
            trial.suggest_float("soft", 100.0, 2000.0, log=True),
            trial.suggest_float("stiff", 100.0, 2000.0, log=True),
            trial.suggest_float("threshold", -0.9, 0.9),
        )
        angle = trial.suggest_float("push_angle", 0.0, np.pi)  # in the x-z plane
        force = trial.suggest_float("push_force", 2.0, 20.0)
        zeta = trial.suggest_float("damping_ratio", 0.05, 1.0, log=True)
        result = rollout(
            env_id,
            schedule=_switching_law(params),
            passivity="tank",
            steps=40,
            push=(force * np.cos(angle), 0.0, force * np.sin(angle)),
            push_steps=trial.suggest_int("push_steps", 1, 15),
            fixed_gains={"K": [500.0] * 3 + [50.0] * 3, "damping_ratio": zeta},
        )
        return excess_over_tolerance(result, debt_counts=True)

    sampler = optuna.samplers.CmaEsSampler(
        x0={"soft": 100.0, "stiff": 1600.0, "threshold": 0.0, "push_angle": 0.0, "push_force": 20.0,
            "damping_ratio": 0.05, "push_steps": 10},
        seed=0,
    )  # fmt: skip
    study = optuna.create_study(direction="maximize", sampler=sampler)
    study.enqueue_trial({"soft": 100.0, "stiff": 1600.0, "threshold": 0.0, "push_angle": 0.0, "push_force": 20.0,
                         "damping_ratio": 0.05, "push_steps": 10})  # fmt: skip
    study.optimize(objective, n_trials=trials)
    assert study.best_value <= 0.0, (study.best_value, study.best_params)
