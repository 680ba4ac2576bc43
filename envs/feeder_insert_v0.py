"""``impedance_gym/FeederInsert-v0``: a peg carried with a tool-side vibration into a hole on a vibratory feeder.

## Description

PegInHole-v0's arm, peg and fixture (:mod:`impedance_gym.envs.peg_in_hole_v0`; the action
and the observation are v0's), with a tight hole (0.1 mm of play), the fixture on a vibratory
feeder, and a tool-side vibration during the transfer. Both vibrate at 15 Hz, above the
10 Hz Nyquist rate of the 20 Hz policy, and act at every physics step (500 Hz); amplitudes and
phases are drawn per episode. It carries UnitMass-v1's principle to the arm: one vibration asks
for a high impedance before contact, the other for a low one after, so no fixed gains serve
both and a two-phase schedule does, whatever the trajectory.

* **In free motion, a tool-side vibration** (say an unbalanced spindle on the tool, running
  while the part is carried): a force of constant magnitude ``A`` rotating in the world x-y
  plane, ``A (cos(w t + phi_d), sin(w t + phi_d), 0)``, on the peg (A ~ U(6, 11) N; faded in
  by a raised cosine over the first 0.2 s; it stops at the peg's first contact). It acts
  beyond the wrist F/T sensor, so **the F/T sensor measures it** (its norm reads A, tested),
  and the law's force feedback renders the designed ``M* e'' + B* e' + K* e = F`` against it:
  the tip's lateral tracking error ``e = x* - x`` circles with radius ``A / |Z(w)|``,
  ``Z(w) = K* - M* w^2 + i B* w``, whatever the virtual trajectory (it does not enter the
  error's dynamics). Until the first contact the tip must stay within
  ``tracking_tolerance`` (80 µm) of its virtual target in x-y (a precision transfer, e.g.
  through a guide): each step with a larger error costs ``tracking_penalty``, and the episode
  cannot succeed. This needs ``|Z| >= A / 80 µm``: 0.75 to 1.4 x 10^5 N/m.
* **In contact, the hole vibrates**: the fixture rides on a vibratory feeder
  (:mod:`~impedance_gym.envs.scenes.vibration`: two heavy slide joints whose springs make the
  fixture's x-y position an exact sampled sinusoid, ``a sin(w t + phi_v)`` along a random
  direction in x-y, a ~ U(0.45, 0.65) mm; 10^6 kg of drive inertia, so contact forces do not
  change it: within 1e-3 of a over an episode, tested). It is **not observed**: the
  observation's hole position is the fixture's rest position; the arm feels it only through
  the contact force (the F/T sensor). With 0.1 mm of play the engaged peg is carried along:
  the walls impose the motion, and the lateral contact force ripples with amplitude
  ``a |Z| |Z_w| / |Z + Z_w|`` (``Z_w`` the walls' contact impedance), about ``a |Z|`` while
  ``|Z| << |Z_w|``. Its step mean, ``(2 / pi) a |Z|``, must stay at or below ``jam_force``
  (50 N) at every step, else the part jams (fretting damage): the episode ends, failed. This
  needs ``|Z| <= 50 N / ((2 / pi) a)``: 1.2 to 1.75 x 10^5 N/m.

**The impedance at 15 Hz is the inertia's.** With ``w^2 = 8883 s^-2``, ``M* w^2`` is 6.2 x 10^4
N/m at the lightest lateral M* the arm admits (7.0 kg: the 0.6 inertia floor on this pose's
Lambda, diag 8.3 / 8.5 / 15.8 kg at ``armature_scale`` 0.02) and 2.9 x 10^5 N/m at 4 x Lambda;
K* (at most 5000 N/m) changes ``|Z(w)|`` by under 10 %, the damper by up to 50 % at K* = 5000 N/m,
zeta = 2 (``B* w = 2 zeta sqrt(K* M*) w``). So the task's gains mode is ``variable_full``: the
inertia is the lever, as on real arms, where only the rendered inertia and damping answer
vibrations well above the loop's bandwidth. (K* still matters at low frequency: see below.)

**What the formulas leave out** (measured, ``tests/test_feeder_insert_v0.py``, through ``gym.make``):

* the error circle is ``A / |Z|`` x 1.14 at M* = 15 kg (K* 5000 N/m, zeta 1), x 1.15 at 19 kg,
  x 1.52 at 37 kg (tested within [1, 1.2] up to 2 x Lambda, [1.2, 1.6] at 4 x Lambda): the force
  feedback lags one physics step (0.19 rad at 15 Hz), and a heavy M* cancels most of the measured
  force with that lagging copy;
* the fade-in leaves a slow transient whose size falls with K* (median largest error on the
  selection episodes below: 118-305 µm at K* = 500 N/m, 61-164 µm at 5000 N/m), and the descent
  couples into the lateral error (10-15 µm at 3 mm per step, 37 µm at 5 mm per step with an abrupt
  slow-down), so the transfer needs stiff, heavy and damped gains, not only a high ``|Z(w)|``;
* the engaged step-mean force is ``(2 / pi) a |Z|`` x 1.00 at M* = 11.6 kg, x 0.94 at 17 kg and
  x 0.59 at 39 kg (the walls' compliance in series; tested within [0.9, 1.5], [0.8, 1.3],
  [0.3, 0.8]); the peg's entry through the vibrating chamfer adds transients, so the episode's
  largest step mean is 1.2-1.4 x the steady value at zeta >= 1 (up to 2.3 x at zeta 0.3; measured
  in a probe at a = 0.6 mm).

**No fixed (K*, zeta, M*) in the bounds meets both for every draw.** By the formulas alone the
tracking needs ``|Z| >= 1.4 x 10^5`` N/m at A = 11 N and the jam limit ``|Z| <= 1.2 x 10^5`` N/m
at a = 0.65 mm; one ``|Z|`` serves a draw only if ``A a <= 50 N x 80 µm x pi / 2 = 6.3 N·mm``.
With the effects above the window closes: per unit of draw, the best transfer gains (M* 4 x
Lambda, K* 5000 N/m, zeta 2) err by 7.2 µm/N (all A pass) but press 105 N/mm (only a <= 0.48 mm
passes, 15 % of the draws), the lightest by 17 µm/N (no A passes) at 56 N/mm (every a passes); in
between, e.g. M* 1.2 x Lambda, zeta 2: 10.8 µm/N (A <= 7.4 N, 28 %) and 87 N/mm (a <= 0.57 mm,
62 %), about 17 % of the draws. **The two-phase schedule** (the card's hand schedule,
:func:`~impedance_gym.policies.schedules.feeder_insert_hand`): M* 4 x Lambda, K* 5000 N/m, zeta 2
laterally until contact, then M* at its low bound (0.75 x Lambda, floored to about 7 kg), K*
500 N/m, zeta 1, meets both for every draw (63 N/mm in contact: a <= 0.79 mm). The gain rate
limit (a factor 2 per step) takes 3 steps from the one to the other; the first touch of a heavy
peg on the vibrating chamfer bounces it off for about that long (measured), which is why the
switch can wait for the contact. Vertically stiff (5000 N/m) throughout to push.

The scripted baseline (:class:`~impedance_gym.policies.scripted.FeederGuardedInsert`) is
force-aware: it never moves laterally before contact, descends (at most 5 mm per step, the
trajectory scale, so the transfer lasts at least 0.5 s, 0.3 s beyond the fade-in: it cannot be
raced), slows near the observed hole top, stops at the first observed force above its threshold
(14 N: the F/T reads the tool vibration's A, up to 11 N), then regulates the pressing force
(30 N: the walls' friction, 0.4 x the lateral ripple, resists the insertion) with an admittance on
the virtual target. It satisfies the oracle's force-aware trajectory interface
(``SEARCH_SPACE``), so the best fixed gains get the best trajectory of that family.

Reflected inertia: the base's ``armature_scale`` defaults to 0.02 here, as on PegInHole-v1, for
the same reason (robosuite's ``5 / (i + 1)`` kg·m² rotor inertia makes the tip's Lambda 21-43 kg,
and the floor then keeps M* above 13 kg: the light phase could not go below ``|Z|`` = 1.2 x 10^5
N/m; see PegInHole-v1's spec).

## Gap (issue 27): measured before the oracle's force-aware line

Measured by (from the worktree's parent; 584 s on 2 cores shared with four other jobs)::

    PYTHONPATH=. python impedance_gym/tests/feeder_gap.py --out runs/feeder_gap.json

Both sides run :class:`~impedance_gym.policies.scripted.FeederGuardedInsert` and the same vertical
(5000 N/m, zeta 1, M* 1 x Lambda) and rotational (50 N·m/rad, zeta 1) gains; the fixed side's lateral
(K*, zeta, M*) is the best of a 24-point grid (K* 500, 5000 N/m x zeta 0.5, 1, 2 x M* 0.75, 1.2, 2,
4 x Lambda; 10 selection episodes each, seeds 20000-20009), whose 4 best each also tried the two
other trajectory variants of the script (slower approach; stronger press); the schedule tried the
same three trajectories. Evaluation: n = 50, seeds 90000-90049 (disjoint), the same seeds for both.

| configuration | success (95 % Wilson) | tracking violated | jammed | median largest step-mean lateral force (N) |
|---|---|---:|---:|---:|
| best fixed (K* 5000 N/m, zeta 1, M* 2 x Lambda; default trajectory) | 0.04 [0.01, 0.13] | 0.72 | 0.80 | 51.6 |
| hand schedule (default trajectory) | **0.96** [0.87, 0.99] | 0.04 | 0 | 34.5 |
| hand - best fixed (paired, bootstrap 95 %) | **+0.92** [+0.84, +0.98] | | | |

In hindsight, on the evaluation episodes themselves (a check that favours the fixed gains), the
next selection candidates reach 0.10 [0.04, 0.21] (M* 1.2 x Lambda, zeta 2), 0.06 (2 x Lambda,
zeta 2), 0.02 (2 x Lambda, zeta 0.5) and 0 (4 x Lambda, zeta 2, the schedule's free phase held:
jammed in 92 %); the schedule beats the best of them by +0.86 [+0.76, +0.94]. On the selection
episodes every grid point either violates the tolerance or jams:

Success / tracking violated / jammed (fractions of 10 episodes):

| K* (N/m) | zeta | M* 0.75 x Lambda | 1.2 x | 2 x | 4 x |
|---:|---:|---|---|---|---|
| 500 | 0.5 | 0.0 / 1.0 / 0.0 | 0.0 / 1.0 / 0.2 | 0.0 / 1.0 / 0.8 | 0.0 / 1.0 / 1.0 |
| 500 | 1 | 0.0 / 1.0 / 0.0 | 0.0 / 1.0 / 0.1 | 0.0 / 1.0 / 0.7 | 0.0 / 1.0 / 1.0 |
| 500 | 2 | 0.0 / 1.0 / 0.0 | 0.0 / 1.0 / 0.0 | 0.0 / 0.9 / 0.7 | 0.0 / 0.9 / 1.0 |
| 5000 | 0.5 | 0.0 / 1.0 / 0.0 | 0.0 / 1.0 / 0.0 | 0.1 / 0.8 / 0.7 | 0.0 / 0.7 / 1.0 |
| 5000 | 1 | 0.0 / 1.0 / 0.0 | 0.0 / 1.0 / 0.0 | 0.2 / 0.7 / 0.7 | 0.0 / 0.4 / 1.0 |
| 5000 | 2 | 0.0 / 1.0 / 0.0 | 0.1 / 0.8 / 0.3 | 0.2 / 0.3 / 0.8 | 0.0 / 0.1 / 1.0 |

The median largest tracking error and largest step-mean lateral force:

| K* (N/m) | zeta | M* 0.75 x Lambda | 1.2 x | 2 x | 4 x |
|---:|---:|---|---|---|---|
| 500 | 0.5 | 305 µm, 30 N | 257 µm, 39 N | 303 µm, 52 N | 145 µm, 56 N |
| 500 | 1 | 267 µm, 30 N | 207 µm, 38 N | 233 µm, 53 N | 133 µm, 66 N |
| 500 | 2 | 218 µm, 30 N | 167 µm, 40 N | 174 µm, 51 N | 118 µm, 56 N |
| 5000 | 0.5 | 164 µm, 27 N | 128 µm, 38 N | 97 µm, 50 N | 92 µm, 56 N |
| 5000 | 1 | 144 µm, 31 N | 113 µm, 40 N | 90 µm, 52 N | 79 µm, 62 N |
| 5000 | 2 | 106 µm, 39 N | 92 µm, 48 N | 68 µm, 57 N | 61 µm, 58 N |

The whole gap is the gains': neither failure can be answered by the trajectory (the error circle and
the transient are the impedance's response to a force the policy cannot cancel at 20 Hz; the
jam is the impedance's response to a motion it cannot follow), and the fixed side's trajectory
variants changed its selection success by at most 0.1.

## Oracle (issue 27): a trajectory-proof gap

Measured by (1118 s on 2 cores shared with four other jobs; it needs ``--gains variable_full``, the
oracle's default being ``variable_kd``, and M* grid values as multiples of Lambda: the relative bounds
make ``PhaseGains.M`` ratios)::

    impedance-gym oracle --env impedance_gym/FeederInsert-v0 --gains variable_full --episodes 50 \
        --select-episodes 10 --search-episodes 4 --budget 6000 --top-k 3 \
        --grid-K lateral=500,5000 vertical=5000 rotation=50 --grid-zeta 0.5 1 2 \
        --grid-M lateral=0.75,1.2,2,4 vertical=1 --out runs/oracle/feeder_v0

(24-point grid, 14 754 env steps; each CMA-ES search 20 trials of a 6000-step budget; n = 50
evaluation episodes on seed 0, selection on seed 1, search on seed 2; the scripted trajectory is the
force-aware :class:`~impedance_gym.policies.scripted.FeederGuardedInsert` at its defaults, the
force-aware lines search its 9 params jointly with the gains.)

| configuration | success | peak force (N) |
|---|---|---|
| best fixed (K* 5000 N/m, zeta 2, M* 0.75 / 0.75 / 1 x Lambda) | 0.02 [0, 0.06] | 194 [178, 212] |
| best fixed, force-aware trajectory searched jointly (trial 4) | 0 [0, 0] | 158 [149, 166] |
| hand schedule (best schedule on the selection episodes, 0.7 there) | **0.94** [0.86, 1] | 208 [191, 228] |
| optimised schedule (CMA-ES on the return, trial 0) | 0.70 [0.56, 0.82] | 223 [203, 243] |
| optimised schedule, force-aware trajectory (trial 3) | 0.58 [0.44, 0.72] | 243 [216, 271] |
| hand - best fixed (paired) | **+0.92** [0.84, 0.98]: gap | +14 [-7, 33]: no gap |
| hand - best fixed, force-aware trajectory (paired) | **+0.94** [0.86, 1]: gap | +51 [31, 72]: no gap |

Every grid point scored 0 success on the selection episodes (the best fixed is the best by return).
Verdict on success: **trajectory-proof gap**. The peak force (the impacts of the arm's inertia on the
vibrating chamfer, 150-250 N for a few ms) has no gap; the task's force criterion is the step mean.
(The oracle's CMA-ES maximises the return, so its schedules lose success against the hand one.)



## Action space, observation space

PegInHole-v0's (``variable_full`` by default: ``[trajectory (6) | K* (6) | zeta (6) | M* (6)]``,
M* as multiples of diag Lambda in 0.75-4), with a trajectory scale of 5 mm and 0.05 rad per step
(v0: 1 cm). The task's observation entries are v0's; the hole position is the fixture's rest
position (its vibration is not observed) with v0's estimate noise (0.5 mm here).

## Rewards

v0's terms (approach, descent, insertion, success, excess_force), then:

* ``tracking`` (``tracking_penalty``, 5): -1 on a step during which, before the first contact,
  the lateral tracking error exceeded ``tracking_tolerance``;
* ``jammed``: 0, except on a step that jams the part: that step's reward is then
  ``worst_step_reward() * (T - t + 1)`` (``info["reward/jammed"]``), as a divergence, so that
  jamming never pays better than going on. ``worst_step_reward()`` is v0's minus the tracking
  penalty.

## Episode End

Truncated after 80 steps (4 s); terminated when the part jams (``info["jammed"]``) or the
simulation diverges. Success (``info["is_success"]`` at the last step) is v0's (the tip inside
the moving opening and at least 3 cm deep) and no tracking violation and not jammed.

## Info

v0's, plus ``feeder_amplitude`` (m), ``disturbance_amplitude`` (N), ``touched`` (the peg has
touched something: the tool vibration is off), ``tracking_error_step`` and ``tracking_error_max``
(m, the largest lateral ``|x* - x|`` over the step's physics steps before the first contact, and
over the episode), ``tracking_violated``, ``lateral_force_mean`` and ``lateral_force_peak`` (N, the
step mean and peak over its physics steps of the true contact force on the tool in x-y, from
MuJoCo's ``cfrc_ext`` less the applied tool vibration), ``lateral_force_max`` (N, the episode's
largest step mean) and ``jammed``.

## Arguments

PegInHole-v0's (same meaning; defaults below where they differ), the base env's
(``gains="variable_full"``, ``armature_scale=0.02``, ``max_spring_wrench=(100, 4)``,
``gain_bounds["K"]`` 50-5000 N/m translational), plus (Cartesian space only: ``space="joint"`` raises
``UnsupportedSpaceError``, since the tracking tolerance is a lateral distance):

| Parameter             | Default          | Meaning                                                       |
|-----------------------|------------------|---------------------------------------------------------------|
| feeder_amplitude      | (0.00045, 0.00065) | range of a, m (uniform per episode), in [0, 5 mm]           |
| feeder_freq           | 15.0             | Hz                                                            |
| disturbance_amplitude | (6.0, 11.0)      | range of A, N (uniform per episode), in [0, 200]              |
| disturbance_freq      | 15.0             | Hz                                                            |
| disturbance_ramp      | 0.2              | fade-in (raised cosine), s                                    |
| tracking_tolerance    | 8e-5             | largest lateral ``|x* - x|`` before the first contact, m      |
| tracking_penalty      | 5.0              | weight of the ``tracking`` term                               |
| jam_force             | 50.0             | largest step-mean lateral contact force, N                    |
| clearance             | 0.0001           | hole width minus peg width, m (v0: 0.001)                     |
| hole_randomisation    | 0.0              | m (v0: 0.005): the fixture stands below the start tip         |
| hole_position_noise   | 0.0005           | m (v0: 0.002)                                                 |

``reset(options=...)`` accepts ``feeder_amplitude``, ``feeder_direction`` (rad), ``feeder_phase``,
``disturbance_amplitude`` and ``disturbance_phase`` (rad): pins for evaluation and tests. The
draws follow v0's, in that order, so a seed gives v0's hole estimate.

## Version History

* v0: new (issue 27).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import mujoco
import numpy as np

from ..control.exceptions import InvalidTaskArgumentError
from .peg_in_hole_v0 import SUCCESS_DEPTH, PegInHoleEnv
from .scenes.feeder import ImpedanceFeederScene
from .scenes.vibration import Shaker
from .task_terms import in_range, interval, positive, raised_cosine_fade, reward_weights

ARMATURE_SCALE = 0.02
"""``armature_scale`` default (PegInHole-v1's): robosuite's rotor inertia x 0.02 (0.1 kg·m² on joint 1)."""
MAX_SPRING_WRENCH = (100.0, 4.0)
"""``max_spring_wrench`` default, N and N·m per axis (PegInHole-v1's)."""
K_BOUNDS = ([50.0] * 3 + [5.0] * 3, [5000.0] * 3 + [200.0] * 3)
"""``gain_bounds["K"]`` default in Cartesian space (N/m, N·m/rad; PegInHole-v1's)."""
EPISODE_DRAWS = ("feeder_amplitude", "feeder_direction", "feeder_phase", "disturbance_amplitude", "disturbance_phase")
"""What a reset draws after v0's draws, in this order (each can be pinned by ``reset(options=...)``)."""


class FeederInsertEnv(PegInHoleEnv):
    """Insert a peg, carried with a tool-side vibration, into a hole on a vibratory feeder; see the module docstring."""

    robosuite_task = ImpedanceFeederScene.__name__
    applies_tool_force: ClassVar[bool] = True
    spaces: ClassVar[tuple[str, ...]] = ("cartesian",)
    trajectory_scale = (0.005, 0.05)
    default_armature_scale = ARMATURE_SCALE
    default_max_spring_wrench = MAX_SPRING_WRENCH
    reset_options: ClassVar[frozenset[str]] = frozenset(EPISODE_DRAWS)

    def __init__(self, gains: str = "variable_full", gain_bounds: Mapping[str, Any] | None = None,
                 **kwargs: Any) -> None:  # fmt: skip
        gain_bounds = {"K": K_BOUNDS, **dict(gain_bounds or {})}
        self._pins: Mapping[str, float] = {}
        super().__init__(gains=gains, gain_bounds=gain_bounds, **kwargs)

    def _configure_task(
        self,
        feeder_amplitude: tuple[float, float] = (0.00045, 0.00065),
        feeder_freq: float = 15.0,
        disturbance_amplitude: tuple[float, float] = (6.0, 11.0),
        disturbance_freq: float = 15.0,
        disturbance_ramp: float = 0.2,
        tracking_tolerance: float = 8e-5,
        tracking_penalty: float = 5.0,
        jam_force: float = 50.0,
        clearance: float = 0.0001,
        hole_randomisation: float = 0.0,
        hole_position_noise: float = 0.0005,
        **v0_kwargs: Any,
    ) -> None:
        self.feeder_range = interval("feeder_amplitude", feeder_amplitude, within=(0.0, 0.005))
        self.feeder_freq = in_range("feeder_freq", feeder_freq, 0.0, 100.0, low_open=True)
        self.disturbance_range = interval("disturbance_amplitude", disturbance_amplitude, within=(0.0, 200.0))
        self.disturbance_freq = in_range("disturbance_freq", disturbance_freq, 0.0, 100.0, low_open=True)
        self.disturbance_ramp = positive("disturbance_ramp", disturbance_ramp)
        self.tracking_tolerance = positive("tracking_tolerance", tracking_tolerance)
        self.jam_force = in_range("jam_force", jam_force, 0.0, 1000.0, low_open=True)
        super()._configure_task(clearance=clearance, hole_randomisation=hole_randomisation,
                                hole_position_noise=hole_position_noise, **v0_kwargs)  # fmt: skip
        self.weights.update(reward_weights(tracking=("tracking_penalty", tracking_penalty)))
        self.shaker: Shaker | None = None
        self._start_draws(0.0, 0.0, 0.0, 0.0, 0.0)

    def _start_draws(self, a: float, direction: float, phase: float, amplitude: float, disturbance_phase: float,
                     ) -> None:  # fmt: skip
        self.feeder_amplitude, self.feeder_direction, self.feeder_phase = a, direction, phase
        self.disturbance_amplitude, self.disturbance_phase = amplitude, disturbance_phase
        self.touched = self.tracking_violated = self.jammed = False
        self.tracking_error_max = self.tracking_error_step = 0.0
        self.lateral_force_max = self.lateral_force_mean = self.lateral_force_peak = 0.0
        self._lateral_sum, self._lateral_count, self._skip_first = 0.0, 0, False
        self._applied = np.zeros(3)
        self._t0 = 0.0
        self._violation = False

    # -- reset -----------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Gymnasium's reset; ``options`` may pin any of :data:`EPISODE_DRAWS` (finite numbers).

        Raises:
            InvalidTaskArgumentError: an unknown option or a value that is not a finite number (nothing changes).
        """
        pins = dict(options or {})
        unknown = sorted(set(pins) - self.reset_options)
        if unknown:
            raise InvalidTaskArgumentError(
                f"reset options has unknown keys {unknown}; valid keys are {sorted(self.reset_options)}"
            )
        for key, value in pins.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InvalidTaskArgumentError(f"reset option {key} must be a finite number, got {value!r}")
            if key.endswith("amplitude") and value < 0:
                raise InvalidTaskArgumentError(f"reset option {key} must be >= 0, got {value!r}")
        self._pins = pins
        try:
            return super().reset(seed=seed)
        finally:
            self._pins = {}

    def _reset_task(self) -> None:
        super()._reset_task()  # v0's draws first: a seed gives v0's hole estimate
        if self.shaker is None:  # the model is compiled once (robosuite's hard_reset=False keeps it)
            self.shaker = Shaker(self.model, self.sim_env.feeder_joint_names, self.feeder_freq)
        # Bound at every reset: an unpickled env (EzPickle copies a new instance's __dict__) must not call the
        # instance it was built from.
        self.sim_env.physics_step_callback = self._physics_step
        rng, pins = self.np_random, self._pins
        draws = (
            rng.uniform(*self.feeder_range),
            rng.uniform(0.0, math.pi),
            rng.uniform(0.0, 2.0 * math.pi),
            rng.uniform(*self.disturbance_range),
            rng.uniform(0.0, 2.0 * math.pi),
        )
        values = [float(pins.get(name, value)) for name, value in zip(EPISODE_DRAWS, draws, strict=True)]
        self._start_draws(*values)
        a, direction = values[0], values[1]
        self.shaker.start(self.data, a * np.array([math.cos(direction), math.sin(direction)]), values[2])
        self.data.xfrc_applied[self.peg_body_id] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._t0 = float(self.data.time)

    # -- every physics step --------------------------------------------------------------------
    def _lateral_contact_force(self) -> float:
        """The last physics step's contact force on the tool in world x-y, N: ``cfrc_ext`` (which counts the applied
        force too) less the tool vibration applied at that step."""
        total = self.data.cfrc_ext[self.arm.tool_body_ids, 3:].sum(axis=0) - self._applied
        return float(math.hypot(total[0], total[1]))

    def _record_lateral(self) -> None:
        force = self._lateral_contact_force() if self.touched else 0.0
        self.lateral_force_peak = max(self.lateral_force_peak, force)
        self._lateral_sum += force
        self._lateral_count += 1

    def _physics_step(self) -> None:
        """Called by the scene once per physics step, after ``mj_step1`` and the law: books the last physics step's
        contact force, detects the first contact, and sets this step's tool vibration and tracking error."""
        d = self.data
        if self._skip_first:  # cfrc_ext still holds the previous policy step's last physics step (booked there)
            self._skip_first = False
        else:
            self._record_lateral()
        if not self.touched:
            peg = self.sim_env.peg_geom_id
            contact = d.contact
            self.touched = bool(d.ncon) and bool(np.any((contact.geom1 == peg) | (contact.geom2 == peg)))
        if self.touched:
            self._applied = np.zeros(3)
        else:
            t = d.time - self._t0
            envelope = raised_cosine_fade(t, self.disturbance_ramp)
            angle = 2.0 * math.pi * self.disturbance_freq * t + self.disturbance_phase
            self._applied = envelope * self.disturbance_amplitude * np.array([math.cos(angle), math.sin(angle), 0.0])
            target, tip = self.arm.target_position, d.site_xpos[self.arm.site_id]
            self.tracking_error_step = max(self.tracking_error_step, math.hypot(target[0] - tip[0], target[1] - tip[1]))
        d.xfrc_applied[self.peg_body_id, :3] = self._applied

    def _step(self, decoded):
        self.lateral_force_peak = self.tracking_error_step = 0.0
        self._lateral_sum, self._lateral_count, self._skip_first = 0.0, 0, True
        return super()._step(decoded)

    def _task_failure(self) -> str | None:
        # Called once after every stable step, before the reward.
        self._record_lateral()  # the step's last physics step
        self.lateral_force_mean = self._lateral_sum / max(1, self._lateral_count)
        self.lateral_force_max = max(self.lateral_force_max, self.lateral_force_mean)
        self.tracking_error_max = max(self.tracking_error_max, self.tracking_error_step)
        self._violation = self.tracking_error_step > self.tracking_tolerance
        self.tracking_violated = self.tracking_violated or self._violation
        if self.lateral_force_mean > self.jam_force:
            self.jammed = True
            return "jammed"
        return None

    # -- geometry: the hole moves with the feeder ----------------------------------------------
    def feeder_offset(self) -> np.ndarray:
        """The fixture's displacement from its rest position now, world (3,), m."""
        offset = np.zeros(3)
        if self.shaker is not None:
            offset[:2] = self.shaker.position(self.data)
        return offset

    def tip_in_hole_frame(self) -> np.ndarray:
        return self.hole_rotation.T @ (self._ee_pose()[0] - self.hole_top - self.feeder_offset())

    # -- rewards and info ------------------------------------------------------------------------
    def _reward_terms(self) -> dict[str, float]:
        terms = super()._reward_terms()
        terms["tracking"] = -self.weights["tracking"] if self._violation else 0.0
        return terms

    def worst_step_reward(self) -> float:
        """v0's bound minus the tracking penalty (-7.5 by default)."""
        return super().worst_step_reward() - self.weights["tracking"]

    def _is_success(self) -> bool:
        return super()._is_success() and not self.jammed and not self.tracking_violated

    def _task_info(self) -> dict[str, Any]:
        info = super()._task_info()
        info.update(
            feeder_amplitude=self.feeder_amplitude,
            disturbance_amplitude=self.disturbance_amplitude,
            touched=self.touched,
            tracking_error_step=self.tracking_error_step,
            tracking_error_max=self.tracking_error_max,
            tracking_violated=self.tracking_violated,
            lateral_force_mean=self.lateral_force_mean,
            lateral_force_peak=self.lateral_force_peak,
            lateral_force_max=self.lateral_force_max,
            jammed=self.jammed,
        )
        return info


__all__ = ["EPISODE_DRAWS", "SUCCESS_DEPTH", "FeederInsertEnv"]
