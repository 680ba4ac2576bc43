"""Polish-v0: polish a trail on a vibrating workpiece after a transfer with a vibrating spindle (issue 27).

## Description
Wipe-v1's scene, tool, trail, unobserved table height (here ±5 mm) and reward terms
(:mod:`impedance_gym.envs.wipe_v1`), with two vibrations at 25 Hz, above the 10 Hz Nyquist rate of the 20 Hz
policy, acting in the physics at every physics step, so that only the impedance (the law, at 500 Hz) can answer
them and no trajectory can (issue 27's design principle, carried over from UnitMass-v1):

* **In free motion, the spindle shakes the tool.** A force ``A sin(2 pi f_s t + phi_s)`` along the tool's normal
  (world z; A ~ U(``spindle_amplitude``) = 10-11 N, f_s 25 Hz, faded in over 0.3 s) is applied to the tool body
  at every physics step until the tool first touches the part (true contact force > 0.5 N), which stops it. It
  acts beyond the wrist, so **the wrist F/T sensor measures it** (in the observation it aliases to 5 Hz; the law
  feeds it back like any contact force). Until the touch, the tool's vibration must stay within
  ``tracking_tolerance`` (30 µm): every 4 policy steps (200 ms: 5 periods of 25 Hz and 4 of the policy rate), the
  tracking error ``x* - x`` sampled at every physics step is fitted with an offset, a trend and a 25 Hz sinusoid
  (:func:`lock_in`); the sinusoid's largest excursion (:func:`vibration_amplitude`) is the window's vibration.
  The offset and trend take the virtual trajectory's lag, and the policy rate's harmonics (its per-step pattern)
  drop out, so this measures the spindle's vibration, ``A / |Z(w)|`` with ``Z(w) = K* - M* w^2 + i B* w``,
  whatever the trajectory. A window above the tolerance costs ``tracking_penalty`` and forbids success.
* **In contact, the workpiece vibrates.** The table is a 1e6 kg body on an undamped vertical spring tuned to
  25 Hz (:mod:`impedance_gym.envs.scenes.polish`, driven by :class:`~impedance_gym.envs.scenes.vibration.Shaker`):
  it moves ``a sin(2 pi f_w t + phi_w)``, a ~ U(20, 21) µm, within 1 % (tested). **It is felt only through the
  contact force** (the F/T sensor; nothing observes the table).
  From ``band_grace`` (20) steps after the first touch, each 4-step window is judged on the true normal force
  sampled at every physics step: in band if its mean lies in ``force_band`` (5-15 N) and its 25 Hz ripple
  (the lock-in amplitude) is at most ``ripple_tolerance`` (6.6 N). The ripple is ``a |Z| |Z_w| / |Z + Z_w|``
  (``Z_w`` the contact's impedance): light normal impedance, small ripple. A window with a larger ripple costs
  ``ripple_penalty``.

**The lever is M*, not K* or zeta (read this before choosing a gains mode).** At 25 Hz the arm's impedance is its
inertia: with the inertia floor, M* >= 0.6 Lambda, about 6.5 kg or more along z at the table (``armature_scale``
0, below), so ``M* w^2 >= 160 kN/m``, against K* <= 2 kN/m and ``B* w = 2 zeta sqrt(K* M*) w`` <= 0.1 M* w^2
over the bounds. No (K*, zeta) moves ``|Z(25 Hz)|`` by more than 10 %: measured, zeta 1 against 2 changes the
free-motion vibration by under 1 µm, and K* does not enter. So the task is played in ``gains="variable_full"``,
and "no fixed gains meet both" means no fixed M* (with any K*, zeta). This is the physics: at contact-event
frequencies a real arm's impedance is its apparent inertia, and what impedance control can shape there is M*.

Why no fixed M* meets both (measured by ``python tests/polish_gap.py --table``: the force-aware trajectory,
:class:`~impedance_gym.policies.polish.PolishForceAware`, on seeds 300-303; vertical M* as a ratio r of diag
Lambda, zeta 1; laterally r = 4, zeta 2; K* 1500 / 1500 / 2000 N/m; A 10-11 N, a 20-21 µm):

===============  ===============================  ==================================
 r (z)            free-motion vibration (µm)       contact ripple, median window (N)
===============  ===============================  ==================================
 0.5              50-57                            4.2-5.8
 0.75             44-50                            4.9-6.0
 1.0              35-40                            6.3-8.0
 1.25             30-34                            6.8-7.6
 1.5              28-31                            8.0-8.6
 2.5              22-27                            8.3-11.2
 hand: 4 -> 0.5   20-24                            4.1-5.5
===============  ===============================  ==================================

Free motion needs r >= 1.5-2.5 (30 µm at A = 10-11 N), contact r <= 0.75-1 (6.6 N at a = 20-21 µm): every fixed
r fails one. The two-phase schedule (:func:`~impedance_gym.policies.polish.polish_hand`): r = 4 and zeta 2 until
the observed force first exceeds 12.5 N (above the spindle's reading), then r = 0.5 (the floor) along the normal,
r = 4 in the tangent plane (the trail is followed laterally, heavy).
The margins are modest (10-30 %), since the M* the arm can render spans only about 6.5 to 45 kg effective
along z at 25 Hz: a heavy M* renders lighter than designed, see below.

**Measured caveats.** (1) With M* far above Lambda, the law feeds the F/T reading (one physics step old) back with
a gain ``1 - Lambda / M*`` near 1: at M* = 70 kg the vibration is 2.0-2.3 times ``A / |Z|``: the arm renders
about 40 kg (tested as a known limit). (2) In contact the spring ``M* (x* - x)''`` pushes on the part: a virtual
trajectory whose speed jumps by 1 mm per step is 60 N at M* = 60 kg. The force-aware trajectory therefore changes
its height speed by at most 0.2 mm per step per step in contact; with a jerky trajectory every M* chatters.
(3) robosuite's armature makes diag Lambda 30.5 / 32.9 / 47.6 kg at the start pose; ``armature_scale`` 0 (this
task's default) gives 7.6 / 9.9 / 16.2 kg, nearer the real Panda's few kg: with the armature, M* at the floor
would be about 30 kg and every |Z| four times larger, so the tolerances would be a few µm.

## Action space
Wipe-v0's. ``gain_bounds["M"]`` default (0.5, 4) (ratios, :data:`M_RATIO_BOUNDS`): the lowest action reaches the
inertia floor (the suite's 0.75 stops above it); the schedule's ``PhaseGains.M`` are these ratios.

## Observation space
Wipe-v1's (the nominal table top; nothing of either vibration but the F/T reading).

## Rewards
Wipe-v0's terms and weights, plus ``tracking`` (``-tracking_penalty`` on a step closing a window above the
tolerance before the touch) and ``ripple`` (``-ripple_penalty`` on a step closing a contact window whose ripple
is above ``ripple_tolerance``); ``worst_step_reward()`` is Wipe's minus both. Breaking (``force_limit``, 200 N
here: the landing of a heavy M* is not what this task tests) and divergence are paid as Wipe-v1's.

## Episode end
Truncated after 200 steps; terminated as Wipe-v1 (broken or diverged). Success (``info["is_success"]`` at the
last step): no tracking violation, at least ``success_fraction`` (0.5) of the trail wiped, at least
``in_band_fraction`` (0.8) of the judged contact windows in band, not broken.

## Info
Wipe-v1's, plus ``spindle_amplitude`` (N), ``vibration_amplitude`` (m), ``touched``, ``tracking_error_max``
(m, the largest window vibration before the touch), ``tracking_violated``, ``ripple_max`` (N) and
``band_windows`` (windows judged); ``in_band_fraction`` is over the judged windows.

## Arguments
Wipe-v1's (defaults changed: ``table_height_range`` (-0.005, 0.005) m, ``force_limit`` 200 N,
``success_fraction`` 0.5, ``in_band_fraction`` 0.8, ``armature_scale`` 0, ``gain_bounds["M"]`` (0.5, 4)), plus:
(Cartesian space only: ``space="joint"`` raises ``UnsupportedSpaceError``, since the tolerances are Cartesian.)

======================  =================  ================================================================
argument                default            meaning
======================  =================  ================================================================
spindle_amplitude       (10, 11)           range of A, N (uniform per episode)
spindle_freq            25                 Hz; with 4-step windows at 20 Hz, a multiple of 5 Hz (whole periods)
spindle_ramp            0.3                fade-in (raised cosine), s
vibration_amplitude     (2.0e-5, 2.1e-5)   range of a, m
vibration_freq          25                 Hz (the shaker's spring is tuned to it), a multiple of 5 Hz
tracking_tolerance      3.0e-5             largest window vibration before the touch, m
tracking_window         4                  policy steps per judged window (free motion and contact)
ripple_tolerance        6.6                largest 25 Hz ripple of an in-band window, N
band_grace              20                 steps after the first touch before windows are judged
tracking_penalty        1.0                weight of ``tracking``
ripple_penalty          1.0                weight of ``ripple``
======================  =================  ================================================================

``reset(options=...)`` accepts ``spindle_amplitude`` and ``vibration_amplitude`` (pins for one reset). A seed
gives Wipe-v1's table and trail draws, then A, phi_s, a, phi_w.

## Formula checks (``tests/test_polish_v0.py``, through ``gym.make``)
* The table's motion: within 1 % of ``a sin(w t + phi)``.
* Free motion, held still, A = 10 N, M* at the floor: the window vibration is ``A / |Z(w)|`` within 10 % at 15 and
  25 Hz (measured ratios 1.008 at the start pose, 0.93 near the table). At M* = 70 kg it is over 1.5 times
  ``A / |Z|`` (the limit above).
* Contact, held at about 10 N: ``a |Z| |Z_w| / |Z + Z_w|`` with ``Z`` the designed impedance and ``Z_w`` fitted on
  two M* (6.5 and 42.5 kg: ``Z_w`` = 2.1e5 + 5.2e5 i N/m, MuJoCo's soft contact, damping-dominated at 25 Hz)
  predicts the ripple at 20 kg within 10 % (measured 6 %) and at 74 kg within 8 % (not tested).

## Gap (issue 27): measured before the oracle's force-aware line
Measured by (2 cores shared with other jobs; 1254 s)::

    PYTHONPATH=<parent of the package> python tests/polish_gap.py --select 3 --episodes 50

Both sides in ``gains="variable_full"``, each with the force-aware trajectory (:class:`~impedance_gym.policies.
polish.PolishForceAware`) at two settings (force_ref 10 N, admittance 0.3; 9 N, 0.15), the same for both. Fixed
side: 12 points, vertical M* ratio {0.5, 0.75, 1, 1.25, 1.5, 2.5} x zeta {1, 2}, lateral ratio 4 and zeta 2,
K* 1500 / 1500 / 2000 N/m (24 candidates); schedule side: the hand schedule (2 candidates). Each candidate on 3
selection seeds (50000-50002; key: success, then the in-band fraction); the chosen ones on 50 evaluation seeds
(60000-60049, seen by no choice). Success with 95 % Wilson intervals; the paired difference with a 95 %
percentile bootstrap (10 000 resamples):

=================================================  ===================  ===========================================
configuration                                      success (n = 50)     why it fails
=================================================  ===================  ===========================================
best fixed (M* ratio z 0.5, zeta 1; 10 N, 0.3)     0.00 [0.00, 0.07]    free-motion vibration 36-69 µm > 30 µm (all)
hand schedule (9 N, 0.15)                          1.00 [0.93, 1.00]    (vibration 16-27 µm; every band >= 0.8)
hand - best fixed (paired)                         +1.00 [1.00, 1.00]
=================================================  ===================  ===========================================

On the selection seeds no fixed point succeeded (the best in-band fractions: 0.95 at ratio 0.5, which fails the
free motion; 0.21 at 1.5 and 0.09 at 2.5, whose vibration passes more often). As a conservative check, three
more fixed points were run on the same 50 evaluation seeds, each with its better trajectory on the selection
(``--also-fixed "1.0,1.0;1.5,2.0;2.5,2.0"``; run as an equivalent script reusing the selection above): ratio 1,
zeta 1: 0.02 [0.00, 0.10] (vibration over 30 µm in 84 % of the episodes, band met in 44 %); 1.5, zeta 2: 0.00
[0.00, 0.07] (20 %, 0 %); 2.5, zeta 2: 0.00 [0.00, 0.07] (0 %, 0 %). The hand schedule minus each: +0.98
[0.94, 1.00], +1.00, +1.00. The margins are the table's: the schedule's vibration (16-27 µm over the 50
evaluation episodes) and ripple sit 10-40 % inside the tolerances.

## Oracle (issue 27): the official run, with the force-aware line
One command (1829 s on 2 cores shared with two other jobs)::

    impedance-gym oracle --env impedance_gym/Polish-v0 --gains variable_full --episodes 50 \
        --select-episodes 4 --search-episodes 2 --budget 6000 --top-k 2 --grid-K lateral=1500 vertical=2000 \
        --grid-zeta 1 2 --grid-M lateral=4 vertical=0.5,0.75,1,1.25,1.5,2.5 --out runs/oracle/polish_v0

The grid is the gap table's (vertical M* ratio x zeta, lateral ratio 4), on the task's scripted baseline (the
force-aware family at its defaults); both CMA-ES lines searched the gains
(M* included) and :class:`~impedance_gym.policies.polish.PolishForceAware`'s params jointly, 6000 env steps
each. n = 50 evaluation episodes (seeds no choice saw), 95 % bootstrap CIs:

==================================================  ===================  ===============  ================
configuration                                       success              force RMSE (N)   peak force (N)
==================================================  ===================  ===============  ================
best fixed, grid (M* ratio z 1.25, zeta 2)          0.04 [0, 0.10]       9.36             44.8
best fixed, force-aware trajectory (searched)       **0.00** [0, 0]      7.49             38.9
hand schedule (chosen on the selection)             **0.96** [0.90, 1]   7.53             55.8
optimised schedule                                  0.78 [0.66, 0.88]    5.04             37.4
optimised schedule, force-aware trajectory          0.90 [0.82, 0.98]    4.42             27.7
==================================================  ===================  ===============  ================

Verdict, the hand schedule against the best fixed gains with the best force-aware trajectory (paired, n = 50):
success +0.96 [0.90, 1.00], **trajectory-proof gap**; force RMSE +0.04 [-0.66, 0.78] N and peak force +16.9
[8.0, 25.6] N, no gap (the hand schedule lands with r = 4, heavy). Against the same fixed line the optimised
schedule with the force-aware trajectory also wins on force RMSE (-3.07 [-4.38, -1.90] N, 41 %) and peak force
(-11.2 [-21.4, -3.5] N, 29 %), but the selection chose the hand schedule, so the verdict is on success only.

## Version history
* v0: new (issue 27).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ..control.exceptions import InvalidTaskArgumentError
from . import law_kernel
from .scenes.polish import ImpedancePolishScene
from .scenes.vibration import Shaker
from .task_terms import faded_sine, in_range, interval, non_negative, positive, reward_weights
from .wipe_v1 import WipeV1Env

TOUCH_THRESHOLD = 0.5
"""N: a true contact force on the tool above this is the first touch, which stops the spindle."""


spindle_force = faded_sine
"""The spindle's axial vibration force (N, along world z, the tool's normal) at ``time`` (s) since the episode
began: ``A sin(w t + phi)``, faded in by a raised cosine over ``ramp`` s (exactly 1 from then on)."""


def lock_in(times: np.ndarray, values: np.ndarray, freq: float) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares fit of ``c + d t + a cos(w t) + b sin(w t)`` to ``values`` (n,) or (n, k) at ``times`` (n,)
    (s): returns ``(c, (a, b))``, the offset (k,) and the (2, k) quadrature amplitudes at ``freq`` (Hz). The
    offset and the trend take what varies slower; over whole periods of ``freq`` and of the 20 Hz policy rate
    (4 steps at 25 Hz: 5 and 4 periods), the policy rate's harmonics (the virtual trajectory's per-step pattern)
    do not enter ``(a, b)``."""
    t = times - times[0]
    omega = 2.0 * math.pi * freq
    basis = np.column_stack((np.ones_like(t), t, np.cos(omega * t), np.sin(omega * t)))
    coef, *_ = np.linalg.lstsq(basis, values, rcond=None)
    return coef[0], coef[2:4]


def vibration_amplitude(samples: np.ndarray, freq: float) -> float:
    """The tool's vibration at the spindle frequency in a window of tracking errors: ``samples`` (n, 4) rows
    ``(t (s), e_x, e_y, e_z (m))``, ``e = x* - x``: the semi-major axis (m) of the ellipse :func:`lock_in` fits
    at ``freq`` (its largest excursion; ``|e_z|``'s amplitude for the axial spindle)."""
    _, quadrature = lock_in(samples[:, 0], samples[:, 1:], freq)
    return float(np.linalg.svd(quadrature.T, compute_uv=False)[0])


class CompiledSpindle:
    """:meth:`PolishV0Env._spindle` compiled (:func:`~impedance_gym.envs.law_kernel.spindle_wrench`), for the
    compiled loop of :meth:`~impedance_gym.envs.impedance_arm.ImpedanceArm.run_physics_steps`: the same wrench,
    first touch and records (``_step_errors``, ``_forces_window``), bit for bit; the arm checks one physics step of
    it against ``_spindle`` before it uses it (:class:`~impedance_gym.envs.impedance_arm.CompiledProfile`)."""

    kernel = staticmethod(law_kernel.spindle_physics_step)
    evaluate_kernel = staticmethod(law_kernel.spindle_wrench)

    def __init__(self, env: PolishV0Env) -> None:
        self.env = env
        self.verified = False
        self.spindle = np.zeros(law_kernel.SPINDLE_SIZE)
        self.errors, self.forces = np.empty((32, 4)), np.empty((32, 2))

    def begin(self, arm: Any, count: int) -> tuple:
        env, k = self.env, law_kernel
        spindle = self.spindle
        spindle[k.SPINDLE_AMPLITUDE], spindle[k.SPINDLE_PHASE] = env.spindle_amplitude, env.spindle_phase
        spindle[k.SPINDLE_FREQ], spindle[k.SPINDLE_RAMP] = env.spindle_freq, env.spindle_ramp
        spindle[k.SPINDLE_START], spindle[k.SPINDLE_THRESHOLD] = env._spindle_start, TOUCH_THRESHOLD
        spindle[k.SPINDLE_TOUCHED] = float(env._touched)
        user = arm.user_wrench
        spindle[k.SPINDLE_USER_FLAG] = 0.0 if user is None else 1.0
        spindle[k.SPINDLE_USER : k.SPINDLE_USER + 6] = 0.0 if user is None else user
        spindle[k.SPINDLE_ERRORS] = spindle[k.SPINDLE_FORCES] = 0.0
        if len(self.errors) < count:
            self.errors, self.forces = np.empty((count, 4)), np.empty((count, 2))
        return spindle, self.errors, self.forces

    def end(self, arm: Any) -> None:
        env, spindle, k = self.env, self.spindle, law_kernel
        env._touched = bool(spindle[k.SPINDLE_TOUCHED])
        env._step_errors.extend(map(tuple, self.errors[: int(spindle[k.SPINDLE_ERRORS])].tolist()))
        env._forces_window.extend(map(tuple, self.forces[: int(spindle[k.SPINDLE_FORCES])].tolist()))

    def evaluate(self, arm: Any) -> tuple:
        compiled = arm._compiled
        compiled.ensure_packed(arm)
        compiled._set_applied(arm.external_wrench)  # the last physics step's, as _spindle sees it
        extra = self.begin(arm, 1)
        self.evaluate_kernel(compiled.layout, compiled.values, *extra, float(arm.data.time), arm.substep * arm.dt)
        spindle, k = self.spindle, law_kernel
        errors = self.errors[: int(spindle[k.SPINDLE_ERRORS])].copy()
        forces = self.forces[: int(spindle[k.SPINDLE_FORCES])].copy()
        env = self.env
        return (compiled.applied[1:].copy(), bool(spindle[k.SPINDLE_TOUCHED]), errors, forces,
                len(env._step_errors), len(env._forces_window))  # fmt: skip

    def confirm(self, arm: Any, expected: tuple) -> None:
        wrench, touched, errors, forces, errors_before, forces_before = expected
        env = self.env
        python_errors = np.array(env._step_errors[errors_before:], dtype=float).reshape(-1, 4)
        python_forces = np.array(env._forces_window[forces_before:], dtype=float).reshape(-1, 2)
        self.verified = (
            np.array_equal(wrench, arm.external_wrench) and touched == env._touched
            and np.array_equal(errors, python_errors) and np.array_equal(forces, python_forces)
        )  # fmt: skip


M_RATIO_BOUNDS = (0.5, 4.0)
"""Polish-v0's default ``gain_bounds["M"]`` (ratios to diag Lambda): the arm default's 4 at the top, and 0.5 at
the bottom, below the suite's 0.75, so that the lightest action reaches the inertia floor (0.6 Lambda, raised
where Lambda is coupled): in contact the lightest M* is what the ripple asks for."""


class PolishV0Env(WipeV1Env):
    """Polish along a trail on a vibrating workpiece after a transfer with a vibrating spindle (module docstring)."""

    def __init__(self, *args: Any, gain_bounds: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        super().__init__(*args, gain_bounds={"M": M_RATIO_BOUNDS, **dict(gain_bounds or {})}, **kwargs)

    robosuite_task = ImpedancePolishScene.__name__
    applies_tool_force: ClassVar[bool] = True
    spaces: ClassVar[tuple[str, ...]] = ("cartesian",)
    default_armature_scale: ClassVar[float] = 0.0
    reset_options: ClassVar[frozenset[str]] = frozenset({"spindle_amplitude", "vibration_amplitude"})

    def _configure_task(
        self,
        spindle_amplitude: tuple[float, float] = (10.0, 11.0),
        spindle_freq: float = 25.0,
        spindle_ramp: float = 0.3,
        vibration_amplitude: tuple[float, float] = (2.0e-5, 2.1e-5),
        vibration_freq: float = 25.0,
        tracking_tolerance: float = 3.0e-5,
        tracking_penalty: float = 1.0,
        ripple_tolerance: float = 6.6,
        ripple_penalty: float = 1.0,
        tracking_window: int = 4,
        band_grace: int = 20,
        table_height_range: tuple[float, float] = (-0.005, 0.005),
        force_band: tuple[float, float] = (5.0, 15.0),
        force_limit: float = 200.0,
        success_fraction: float = 0.5,
        in_band_fraction: float = 0.8,
        **weights: float,
    ) -> None:
        super()._configure_task(
            table_height_range=table_height_range,
            force_band=force_band,
            force_limit=force_limit,
            success_fraction=success_fraction,
            in_band_fraction=in_band_fraction,
            **weights,
        )
        self.spindle_range = interval("spindle_amplitude", spindle_amplitude, within=(0.0, 50.0))
        self.spindle_freq = in_range("spindle_freq", spindle_freq, 1.0, 100.0)
        self.spindle_ramp = positive("spindle_ramp", spindle_ramp)
        self.vibration_range = interval("vibration_amplitude", vibration_amplitude, within=(0.0, 0.002))
        self.vibration_freq = in_range("vibration_freq", vibration_freq, 1.0, 100.0)
        self.tracking_tolerance = positive("tracking_tolerance", tracking_tolerance)
        window = tracking_window
        if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 1:
            raise InvalidTaskArgumentError(f"tracking_window must be a positive integer, got {tracking_window!r}")
        self.tracking_window = int(tracking_window)
        if isinstance(band_grace, bool) or not isinstance(band_grace, (int, np.integer)) or band_grace < 0:
            raise InvalidTaskArgumentError(f"band_grace must be a non-negative integer, got {band_grace!r}")
        self.band_grace = int(band_grace)
        self.ripple_tolerance = positive("ripple_tolerance", ripple_tolerance)
        self.weights.update(
            reward_weights(tracking=("tracking_penalty", tracking_penalty), ripple=("ripple_penalty", ripple_penalty))
        )
        self.spindle_amplitude = self.vibration_amplitude = 0.0
        self.spindle_phase = self.vibration_phase = 0.0

    def _setup_scene(self) -> None:
        super()._setup_scene()
        # the table's spring, tuned to vibration_freq (the scene is compiled once: hard_reset=False)
        self.shaker = Shaker(self.model, self.sim_env.shaker_joint_names, self.vibration_freq)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        options = dict(options or {})
        unknown = set(options) - self.reset_options
        if unknown:
            raise InvalidTaskArgumentError(
                f"unknown reset options {sorted(unknown)}; accepted: {sorted(self.reset_options)}"
            )
        self._pins = options
        return super().reset(seed=seed, options=None)

    def _reset_task(self) -> None:
        super()._reset_task()  # the table height and the trail first: a seed gives Wipe-v1's draws
        rng, pins = self.np_random, getattr(self, "_pins", {})
        self.spindle_amplitude = float(rng.uniform(*self.spindle_range))
        self.spindle_phase = float(rng.uniform(0.0, 2.0 * np.pi))
        self.vibration_amplitude = float(rng.uniform(*self.vibration_range))
        self.vibration_phase = float(rng.uniform(0.0, 2.0 * np.pi))
        if "spindle_amplitude" in pins:
            self.spindle_amplitude = non_negative("spindle_amplitude", pins["spindle_amplitude"])
        if "vibration_amplitude" in pins:
            self.vibration_amplitude = in_range("vibration_amplitude", pins["vibration_amplitude"], 0.0, 0.002)
        self.shaker.start(self.data, [self.vibration_amplitude], self.vibration_phase)  # data.time is 0 here
        self._touched = False
        self._step_errors: list[np.ndarray] = []
        self._tracking_error_step = 0.0
        self._tracking_error_max = 0.0
        self._tracking_violated = False
        self._forces_window: list[tuple[float, float]] = []
        self._windows = self._band_windows = 0
        self.ripple_max = 0.0
        self.ripples: list[float] = []  # per judged window, N
        self.window_means: list[float] = []

    def _start_episode(self) -> None:
        super()._start_episode()
        self._window_samples = self.tracking_window * round(1.0 / (self.control_freq * self.model.opt.timestep))
        self._spindle_start = float(self.data.time)
        # also at A = 0: the profile checks the tracking, then records the contact force, at every physics step
        self.arm.set_external_wrench_profile(self._spindle, CompiledSpindle(self))

    # -- the spindle, at every physics step --------------------------------------------------------
    def _spindle(self, time: float) -> np.ndarray:
        """The applied wrench of this physics step; also checks the tracking and the first touch (the state is
        this physics step's, after ``mj_step1``)."""
        arm = self.arm
        wrench = np.zeros(6)
        applied = arm.external_wrench[:3] if arm.external_wrench is not None else 0.0
        contact = arm._tool_external_force() - applied  # cfrc_ext: the last physics step's, less the spindle
        if self._touched:
            self._forces_window.append((time, float(contact[2])))  # the part's push on the tool: F_n
            return wrench
        if np.linalg.norm(contact) > TOUCH_THRESHOLD:
            self._touched = True
            return wrench
        target = arm.segment.sample(arm.substep * arm.dt).position
        self._step_errors.append((time, *(target - self.data.site_xpos[arm.site_id])))
        wrench[2] = spindle_force(
            self.spindle_amplitude, self.spindle_phase, self.spindle_freq, self.spindle_ramp, time - self._spindle_start
        )
        return wrench

    def _reward_terms(self) -> dict[str, float]:
        terms = super(WipeV1Env, self)._reward_terms()  # Wipe-v0's terms; the in-band count is this class's
        terms["ripple"] = 0.0
        if self._touched:
            self._contact_steps += 1
            if self._contact_steps <= self.band_grace:  # the landing settles first
                self._forces_window = []
            elif len(self._forces_window) >= self._window_samples:
                samples = np.array(self._forces_window)
                self._forces_window = []
                mean, quadrature = lock_in(samples[:, 0], samples[:, 1], self.vibration_freq)
                ripple = float(np.hypot(*quadrature))
                low, high = self.force_band
                self.ripple_max = max(self.ripple_max, ripple)
                self.ripples.append(ripple)
                self.window_means.append(float(mean))
                self._windows += 1
                rippled = ripple > self.ripple_tolerance
                self._band_windows += int(not rippled and low <= float(mean) <= high)
                terms["ripple"] = -self.weights["ripple"] if rippled else 0.0
        if self._touched:
            self._step_errors = []  # a window the touch cut short is not judged
        elif len(self._step_errors) >= self._window_samples:
            self._tracking_error_step = vibration_amplitude(np.array(self._step_errors), self.spindle_freq)
            self._step_errors = []
        violated = self._tracking_error_step > self.tracking_tolerance
        self._tracking_error_max = max(self._tracking_error_max, self._tracking_error_step)
        self._tracking_error_step = 0.0
        self._tracking_violated = self._tracking_violated or violated
        terms["tracking"] = -self.weights["tracking"] if violated else 0.0
        return terms

    @property
    def band_fraction(self) -> float:
        """Fraction of the judged windows in band: mean normal force in the band and ripple within tolerance
        (0 before the first judged window)."""
        return self._band_windows / self._windows if self._windows else 0.0

    def worst_step_reward(self) -> float:
        """Wipe's, and the ``tracking`` penalty."""
        return super().worst_step_reward() - self.weights["tracking"] - self.weights["ripple"]

    def _is_success(self) -> bool:
        return super()._is_success() and not self._tracking_violated

    def _task_info(self) -> dict[str, Any]:
        return {
            **super()._task_info(),
            "spindle_amplitude": self.spindle_amplitude,
            "vibration_amplitude": self.vibration_amplitude,
            "touched": self._touched,
            "tracking_error_max": self._tracking_error_max,
            "tracking_violated": self._tracking_violated,
            "ripple_max": self.ripple_max,
            "band_windows": self._windows,
        }
