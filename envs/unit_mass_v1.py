"""``impedance_gym/UnitMass-v1``: UnitMass-v0's press, with a trade-off that changes at contact (issue 12). Pure numpy.

## Description

UnitMass-v0's body, law, wall and uncertain surface (:mod:`impedance_gym.envs.unit_mass_v0`;
the action and the observation are v0's), 0.3 m away instead of 0.1 m, with two
15 Hz vibrations, above the 10 Hz Nyquist rate of the 20 Hz policy, drawn per episode:

* **in free motion, a disturbance force** ``A sin(2 pi f_d t + phi_d)`` pushes
  the body until its first contact with the wall (A ~ U(``disturbance_amplitude``),
  1–4 N; faded in over the first 0.3 s). The force is measured, like any external
  force, so the closed loop stays the designed ``M* e'' + B* e' + K* e = tau_ext``
  with ``e = q* - q``: the tracking error is ``A / |Z(w)|``,
  ``Z(w) = K* - M* w^2 + i B* w``, whatever the virtual trajectory (it does not
  enter the error's dynamics). Until the first contact the body must stay within
  ``tracking_tolerance`` (1 mm) of q* (a tight guide): each step with a larger
  ``|q* - q|`` costs ``tracking_penalty`` and the episode cannot succeed. This needs
  ``|Z| >= A / 1 mm``, 1000–4000 N/m: stiff, or heavily damped. At the largest goal
  increment the approach takes at least 0.7 s, so it cannot be raced inside the fade-in.
* **in contact, the surface vibrates**: the wall stands at
  ``s + a sin(2 pi f_v t + phi_v)`` (a ~ U(``vibration_amplitude``), 0.5–1.5 mm).
  Pressed on it, the body's force ripples by ``a |Z| |Z_w| / |Z + Z_w|``
  (``Z_w`` the wall's impedance, ``1e4 + 94 i`` N/m), and a goal planned from
  where the body touched is off by up to ``K* a``; both must stay within the
  band's 2 N half width for the 0.5 s hold: soft and lightly damped.

Levers used (issue 12): **a trade-off between tracking and contact force**
that **changes within the episode** (free motion, then contact), on top of
v0's **uncertain contact** and **hard force limit**. Not used: axes needing
different stiffness (one axis).

With M* = 0.1 kg (``variable_kd`` does not set it), no fixed (K*, zeta) in the
bounds meets both: free motion needs ``|Z| >= 1000`` (A = 1 N) to 4000 N/m
(4 N), contact about ``0.93 a |Z| + K* a <= 2 N``, i.e. ``|Z| <= 1300`` to
2150 N/m. The two-phase schedule 3000 N/m at zeta 2 (|Z| = 6860 N/m) until
contact, then 300 N/m at zeta 0.5 (|Z| = 783 N/m) meets both for every draw.
The tests hold the simulation to both formulas within 8 %.

The scripted baseline (:class:`~impedance_gym.policies.scripted.UnitMassGuardedPress`)
is a guarded move whose contact does not depend on the gains: full speed to 2.5
standard deviations of the estimate's error before the estimate, then 5 cm/s until
the force reading exceeds 0.5 N, then the goal ``10 N (1/K* + 1/k_wall)`` past where
it touched. Without the two vibrations it succeeds at every fixed K* tried
(200–3000 N/m, tested), so the gap below is the vibrations', not the script's.

## Rewards

v0's terms, then:

* ``tracking`` (``tracking_penalty``, 5): -1 on a step with a physics step before the first
  contact where ``|q* - q| > tracking_tolerance``;
* ``failed``: 0, except on a step that ends the episode by the force limit: it then makes
  that step's reward ``worst_step_reward() * (T - t + 1)``, as ``diverged`` does, so that
  the safety stop never pays better than going on (v0's, paid only its ``over_limit``
  penalty, can). ``worst_step_reward()`` is v0's minus the tracking penalty.

## Episode End

Truncated after 80 steps (4 s); terminated as v0 (the force limit, or divergence), with
``info["failure"] = "force_limit"`` for the limit (None otherwise). Success is v0's (the
force held in the band for 0.5 s, never above the limit) and no tracking violation.

## Info

v0's, plus ``disturbance_amplitude`` (N), ``vibration_amplitude`` (m), ``touched``
(the wall has pushed on the body, which ends the disturbance), ``tracking_error_max``
(m, the largest ``|q* - q|`` before the first touch), ``tracking_violated`` and ``failure``.

## Arguments

v0's (same defaults, except ``surface_range`` (0.28, 0.32) m), plus:

| Parameter             | Default          | Meaning                                              |
|-----------------------|------------------|------------------------------------------------------|
| disturbance_amplitude | (1.0, 4.0)       | range of A, N (uniform per episode)                  |
| disturbance_freq      | 15.0             | Hz                                                   |
| disturbance_ramp      | 0.3              | fade-in (raised cosine), s                           |
| vibration_amplitude   | (0.0005, 0.0015) | range of a, m (uniform per episode)                  |
| vibration_freq        | 15.0             | Hz                                                   |
| tracking_tolerance    | 0.001            | largest ``|q* - q|`` before the first contact, m    |
| tracking_penalty      | 5.0              | weight of the ``tracking`` term                      |

``reset(options=...)`` also accepts ``disturbance_amplitude`` and ``vibration_amplitude`` (pins for
evaluation). The randomisation draws v0's values first, so a seed gives v0's surface draw (at v1's range).
``gym.make_vec(..., vectorization_mode="vector_entry_point")`` gives the numpy-batched
:class:`~impedance_gym.envs.unit_mass_v1_vector.UnitMassV1VectorEnv` (bit-identical bodies).

## Oracle (issue 12): a gap

Measured by (44-point grid, K* 10–3000 N/m × zeta 0.5–2; CMA-ES 83 trials, 60 337 env steps;
n = 50 evaluation episodes, seed 0; 212 s on 2 cores shared with a training run)::

    impedance-gym oracle --env impedance_gym/UnitMass-v1 --episodes 50 --select-episodes 30 \
        --search-episodes 10 --budget 60000 --top-k 5 --out runs/oracle/unitmass_v1

| configuration | success | time to success (s) | peak force (N) |
|---|---|---|---|
| best fixed (K* 448.1 N/m, zeta 2) | 0.04 [0, 0.10] | 2.1 (n=2) | 20.2 [19.8, 20.6] |
| hand schedule (= optimised: CMA-ES found no better) | **1.00** [1, 1] | 1.94 [1.88, 1.99] | **12.8** [12.1, 13.4] |
| hand − best fixed (paired) | +0.96 [0.90, 1.00]: **gap** | +0.05 (n=2): no gap | −7.4 [−8.1, −6.7], 37 %: **gap** |

### With the force-aware trajectory (issue 27): trajectory-proof on success

The same command with the oracle's force-aware lines (the card's
:class:`~impedance_gym.policies.force_aware.UnitMassGuardedAdmittance`: full speed to 2.5 sigma before the
estimate, a guarded approach, then admittance on the force reading; CMA-ES over the fixed (K*, zeta) and its 7
params jointly from the best grid point, 76 trials, 60 195 env steps; the schedule family and the same params
from the hand schedule, 80 trials, 60 694 env steps; 1319 s on a CPU shared with other jobs)::

    impedance-gym oracle --env impedance_gym/UnitMass-v1 --episodes 50 --select-episodes 30 \
        --search-episodes 10 --budget 60000 --top-k 5 --out runs/oracle/unitmass_v1_traj

| configuration | success | time to success (s) | peak force (N) |
|---|---|---|---|
| best fixed (K* 448.1 N/m, zeta 2), scripted | 0.04 [0, 0.10] | 2.1 (n=2) | 20.2 [19.8, 20.6] |
| hand schedule (best schedule), scripted | **1.00** [1, 1] | 1.94 [1.88, 1.99] | 12.8 [12.1, 13.4] |
| best fixed (K* 1816 N/m, zeta 1.65), force-aware trajectory | 0.00 [0, 0] | - | 13.6 [13.3, 13.9] |
| schedule, force-aware trajectory (kept its start) | 1.00 [1, 1] | 2.49 [2.43, 2.55] | 11.4 [11.0, 11.8] |
| hand − best fixed, scripted (paired) | +0.96 [0.90, 1.00]: **gap** | +0.05: no gap | −7.4 [−8.1, −6.7], 37 %: gap |
| hand − best fixed, force-aware (paired) | +1.00 [1, 1]: **gap** | (n=0) | −0.82 [−1.48, −0.18], 6 %: no gap |
| verdict | **trajectory-proof gap** | no gap | trajectory gap |

On success the gap survives the best trajectory found: no fixed (K*, zeta) meets both vibrations, whatever the
virtual trajectory (it does not enter the tracking error's dynamics). The peak-force gap is a trajectory gap:
the admittance trajectory presses to about 10 N at a fixed K* too (while failing the tracking tolerance).

## Version History

* v1: new (issue 12), beside v0 (which stays the learning-sanity task and a control).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ..control.exceptions import InvalidTaskArgumentError
from .task_terms import faded_sine, interval, non_negative, positive, reward_weights
from .unit_mass_v0 import UnitMassEnv

Values = float | np.ndarray
"""A float for one body, an (N,) array for the batched env."""


def wall_motion(surface: Values, amplitude: Values, phase: Values, freq: float, time: Values) -> tuple[Values, Values]:
    """The vibrating wall's position and velocity (m, m/s) at ``time`` (s): ``surface + a sin(w t + phi)``.

    numpy's sin and cos, for floats as for arrays, so one body and the batched env
    (:mod:`impedance_gym.envs.unit_mass_v1_vector`) agree bit for bit.
    """
    omega = 2.0 * np.pi * freq
    angle = omega * time + phase
    return surface + amplitude * np.sin(angle), omega * amplitude * np.cos(angle)


disturbance_force = faded_sine
"""The free-motion disturbance (N) at ``time`` (s): ``A sin(w t + phi)``, faded in by a raised cosine over ``ramp``
seconds (:func:`~impedance_gym.envs.task_terms.faded_sine`)."""


EPISODE_DRAWS = ("disturbance_amplitude", "disturbance_phase", "vibration_amplitude", "vibration_phase")
"""What :func:`draw_episode` draws, in its order."""


def draw_episode(rng: np.random.Generator, env: UnitMassV1Env) -> tuple[float, float, float, float]:
    """One episode's :data:`EPISODE_DRAWS` from ``rng`` (after v0's draws): the single env's and each body's of
    the batched env, so that both consume a generator alike."""
    return (
        float(rng.uniform(*env.disturbance_range)),
        float(rng.uniform(0.0, 2.0 * np.pi)),
        float(rng.uniform(*env.vibration_range)),
        float(rng.uniform(0.0, 2.0 * np.pi)),
    )


class UnitMassV1Env(UnitMassEnv):
    """UnitMass-v0 with a free-motion disturbance and a vibrating surface (see the module docstring)."""

    reset_options: ClassVar[frozenset[str]] = UnitMassEnv.reset_options | {
        "disturbance_amplitude",
        "vibration_amplitude",
    }

    def __init__(
        self,
        disturbance_amplitude: tuple[float, float] = (1.0, 4.0),
        disturbance_freq: float = 15.0,
        disturbance_ramp: float = 0.3,
        vibration_amplitude: tuple[float, float] = (0.0005, 0.0015),
        vibration_freq: float = 15.0,
        tracking_tolerance: float = 0.001,
        tracking_penalty: float = 5.0,
        surface_range: tuple[float, float] = (0.28, 0.32),
        **kwargs: Any,
    ) -> None:
        self.disturbance_range = interval("disturbance_amplitude", disturbance_amplitude, within=(0.0, 100.0))
        self.disturbance_freq = positive("disturbance_freq", disturbance_freq)
        self.disturbance_ramp = positive("disturbance_ramp", disturbance_ramp)
        self.vibration_range = interval("vibration_amplitude", vibration_amplitude, within=(0.0, 0.05))
        self.vibration_freq = positive("vibration_freq", vibration_freq)
        self.tracking_tolerance = positive("tracking_tolerance", tracking_tolerance)
        self._disturbance_amplitude = 0.0
        self._disturbance_phase = 0.0
        self._vibration_amplitude = 0.0
        self._vibration_phase = 0.0  # the wall's draws, read by v0's first _set_initial_state (which sets the rest)
        super().__init__(surface_range=surface_range, **kwargs)
        self.reward_weights.update(reward_weights(tracking=("tracking_penalty", tracking_penalty)))
        if self.vibration_range[1] >= self.surface_range[0]:
            raise InvalidTaskArgumentError(
                f"vibration_amplitude must stay below the nearest surface, got {vibration_amplitude} and "
                f"surface_range {self.surface_range}"
            )

    # -- state ----------------------------------------------------------------------------------
    def _set_initial_state(self, q0: float, surface: float, estimate: float) -> None:
        super()._set_initial_state(q0, surface, estimate)
        self._touched = False
        self._tracking_error_max = 0.0
        self._tracking_error_step = 0.0
        self._tracking_violated = False
        self._failure = None

    def worst_step_reward(self) -> float:
        """A lower bound on a stable step's reward: v0's, and the ``tracking`` penalty."""
        return super().worst_step_reward() - self.reward_weights["tracking"]

    def _reset_variant(self, rng: np.random.Generator, options: Mapping[str, Any]) -> None:
        (
            self._disturbance_amplitude,
            self._disturbance_phase,
            self._vibration_amplitude,
            self._vibration_phase,
        ) = draw_episode(rng, self)
        if "disturbance_amplitude" in options:
            self._disturbance_amplitude = non_negative("disturbance_amplitude", options["disturbance_amplitude"])
        if "vibration_amplitude" in options:
            self._vibration_amplitude = non_negative("vibration_amplitude", options["vibration_amplitude"])

    # -- the two vibrations ---------------------------------------------------------------------
    def _wall_force(self, q: float, qd: float, time: float = 0.0) -> float:
        wall, wall_velocity = wall_motion(
            self._surface, self._vibration_amplitude, self._vibration_phase, self.vibration_freq, time
        )
        penetration = q - wall
        if penetration <= 0.0:
            return 0.0
        return max(0.0, float(self.wall_stiffness * penetration + self.wall_damping * (qd - wall_velocity)))

    def _disturbance(self, time: float, force: float, tracking_error: float) -> float:
        if self._touched or force > 0.0:
            self._touched = True
            return 0.0
        self._tracking_error_step = max(self._tracking_error_step, abs(tracking_error))
        return float(
            disturbance_force(
                self._disturbance_amplitude, self._disturbance_phase, self.disturbance_freq, self.disturbance_ramp, time
            )
        )

    def _failure_terms(self, terms: dict[str, float], over_limit: bool, unstable: bool) -> bool:
        violated = self._tracking_error_step > self.tracking_tolerance and not unstable
        self._tracking_error_max = max(self._tracking_error_max, self._tracking_error_step)
        self._tracking_error_step = 0.0
        self._tracking_violated = self._tracking_violated or violated
        terms["tracking"] = -self.reward_weights["tracking"] if violated else 0.0
        if self._failure is None and not unstable and over_limit and self.terminate_on_force_limit:
            self._failure = "force_limit"
        failed = self._failure is not None and not unstable
        terms["failed"] = 0.0
        if failed:  # the step pays the worst stable rate for itself and each step it cuts off
            remaining = max(1, self.episode_steps - self._steps + 1)
            terms["failed"] = self.worst_step_reward() * remaining - sum(terms.values())
        return failed

    def _info(self) -> dict[str, Any]:
        info = super()._info()
        info.update(
            {
                "disturbance_amplitude": self._disturbance_amplitude,
                "vibration_amplitude": self._vibration_amplitude,
                "touched": self._touched,
                "tracking_error_max": self._tracking_error_max,
                "tracking_violated": self._tracking_violated,
                "failure": self._failure,
                "is_success": info["is_success"] and self._failure is None and not self._tracking_violated,
            }
        )
        return info
