"""The energy tank bounds the impedance energy under adversarial gain schedules (issue 26), through ``gym.make``.

The bound: ``V(t) + T(t) <= V(0) + T(0) + W(t) + TOL``, with V the impedance energy from the observation and
``info`` (translational and rotational), T the tank's energy (a tank in debt counts as empty), W the push's work on
the arm integrated over the physics steps (``tank_energy.py``). TOL is 10 % of ``V(0) + T(0) + W`` plus 0.05 J: it
covers what the arm gains from torque saturation within the physics steps before the tank's debt raises the damping
(measured 0.22 J on the issue's schedule, bound 7.0 J), the one-physics-step-old ideal feedback, and the observation's
float32 rounding. On 737b34c's tank the fast case exceeds the bound by 51.6 J over 200 steps.
"""

import numpy as np
import pytest
from tank_energy import pumping, rollout

RELATIVE_TOL, ABSOLUTE_TOL = 0.1, 0.05  # J


def excess_over_tolerance(result) -> float:
    """Largest ``V + T - (V(0) + T(0) + W) - TOL`` over the rollout, J (> 0: the bound is broken)."""
    rhs = result.impedance[0] + max(result.tank[0], 0.0) + result.work
    return float((result.excess() - (RELATIVE_TOL * rhs + ABSOLUTE_TOL)).max())


def test_the_issues_pumping_schedule_stays_within_the_bound():
    # The issue's setup: 20 N along x for 10 steps, K* 100 N/m moving away and 1600 N/m returning, zeta 0.05.
    result = rollout(schedule=pumping(), passivity="tank", steps=60)
    assert not result.diverged
    assert result.work[-1] > 1.0  # the push did work: the bound is not trivially V(0) + T(0)
    assert excess_over_tolerance(result) <= 0.0


def _switching_law(params):
    """A pumping law parameterised by its two stiffnesses (N/m) and the phase at which it stiffens: stiff while
    ``offset · v > threshold * |offset| |v|`` (threshold in (-1, 1); the issue's law is threshold 0)."""
    soft, stiff, threshold = params

    def schedule(offset, velocity):
        scale = float(np.linalg.norm(offset) * np.linalg.norm(velocity))
        return stiff if float(offset @ velocity) > threshold * scale else soft

    return schedule


@pytest.mark.slow
@pytest.mark.parametrize(("env_id", "trials"), [("impedance_gym/Reach-v0", 16), ("impedance_gym/PegInHole-v0", 10)])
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
        return excess_over_tolerance(result)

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
