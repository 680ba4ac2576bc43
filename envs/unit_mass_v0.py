"""``impedance_gym/UnitMass-v0``: the seed's trivial example (docs/law.md) as a contact task. Pure numpy.

## Description

A body "with no dynamics" moves along one axis, ``qdd + tau_ext = tau_cmd``
(docs/law.md, "The trivial example"). Its controller is the seed's law,
:func:`impedance_gym.control.joint_impedance_torque`, with the model portion
``alpha = 1``, ``beta = tau_ext^`` and exact force feedback
``tau_ext^ = tau_ext``, so the closed loop is exactly the designed
mass-spring-damper

    M* (qdd* - qdd) + B* (qd* - qd) + K* (q* - q) = tau_ext

at every physics step (the tests check it to 1e-9). The body starts at rest
near 0. A stiff spring wall (``wall_stiffness`` N/m with a little damping,
unilateral: it pushes, never pulls) stands at a position drawn per episode
from ``surface_range``. The policy sees that position only through an
estimate with a Gaussian error (``surface_noise``, drawn once per episode),
so it does not know where contact begins. The task: reach the surface, then
press on it with a force inside ``force_band`` for ``hold_time`` seconds,
never exceeding ``force_limit``.

With an exact model the body follows the virtual trajectory exactly in free
space whatever the gains; the gains matter at and after contact. Stiff gains
turn every millimetre of overtravel past the (uncertain) surface into a large
force, so they overshoot unless they creep towards the surface. Compliant
gains make contact harmless but build force only as fast as the virtual
trajectory can move past the surface (``max_increment`` per step), and chatter
on impact because their damping is small; very compliant ones cannot reach
the band at all within the virtual-trajectory range. A schedule (compliant
and well damped on entry, then stiffened until the force is in the band)
enters fast and presses at once.

The policy runs at ``control_freq`` (20 Hz); the law and the physics run at
``physics_freq`` (500 Hz, semi-implicit Euler). Between policy steps the
virtual trajectory follows :class:`impedance_gym.control.trajectory.JointSegment`'s
cubic: it starts where the last segment ended, with its velocity (C¹ across
steps), and reaches the new goal with the segment's mean velocity, so a steady
stream of increments moves q* at constant speed and q*, qd*, qdd* are
consistent (the basis is evaluated once per substep time). The feed-forward
``M* qdd* + B* qd*`` of the segment pushes on the wall too.

Sign convention (seed Eq. 1): ``tau_ext`` is the force the body exerts on its
surroundings, along +q. Against the wall it is the wall's reaction, reported
as the contact force (always >= 0); an external push F on the body adds -F.

## Action Space

``Box(-1, 1)``, float32, of size 1 (``fixed``), 2 (``variable_k``), 3
(``variable_kd``, the default) or 4 (``variable_full``); see
:mod:`impedance_gym.envs.action_space`. One gain axis (d = 1).

| Num | Slice         | Decodes to                                                   | Unit |
|-----|---------------|--------------------------------------------------------------|------|
| 0   | trajectory    | increment of the virtual goal q*: ``a * max_increment``      | m    |
| 1   | stiffness     | K*, log-linear in ``gain_bounds["K"]`` (variable_k and up)   | N/m  |
| 2   | damping_ratio | zeta, linear in ``gain_bounds["damping_ratio"]`` (_kd, _full)| -    |
| 3   | inertia       | M*, log-linear in ``gain_bounds["M"]`` (variable_full)       | kg   |

The virtual goal is clipped to ``VIRTUAL_RANGE`` = [-0.2, 0.8] m.
``B* = 2 zeta sqrt(K* M*)``. Gains outside the action hold their fixed
values. Finite actions outside [-1, 1] are clipped; NaN, inf or a wrong shape
raise ``ValueError`` (:class:`NonFiniteError`, :class:`ShapeError`) and leave
the environment exactly as it was.

## Observation Space

``Box(-inf, inf, (11,), float32)``:

| Num | Observation                                                         | Unit |
|-----|---------------------------------------------------------------------|------|
| 0   | body position q                                                     | m    |
| 1   | body velocity qd                                                    | m/s  |
| 2   | contact force reading at the end of the step (>= 0 without noise)   | N    |
| 3   | peak contact force during the last step                             | N    |
| 4   | virtual-trajectory goal q* (where the current segment ends)         | m    |
| 5   | virtual velocity at the goal (the segment's mean velocity)          | m/s  |
| 6   | current K*, unit coordinates of its bounds (saturates at ±1)        | -    |
| 7   | current zeta, unit coordinates of its bounds                        | -    |
| 8   | current M*, unit coordinates of its bounds                          | -    |
| 9   | time fraction ``t / horizon`` (horizon: the time limit by default)   | -    |
| 10  | surface position estimate (true position plus the episode's error)  | m    |

The force reading gets Gaussian noise if ``force_noise`` > 0; the law's
feedback stays exact, as the seed assumes.

## Rewards

A weighted sum of named terms. Each weighted term is in ``info`` as
``reward/<name>``, and they add up to the reward exactly (in this order):

* ``force`` (``force_reward_weight``, 1): mean over the step's physics
  substeps of a kernel that is 1 inside ``force_band`` and
  ``exp(-0.5 (d / w)^2)`` outside it, d the distance to the band and w its
  half width.
* ``progress`` (``progress_reward_weight``, 0.5): ``-gap / surface``, the
  free-space gap left to the true surface at the end of the step relative to
  the surface position, in [-1, 0]; 0 in contact.
* ``over_limit`` (``over_limit_penalty``, 10): -1 if the contact force
  exceeded ``force_limit`` at any substep (or the simulation went unstable).
* ``action_rate`` (``action_rate_cost_weight``, 0.05): minus the mean
  squared change of the clipped action since the previous step.
* ``diverged``: 0, except on a step where the simulation diverges: then it
  makes that step's reward ``worst_step_reward() * (T - t + 1)``, the worst a
  stable step can earn (``-(progress + over_limit + 4 action_rate weights)``,
  -10.7 by default) for that step and each one it cuts off (``T`` the time
  limit, ``t`` the step's index from 1), so diverging never pays better than
  going on.

## Starting State

q ~ U(-reset_noise_scale, reset_noise_scale), qd = 0, q* = q at rest, gains at the
fixed gains. Surface position ~ U(surface_range); estimate = position +
N(0, surface_noise). ``reset(options=...)`` accepts ``surface_position`` and
``surface_estimate`` (m) to pin them for evaluation; other keys raise.

## Episode End

* Truncation: the time limit, ``max_episode_steps=60`` at registration (3 s
  at 20 Hz), reported as ``truncated``, never ``terminated``. The time
  observation and the divergence penalty read ``episode_steps`` (default: the
  registration's 60). Unlike the arm envs, this id cannot learn a
  ``gym.make(..., max_episode_steps=N)`` by itself: Gymnasium forbids registered
  wrappers on an id with a vector entry point. Pass ``episode_steps=N`` with it.
* Termination: the contact force exceeds ``force_limit``
  (``terminate_on_force_limit``, default True: a safety stop, as on a real
  robot), or the simulation diverges: the state goes non-finite or beyond
  ``DIVERGED_POSITION`` (100 m) or ``DIVERGED_VELOCITY`` (1e4 m/s)
  (``info["sim_unstable"]``; the step returns the last sane state, with the
  ``over_limit`` penalty, and does not raise; if even that state is not finite,
  the observation is zeros, so no learner ever stores NaN).

Success is ``info["is_success"]`` at the episode's last step: the force has
stayed inside the band continuously for ``hold_time`` seconds at some point,
and never exceeded the limit. The hold is a one-shot event, so it latches;
the episode goes on until the time limit.

## Info

``q``, ``qd``, ``K``, ``B``, ``M`` (the diagonals in force) and ``tau_cmd``
(the last physics step's command), each of shape (1,); ``contact_force`` (N,
end of step), ``contact_force_max`` and ``peak_contact_force`` (the same: N,
the peak over the step's physics steps; ``peak_contact_force`` is the key
every task shares, and the env attribute ``force_limit`` its limit),
``virtual_position`` (m, q* at the last substep), ``surface_position`` (the
true one, m), ``hold_time`` (s continuously in band), ``is_success``,
``sim_unstable``, and every ``reward/<name>`` (not at reset). The arm
environments' ``ee_pos``, ``ee_quat``, ``ee_wrench`` and ``contact_wrench``
have no meaning for a 1-D body and are absent; ``contact_force`` plays the
part of the contact wrench.

## Arguments

``gym.make("impedance_gym/UnitMass-v0", **kwargs)``:

| Parameter                | Default                                   | Meaning                               |
|--------------------------|-------------------------------------------|---------------------------------------|
| gains                    | "variable_kd"                             | gains mode                            |
| fixed_gains              | K=300, damping_ratio=1, M=0.1             | held gains; missing keys keep these   |
| gain_bounds              | K=(10, 3000), damping_ratio=(0.3, 2),     | decoding bounds; missing keys keep    |
|                          | M=(0.1, 10)                               | these                                 |
| gain_rate_limit          | None (no limit)                           | largest gain change per step, e.g.    |
|                          |                                           | ``{"K": ln 2}``: K* at most doubles   |
|                          |                                           | or halves (``GainRateLimit``)         |
| control_freq             | 20.0                                      | policy rate, Hz                       |
| physics_freq             | 500.0                                     | law rate, Hz; a multiple of the above |
| horizon                  | None: the time limit (3 s as registered)  | time-observation scale, s             |
| episode_steps            | None: the registration's 60               | T, policy steps (pass with max_episode_steps) |
| max_increment            | 0.02                                      | goal increment at action 1, m/step    |
| surface_range            | (0.08, 0.12)                              | surface position, m                   |
| surface_noise            | 0.01                                      | std of the estimate's error, m        |
| wall_stiffness           | 1e4                                       | N/m                                   |
| wall_damping             | 10.0                                      | N·s/m                                 |
| force_band               | (8.0, 12.0)                               | target force band, N                  |
| force_limit              | 25.0                                      | N                                     |
| hold_time                | 0.5                                       | s in band for success                 |
| force_noise              | 0.0                                       | std of the force reading, N           |
| reset_noise_scale        | 0.005                                     | m                                     |
| terminate_on_force_limit | True                                      |                                       |
| force_reward_weight      | 1.0                                       |                                       |
| progress_reward_weight   | 0.5                                       |                                       |
| over_limit_penalty       | 10.0                                      |                                       |
| action_rate_cost_weight  | 0.05                                      |                                       |
| render_mode              | None                                      | None or "ansi" (one text line)        |

``robot``, ``space``, ``model`` and ``ext_force_source`` are not accepted
(TypeError, like any unknown keyword): the body is one abstract joint whose
model and force feedback are exact by construction (the seed's assumptions),
so none of them would change anything.

``env.unwrapped.set_external_wrench(w)`` applies a persistent world-frame
wrench (6,) to the body; only its x force acts (the body moves along x), so
the other entries must be zero. ``None`` clears it, and so does reset.
``env.unwrapped.record_substeps = True`` keeps every physics step of the last
env step in ``env.unwrapped.substeps`` (:class:`PhysicsSample`).

## Oracle: a control task, fixed gains suffice (issue 12)

Levers it has (VICES, Buchli et al.): uncertain contact (the surface
estimate's error, σ = ``surface_noise``), a hard force limit
(``force_limit`` ends the episode) and a narrow force band. They do not make
a fixed gain lose. The scripted press
(:class:`~impedance_gym.policies.scripted.UnitMassApproachPress`) puts its goal
``10 N / K*`` past the estimate, K* the stiffness in force. At a fixed K* the
steady force is then ``10 N + K* e`` (e the estimate's error), inside the 8–12 N
band while ``|e| < 2 N / K*``: a soft spring makes the press robust to the
surface's uncertainty, and nothing in this task punishes softness (free
motion is exact whatever the gains; a soft spring even keeps the impact low).

Measured by (44-point grid, K* 10–3000 N/m × ζ 0.5–2; CMA-ES 107 trials,
60 188 env steps; n = 50 evaluation episodes, seed 0; 236 s on 2 shared cores)::

    impedance-gym oracle --env impedance_gym/UnitMass-v0 --episodes 50 --select-episodes 30 \
        --search-episodes 10 --budget 60000 --top-k 5 --out runs/oracle/unitmass

| configuration | success | time to success (s) | peak force (N) |
|---|---|---|---|
| best fixed (K* 66.9 N/m, ζ 2) | **1.00** [1, 1] | 1.394 [1.351, 1.439] | 11.69 [11.49, 11.89] |
| hand schedule (K* ← K* · 10 N / F) | 0.54 [0.40, 0.66] | 1.27 [1.16, 1.38] (n=27) | 17.4 [15.5, 19.2] |
| optimised schedule (best schedule) | **1.00** [1, 1] | 1.276 [1.236, 1.329] | 10.06 [9.79, 10.37] |
| optimised − best fixed (paired) | 0 [0, 0]: no gap | −0.118 [−0.186, −0.050]: no gap | −1.63 [−1.82, −1.42]: no gap |

Until issue 12's review the press planned its goal for 300 N/m whatever K*
it held; the oracle then found a gap on success (best fixed 0.46 against 1.00)
that was the trajectory's handicap, not a limit of fixed gains (the eval
baseline, planned for its own K*, had 0.91 at 100 N/m). UnitMass-v0 stays the
learning-sanity task and a control: fixed gains suffice.

With the oracle's force-aware lines (issue 27; the card's
:class:`~impedance_gym.policies.force_aware.UnitMassGuardedAdmittance`; the same command with
``--out runs/oracle/unitmass_traj``; CMA-ES 102 and 105 trials of about 60 000 env steps each; 289 s) it stays a
control, **no gap** on every metric:

| configuration | success | time to success (s) | peak force (N) |
|---|---|---|---|
| best fixed (K* 66.9 N/m, ζ 2), scripted | 1.00 [1, 1] | 1.39 [1.35, 1.44] | 11.7 [11.5, 11.9] |
| optimised schedule (trial 72; best scripted), scripted | 1.00 [1, 1] | 1.28 [1.24, 1.33] | 10.1 [9.78, 10.4] |
| best fixed (K* 855 N/m, ζ 0.44), force-aware (trial 69) | 1.00 [1, 1] | 0.97 [0.94, 1.00] | 14.6 [13.9, 15.3] |
| optimised schedule, force-aware (trial 104; best schedule) | 1.00 [1, 1] | 0.90 [0.89, 0.91] | 11.6 [11.4, 11.7] |
| best schedule − fixed, scripted | 0 [0, 0] | −0.49 [−0.54, −0.45], 35 %: gap | −0.12 [−0.35, 0.13]: no gap |
| best schedule − fixed, force-aware | 0 [0, 0] | −0.067 [−0.094, −0.039]: no gap | −3.05 [−3.8, −2.3], 21 %: gap |
| verdict | no gap | no gap | no gap |

Each of the schedule's wins over one fixed line is matched by the other fixed line (its time by the force-aware
one, its peak force by the scripted one), so none is the gains'.

## Version History

* v0: initial version. Revised in place (issue 10): ``peak_contact_force``;
  ``horizon`` defaults to the time limit; the ``diverged`` reward term.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar, NamedTuple

import gymnasium as gym
import numpy as np

from ..control import ImpedanceGains, JointTarget, ModelTerms, NonFiniteError, joint_impedance_torque
from ..control.exceptions import InvalidTaskArgumentError
from ..control.trajectory import hermite_weights
from ..control.validation import as_array
from . import registered_episode_steps
from .action_space import (
    GAIN_KEYS,
    ActionLayout,
    FixedGains,
    GainBounds,
    GainRateLimit,
    check_gains_mode,
)
from .observation_layout import ObservationLayout
from .task_terms import band_distance, interval, non_negative, positive, reward_weights

VIRTUAL_RANGE = (-0.2, 0.8)
"""Limits of the virtual-trajectory goal q*, m."""

DIVERGED_POSITION = 100.0
"""|q| beyond this (m) means the simulation diverged (the virtual range is 1 m wide)."""
DIVERGED_VELOCITY = 1e4
"""|qd| beyond this (m/s) means the simulation diverged."""

DEFAULT_FIXED_GAINS = FixedGains(dim=1, K=300.0, damping_ratio=1.0, M=0.1)
DEFAULT_GAIN_BOUNDS = GainBounds(dim=1, K=(10.0, 3000.0), damping_ratio=(0.3, 2.0), M=(0.1, 10.0))

OBSERVATION_LAYOUT = ObservationLayout(
    (("position", 1), ("velocity", 1), ("force", 1), ("peak_force", 1), ("goal", 1), ("goal_velocity", 1),
     ("gains", 3), ("time", 1), ("surface_estimate", 1))
)  # fmt: skip
"""The observation's named entries (the table in the module docstring); ``env.observation_layout``."""


class PhysicsSample(NamedTuple):
    """One physics step, all at the state the law saw (``qdd`` is the acceleration that step applied).

    Scalars except ``tau_cmd`` and ``tau_ext`` (1,). Units m, m/s, m/s², N.
    """

    time: float
    q: float
    qd: float
    qdd: float
    target: JointTarget
    tau_cmd: np.ndarray
    tau_ext: np.ndarray
    K: float
    B: float
    M: float


def segment_samples(
    weights: np.ndarray,
    start: float | np.ndarray,
    start_velocity: float | np.ndarray,
    goal: float | np.ndarray,
    goal_velocity: float | np.ndarray,
) -> np.ndarray:
    """``[q*, qd*, qdd*]`` at each substep of one virtual-trajectory segment, from its knots.

    Args:
        weights: the Hermite basis at the substep times, shape (n, 3, 4) (``hermite_weights`` stacked).
        start, start_velocity, goal, goal_velocity: the knots, m and m/s: floats, or (N,) arrays for N bodies.

    Returns:
        shape (n, 3) for float knots, (n, 3, N) for (N,) knots. Written out elementwise, left to right
        (not a matmul, whose summation order depends on the BLAS kernel), so one body and a batch of them
        get bit-identical samples (:mod:`impedance_gym.envs.unit_mass_v0_vector`).
    """
    w = weights.reshape(weights.shape + (1,) * np.ndim(start))
    return w[:, :, 0] * start + w[:, :, 1] * start_velocity + w[:, :, 2] * goal + w[:, :, 3] * goal_velocity


def force_kernel(distance: float | np.ndarray) -> float | np.ndarray:
    """``exp(-0.5 d^2)`` of the distance to the force band in half widths (the ``force`` reward outside the band).

    ``np.exp`` for a float as for an array: math.exp and numpy's vectorised exp may differ in the last bit,
    and the batched env must match this one bit for bit. No ``**``: it raises on overflow.
    """
    return np.exp(-0.5 * distance * distance)


class UnitMassEnv(gym.Env):
    """The seed's dynamics-free body pressing on an uncertain stiff surface (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["ansi"], "render_fps": 20}
    reset_options: ClassVar[frozenset[str]] = frozenset({"surface_position", "surface_estimate"})
    """The keys ``reset(options=...)`` accepts."""

    def __init__(
        self,
        gains: str = "variable_kd",
        fixed_gains: Mapping[str, Any] | None = None,
        gain_bounds: Mapping[str, Any] | None = None,
        gain_rate_limit: Mapping[str, Any] | None = None,
        control_freq: float = 20.0,
        physics_freq: float = 500.0,
        horizon: float | None = None,
        episode_steps: int | None = None,
        max_increment: float = 0.02,
        surface_range: tuple[float, float] = (0.08, 0.12),
        surface_noise: float = 0.01,
        wall_stiffness: float = 1e4,
        wall_damping: float = 10.0,
        force_band: tuple[float, float] = (8.0, 12.0),
        force_limit: float = 25.0,
        hold_time: float = 0.5,
        force_noise: float = 0.0,
        reset_noise_scale: float = 0.005,
        terminate_on_force_limit: bool = True,
        force_reward_weight: float = 1.0,
        progress_reward_weight: float = 0.5,
        over_limit_penalty: float = 10.0,
        action_rate_cost_weight: float = 0.05,
        render_mode: str | None = None,
    ) -> None:
        self.layout = ActionLayout(
            trajectory_dim=1,
            bounds=GainBounds.from_mapping(gain_bounds, DEFAULT_GAIN_BOUNDS),
            fixed=FixedGains.from_mapping(fixed_gains, DEFAULT_FIXED_GAINS),
            mode=check_gains_mode(gains),
            rate_limit=GainRateLimit.from_mapping(gain_rate_limit, 1),
        )
        self.control_freq = positive("control_freq", control_freq)
        self.physics_freq = positive("physics_freq", physics_freq)
        ratio = self.physics_freq / self.control_freq
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise InvalidTaskArgumentError(
                f"physics_freq must be a multiple of control_freq, got {physics_freq} and {control_freq}"
            )
        self.n_substeps = round(ratio)
        self.dt = 1.0 / self.physics_freq
        self.control_period = self.n_substeps * self.dt
        self.horizon = None if horizon is None else positive("horizon", horizon)
        self._episode_steps: int | None = None
        self.set_episode_steps(episode_steps)
        self.max_increment = positive("max_increment", max_increment)
        self.surface_range = interval("surface_range", surface_range, positive=True)
        self.surface_noise = non_negative("surface_noise", surface_noise)
        self.wall_stiffness = positive("wall_stiffness", wall_stiffness)
        self.wall_damping = non_negative("wall_damping", wall_damping)
        self.force_band = interval("force_band", force_band)
        self.force_limit = positive("force_limit", force_limit)
        if self.force_band[1] > self.force_limit:
            raise InvalidTaskArgumentError(f"force_band must lie below force_limit, got {force_band} and {force_limit}")
        self.hold_time = positive("hold_time", hold_time)
        self.force_noise = non_negative("force_noise", force_noise)
        self.reset_noise_scale = non_negative("reset_noise_scale", reset_noise_scale)
        self.terminate_on_force_limit = bool(terminate_on_force_limit)
        self.reward_weights = reward_weights(
            force=("force_reward_weight", force_reward_weight),
            progress=("progress_reward_weight", progress_reward_weight),
            over_limit=("over_limit_penalty", over_limit_penalty),
            action_rate=("action_rate_cost_weight", action_rate_cost_weight),
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self.control_freq}

        self.action_space = self.layout.space(np.float32)
        self.observation_layout = OBSERVATION_LAYOUT
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(OBSERVATION_LAYOUT.size,), dtype=np.float32)

        # The unit-mass model portion: alpha = M^ = 1, no bias, no friction (beta = tau_ext^ is added by the law).
        self.model_terms = ModelTerms(np.eye(1), np.zeros(1), np.zeros(1))
        # JointSegment's cubic Hermite basis at the substep times i dt, i = 0..n-1, evaluated once:
        # [q*, qd*, qdd*] at substep i = weights[i] @ (start, start velocity, goal, goal velocity).
        self._weights = np.stack([hermite_weights(i * self.dt, self.control_period) for i in range(self.n_substeps)])

        self.record_substeps = False
        self.substeps: list[PhysicsSample] = []
        self._set_initial_state(0.0, float(np.mean(self.surface_range)), float(np.mean(self.surface_range)))

    # -- state ----------------------------------------------------------------------------------
    def _set_initial_state(self, q0: float, surface: float, estimate: float) -> None:
        fixed = self.layout.fixed
        self._q = np.array([q0])
        self._qd = np.zeros(1)
        self._goal = q0  # the virtual trajectory rests at the body
        self._goal_velocity = 0.0
        self._target = JointTarget(np.array([q0]), np.zeros(1), np.zeros(1))
        self._gains = fixed.gains
        self._gain_values = {"K": fixed.K, "damping_ratio": fixed.damping_ratio, "M": fixed.M}
        self._gain_obs = self.layout.normalised_gains(self._gain_values)
        self._prev_action = self.layout.encode()
        self._surface = surface
        self._surface_estimate = estimate
        self._push = 0.0
        self._time = 0.0
        self._hold = 0.0
        self._held = False
        self._failed = False
        self._unstable = False
        self._tau_cmd = np.zeros(1)
        self._steps = 0
        self._force = self._wall_force(q0, 0.0)
        self._force_reading = self._force
        self._force_max = self._force
        self.substeps = []

    def _wall_force(self, q: float, qd: float, time: float = 0.0) -> float:
        """The wall's unilateral spring-damper force on contact (>= 0), N, at ``time`` (s; v0's wall stands still)."""
        penetration = q - self._surface
        if penetration <= 0.0:
            return 0.0
        return max(0.0, self.wall_stiffness * penetration + self.wall_damping * qd)

    def _read_force(self) -> float:
        if self.force_noise == 0.0:
            return self._force
        return self._force + self.force_noise * float(self.np_random.normal())

    def _observation(self) -> np.ndarray:
        gains = self._gain_obs
        return np.array(
            [
                self._q[0],
                self._qd[0],
                self._force_reading,
                self._force_max,
                self._goal,
                self._goal_velocity,
                *gains,
                self._time / self.time_horizon,
                self._surface_estimate,
            ],
            dtype=np.float32,
        )

    def gains_in_force(self) -> dict[str, np.ndarray]:
        """K* (N/m), zeta and M* (kg) the law uses now, each (1,): the last step's decoded gains (the fixed
        gains after a reset), as the robosuite envs' method of the same name."""
        return {key: np.array(value, dtype=np.float64) for key, value in self._gain_values.items()}

    @property
    def inertia_scale(self) -> None:
        """None: UnitMass's ``M`` bounds are absolute, kg (:class:`~impedance_gym.envs.protocol.ImpedanceTaskEnv`)."""
        return None

    def fixed_gains_in_force(self) -> dict[str, np.ndarray]:
        """``fixed_gains`` as K* (N/m), zeta and M* (kg), each (1,): what ``gains="fixed"`` applies (no floor here)."""
        fixed = self.layout.fixed
        return {key: np.array(getattr(fixed, key), dtype=np.float64) for key in ("K", "damping_ratio", "M")}

    def _info(self) -> dict[str, Any]:
        values = self._gain_values
        return {
            "q": self._q.copy(),
            "qd": self._qd.copy(),
            "K": values["K"].copy(),
            "B": np.diag(self._gains.damping).copy(),
            "M": values["M"].copy(),
            "tau_cmd": self._tau_cmd.copy(),
            "contact_force": self._force,
            "contact_force_max": self._force_max,
            "peak_contact_force": self._force_max,
            "virtual_position": float(self._target.position[0]),
            "surface_position": self._surface,
            "hold_time": self._hold,
            "is_success": self._held and not self._failed,
            "sim_unstable": self._unstable,
        }

    # -- episode length -------------------------------------------------------------------------
    @property
    def episode_steps(self) -> int:
        """T, the time limit in policy steps: ``episode_steps`` if given, else the registration's (60 for v0)."""
        return self._episode_steps or registered_episode_steps(type(self))

    def set_episode_steps(self, steps: int | None) -> None:
        """Set :attr:`episode_steps` (None: the registration's)."""
        if steps is not None and (isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1):
            raise ValueError(f"episode steps must be a positive integer or None, got {steps!r}")
        self._episode_steps = None if steps is None else int(steps)

    @property
    def time_horizon(self) -> float:
        """The time observation's scale, s: ``horizon`` if given, else the time limit ``T / control_freq``."""
        return self.horizon if self.horizon is not None else self.episode_steps / self.control_freq

    def worst_step_reward(self) -> float:
        """A lower bound on a stable step's reward: ``-(progress + over_limit + 4 action_rate)`` weights."""
        w = self.reward_weights
        return -(w["progress"] + w["over_limit"] + 4.0 * w["action_rate"])

    # -- Gymnasium API --------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = {} if options is None else dict(options)
        unknown = sorted(set(options) - self.reset_options)
        if unknown:
            raise ValueError(f"reset options has unknown keys {unknown}; valid keys are {sorted(self.reset_options)}")
        rng = self.np_random
        q0 = float(rng.uniform(-self.reset_noise_scale, self.reset_noise_scale))
        surface = float(rng.uniform(*self.surface_range))
        error = self.surface_noise * float(rng.normal())
        if "surface_position" in options:
            surface = positive("surface_position", options["surface_position"])
        estimate = surface + error
        if "surface_estimate" in options:
            estimate = float(as_array("surface_estimate", options["surface_estimate"], ()))
        self._reset_variant(rng, options)
        self._set_initial_state(q0, surface, estimate)
        self._force_reading = self._read_force()
        return self._observation(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        # Everything that can raise happens before any state changes.
        unit = self.layout.check(action)
        values = self.layout.gain_values(unit, self._gain_values)  # rate-limited from the gains in force
        if all(np.array_equal(values[key], self._gain_values[key]) for key in GAIN_KEYS):
            gains, gain_obs = self._gains, self._gain_obs  # unchanged: skip rebuilding and re-validating
        else:
            gains = ImpedanceGains.from_diagonal(values["K"], values["damping_ratio"], values["M"], 1)
            gain_obs = self.layout.normalised_gains(values)

        # The new segment continues from the end of the last one, with its velocity (C¹, as JointSegment).
        start, start_velocity = self._goal, self._goal_velocity
        goal = float(np.clip(start + unit[0] * self.max_increment, *VIRTUAL_RANGE))
        goal_velocity = (goal - start) / self.control_period
        samples = segment_samples(self._weights, start, start_velocity, goal, goal_velocity)  # (n, 3)
        positions, velocities, accelerations = (samples[:, j : j + 1] for j in range(3))

        k, b, m = float(gains.stiffness[0, 0]), float(gains.damping[0, 0]), float(gains.inertia[0, 0])
        model, dt, record, wall = self.model_terms, self.dt, self.record_substeps, self._wall_force
        push, disturbance = self._push, self._disturbance
        low, high = self.force_band
        half_width = 0.5 * (high - low) if high > low else 1.0
        hold_needed = self.hold_time - 1e-12
        # The state is kept in floats; the law reads it through one-element arrays refreshed in place.
        q, qd = float(self._q[0]), float(self._qd[0])
        q_in, qd_in, tau_ext = np.empty(1), np.empty(1), np.empty(1)
        tau = self._tau_cmd
        force = self._force
        kernel_sum, force_max, hold, held, unstable = 0.0, 0.0, self._hold, self._held, False
        substeps: list[PhysicsSample] = []
        target = self._target
        time = self._time
        for i in range(self.n_substeps):
            target = JointTarget(positions[i], velocities[i], accelerations[i])
            force = wall(q, qd, time)
            # tau_ext: what the body exerts on the wall and the pushers, along +q
            exerted = force - push - disturbance(time, force, float(positions[i, 0]) - q)
            q_in[0], qd_in[0], tau_ext[0] = q, qd, exerted
            try:
                tau = joint_impedance_torque(q_in, qd_in, target, gains, model, tau_ext)
            except NonFiniteError:
                unstable = True
                break
            qdd = float(tau[0]) - exerted  # the plant: qdd + tau_ext = tau_cmd
            if record:
                substeps.append(PhysicsSample(time, q, qd, qdd, target, tau.copy(), tau_ext.copy(), k, b, m))
            # Force bookkeeping at the state the law saw.
            force_max = max(force_max, force)
            if force < low or force > high:
                distance = band_distance(force, low, high) / half_width
                kernel_sum += force_kernel(distance)
                hold = 0.0
            else:
                kernel_sum += 1.0
                hold += dt
                held = held or hold >= hold_needed
            # Semi-implicit Euler (float arithmetic overflows to inf without raising).
            qd_next = qd + qdd * dt
            q_next = q + qd_next * dt
            time += dt
            if not (abs(q_next) <= DIVERGED_POSITION and abs(qd_next) <= DIVERGED_VELOCITY):  # also catches NaN
                unstable = True
                break
            q, qd = q_next, qd_next
        q, qd = np.array([q]), np.array([qd])

        # Commit the step.
        self._q, self._qd = q, qd
        self._goal = goal
        self._goal_velocity = goal_velocity
        self._target = target
        self._gains = gains
        self._gain_values = values
        self._gain_obs = gain_obs
        self._tau_cmd = np.array(tau, dtype=np.float64) if np.isfinite(tau).all() else np.zeros(1)
        self._time = time
        self._hold = hold
        self._unstable = unstable
        if not unstable:
            force = self._wall_force(q[0], qd[0], time)
            force_max = max(force_max, force)
        self._force = force
        self._force_max = force_max
        over_limit = unstable or force_max > self.force_limit
        self._failed = self._failed or over_limit
        self._held = held
        self._force_reading = self._read_force()
        if record:
            self.substeps = substeps

        gap = max(0.0, self._surface - float(q[0]))
        raw_terms = {
            "force": kernel_sum / self.n_substeps,
            "progress": -min(1.0, gap / self._surface),
            "over_limit": -1.0 if over_limit else 0.0,
            "action_rate": -float(np.mean((unit - self._prev_action) ** 2)),
        }
        self._prev_action = unit
        self._steps += 1
        terms = {name: self.reward_weights[name] * float(value) for name, value in raw_terms.items()}
        terms["diverged"] = 0.0
        if unstable:  # the step pays the worst stable rate for itself and each step it cuts off
            remaining = max(1, self.episode_steps - self._steps + 1)
            terms["diverged"] = self.worst_step_reward() * remaining - sum(terms.values())
        failed = self._failure_terms(terms, over_limit, unstable)
        reward = sum(terms.values())  # in the order of info's reward/<name> keys
        info = self._info()
        info.update({f"reward/{name}": value for name, value in terms.items()})
        terminated = unstable or (over_limit and self.terminate_on_force_limit) or failed
        obs = self._observation()
        if not np.isfinite(obs).all():  # a corrupted state: a replay buffer must not get NaN
            obs = np.zeros_like(obs)
        return obs, float(reward), bool(terminated), False, info

    # -- hooks of task variants (UnitMass-v1); v0's add nothing ---------------------------------------
    def _disturbance(self, time: float, force: float, tracking_error: float) -> float:
        """A force (N, along +q) pushing the body at one physics step, measured like any external force.

        Args:
            time: the physics step's time, s.
            force: the wall's force at that step, N.
            tracking_error: ``q* - q`` at that step, m.
        """
        return 0.0

    def _reset_variant(self, rng: np.random.Generator, options: Mapping[str, Any]) -> None:
        """Draw a variant's episode values at reset, after v0's and before the initial state is set."""

    def _failure_terms(self, terms: dict[str, float], over_limit: bool, unstable: bool) -> bool:
        """Add a variant's reward terms for a task failure to ``terms`` (in place); True ends the episode."""
        return False

    def render(self) -> str | None:
        """``"ansi"``: one text line with time, position, goal, surface, force and gains."""
        if self.render_mode != "ansi":
            return None
        values = self._gain_values
        return (
            f"t={self._time:5.2f}s q={self._q[0]:+.4f} q*={self._goal:+.4f} surface={self._surface:.4f} "
            f"F={self._force:6.2f}N K={values['K'][0]:.1f} zeta={values['damping_ratio'][0]:.2f} "
            f"M={values['M'][0]:.2f}"
        )

    # -- perturbation ---------------------------------------------------------------------------
    def set_external_wrench(self, wrench: np.ndarray | None) -> None:
        """Apply a persistent world-frame wrench [force (N); torque (N·m)], shape (6,), to the body; None clears it.

        The body moves along x, so only ``wrench[0]`` acts; the other entries must be zero.
        A force F pushing the body moves it by F / K* in the direction of F.
        """
        if wrench is None:
            self._push = 0.0
            return
        wrench = as_array("wrench", wrench, (6,))
        if np.any(wrench[1:] != 0.0):
            raise ValueError("wrench must act along x only (the body moves along x), got non-zero entries 1..5")
        self._push = float(wrench[0])

    @property
    def state(self) -> dict[str, Any]:
        """A copy of the physical state: q, qd (m, m/s), the virtual goal, the surface and the time."""
        return {
            "q": float(self._q[0]),
            "qd": float(self._qd[0]),
            "goal": self._goal,
            "goal_velocity": self._goal_velocity,
            "surface_position": self._surface,
            "surface_estimate": self._surface_estimate,
            "time": self._time,
        }
