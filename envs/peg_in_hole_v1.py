"""PegInHole-v1: PegInHole-v0 with a hidden hole height and a fragile snap-fit part (issue 12).

## Description
The scene, the peg, the action and the reward terms are PegInHole-v0's
(:mod:`impedance_gym.envs.peg_in_hole_v0`); v1 changes what the policy knows,
what success and failure are, and some defaults. It is built so that, with the
task's scripted trajectory held fixed, a gain *schedule* can beat the best
*fixed* gains (issue 12's oracle). The part in the hole is a snap-fit: it
clicks home only when pressed onto the hole's floor with at least
``seat_force`` (30 N), and it breaks above ``force_limit`` (60 N). Levers used,
and why:

* **uncertain contact**: at every reset the fixture is raised or lowered by a
  uniform draw within ``± hole_height_randomisation`` (1 cm), after v0's
  lateral draws (so a seed gives v0's lateral pose). The observation does not
  show it: the hole-offset entry's z and the depth entry are measured from the
  *nominal* top (v0's are exact). Until the peg touches something, two heights
  give the same observations (tested).
* **a hard force limit**: a step whose per-physics-step peak of the true contact
  force on the tool (``info["peak_contact_force"]``) exceeds ``force_limit``
  breaks the part: the episode is terminated, it is not a success,
  ``info["broken"]`` is True, and the step is paid as a divergence
  (``info["reward/broken"] = worst_step_reward() * (T - t + 1)``, the worst a
  stable step can earn, for it and every step it cuts off), so breaking never
  pays better than going on.
* **a reason for stiffness, and one for compliance, on the same (vertical) axis**:
  the v1 baseline (:class:`~impedance_gym.policies.scripted.PegAlignAndDescendV1`)
  plans from the nominal height it observes. It approaches at 7.5 mm per step to
  3 mm above the highest possible top, then descends at a fixed 0.5 mm per step
  through the uncertain zone to a goal 5.67 cm below the nominal top, 0.67 cm below
  the lowest possible floor, where it stays. The spring then ends ``o = 1.67 cm +
  height offset`` past the floor, 0.67 to 2.67 cm (uniform): a fixed K*z presses
  ``K*z o``, seats the part only if ``K*z o >= 30 N`` (stiff enough for the low
  holes) and breaks it if ``K*z o`` (plus ripple) ``> 60 N`` (soft enough for the
  high ones). One K*z covers a window of ``o`` at most a factor 2 wide, i.e. at most
  2/3 of the heights (1.33 of the 2 cm, at K*z = 2250 N/m); a schedule that sets
  K*z from the measured force at contact covers them all. Laterally, v0's reason
  holds (the chamfer aligns a compliant peg).

Not used: a deadline (the baseline's target reaches its goal at about step 146
of 170).

**The gap is one of the scripted trajectory** (as on UnitMass-v0, whose mechanism
this is, in a 3-D contact task): the baseline's goal is planned from the nominal
height, so the final force is ``K*z (goal - floor)``. A trajectory that moved the
goal on the measured force (a force-feedback trajectory at fixed gains) could seat
every part too; the oracle holds the trajectory fixed, and so measures what gains
alone can do on it.

**Reflected inertia.** robosuite gives every robot joint a rotor inertia
(``dof_armature``) of ``5 / (i + 1)`` kg·m² on joint i (``RobotModel``'s generic
default, set for every robot, not an identified value; MuJoCo Menagerie's Panda
uses 0.1 kg·m² on every joint). At this task's start pose it makes the tip's
reflected inertia diag Lambda = 30.8 / 21.4 / 43.3 kg (x / y / z), against
8.3 / 8.5 / 15.8 kg at v1's ``armature_scale`` 0.02 (0.1 kg·m² on joint 1,
Menagerie's value, 0.014 on joint 7) and 7.8 / 8.2 / 15.2 kg with none: the
armature multiplies the translational Lambda by 2.5 to 4; the rest is the links
(15 kg vertically at this pose, still above the 2-5 kg often quoted for the real
arm). Impacts scale with it, not with K*: on v0's script (2 mm per step at the
hole's top; seeds 7000-7005) the median per-episode peak force is 170-340 N with
robosuite's armature (rising with lateral K*) and 113-121 N without, for any
K* of 150-1500 N/m. Any fragile limit below about 200 N then breaks at the first
touch, whatever the gains, so v1 defaults to ``armature_scale=0.02`` (the base
env's option; every other task keeps 1) and the baseline touches at 0.5 mm per
step (first impacts 20-33 N, measured without armature on seeds 7000-7004).

## Action space, observation space, rewards
As PegInHole-v0, except: the observation's hole-offset z and depth entries use
the nominal hole top (above); the ``success`` term pays only once the part is
seated; the ``excess_force`` term starts at ``force_limit`` (of step-mean force:
the peak breaks the part first); a breaking step's reward is ``reward/broken``
alone. Defaults that differ from v0: ``max_spring_wrench`` (100 N, 4 N·m) per
axis (v0: 40 N, which would cap the press below the limit), ``gain_bounds["K"]``
50-5000 N/m translational (v0: to 2000; seating the highest floor's 0.67 cm
deflection takes 4500 N/m), ``armature_scale`` 0.02.

## Episode end
Truncated after 170 steps (8.5 s); terminated when the part breaks
(``info["broken"]``) or the simulation diverges. ``info["seated"]`` latches once the
tip is inside the opening, within 2 mm of the floor, with a step-mean contact force
on the peg of at least ``seat_force``. Success (``info["is_success"]`` at the last
step) is v0's (the tip inside the opening and at least 3 cm below the *true* top)
and seated and not broken.

## Arguments
PegInHole-v0's (all of them, same defaults), the base env's (defaults above), plus:

* ``hole_height_randomisation`` (m, default 0.01): the hole's top is uniform within
  ``±`` this of the nominal height, in [0, 0.02].
* ``force_limit`` (N, default 60): the part's limit on ``peak_contact_force``, in (0, 1000].
* ``seat_force`` (N, default 30): the step-mean force on the floor that seats the part,
  in (0, force_limit].

## Oracle (issue 12)
Measured on this file's defaults (``docs/results.md``, "PegInHole-v1"):
``impedance-gym oracle --env impedance_gym/PegInHole-v1 --episodes 50 --select-episodes 10 --search-episodes 4
--budget 12000 --top-k 3 --grid-K lateral=150,500,1500 vertical=500,1000,1500,2000,2500,3500,5000 rotation=50
--grid-zeta 0.7 1 1.5 --out runs/oracle/peg_v1``
(63-point grid, 97 999 env steps; CMA-ES 20 trials, 12 439 env steps of a 12 000 budget; selection 6 679,
evaluation 24 561 env steps; 856 s on a CPU shared with other jobs). Gains mode ``variable_kd``;
selection on seed 1, search on seed 2, the n = 50 evaluation episodes on seed 0.

===============================  ====================  ====================  ====================
configuration                    success               peak force (N)        time to success (s)
===============================  ====================  ====================  ====================
best fixed (below)               0.42 [0.28, 0.56]     49.1 [45.7, 52.4]     6.39 (n=35)
hand schedule                    0.76 [0.64, 0.88]     44.8 [44.5, 45.0]     6.09 (n=38)
optimised (trial 13; best)       **0.88** [0.78, 0.96] **35.5** [34.4, 36.8] 6.09 (n=44)
optimised - best fixed (paired)  +0.46 [0.32, 0.60]    -13.6 [-16.9, -10.3]  -0.52 [-0.53, -0.51]
  relative, verdict              +110 %: **gap**       28 %: gap             8 %: no gap
hand - best fixed (paired)       +0.34 [0.14, 0.54]    -4.3 [-7.5, -1.0]     -0.48 [-0.49, -0.47]
  relative, verdict              +81 %: **gap**        9 %: no gap           8 %: no gap
===============================  ====================  ====================  ====================

Best fixed: K* 500 / 500 / 2500 N/m (x / y / z), 50 N·m/rad, zeta 1.5 (chosen on 10 selection episodes,
0.7 success there). Hand schedule: K* 150 / 2000 N/m (lateral / vertical) in free motion, from 1000 N/m
vertically at contact with a one-step force loop toward 42.4 N (sqrt(30 x 60)). In hindsight, on the
evaluation episodes themselves (a check that favours the fixed gains), the best fixed gains tried were K* 500 /
2000 N/m, zeta 1.5, with 0.62 success (K*z 1500 / 1750 / 2250 / 2500 / 3500: 0.44 / 0.50 / 0.50 / 0.42 / 0.36):
the optimised schedule still beats them by +0.26 [0.14, 0.38] (+42 %); the hand schedule's +0.14 [-0.02, 0.28]
is not significant. The ideal window (2/3 of the heights) shrinks by the press's ripple over the seat force.
The optimised schedule: free K* 254 / 2687 N/m (lateral / vertical), 22.9 N·m/rad, zeta 1.84; at contact
(observed force > 3 N) K* 162 / 843 N/m, 86.7 N·m/rad, zeta 1.33, and the force loop (gain 0.96) scaling the
translational K* toward 30.3 N of observed force. Without the seating requirement (the same hidden height and
a 60 N fragile limit, the baseline descending to 8 cm below the nominal top at 0.75 mm per step, 100 steps), the
oracle found no gap: best fixed (K* 150 / 1000 N/m, zeta 1.5) 0.92 [0.84, 0.98] success, hand schedule
0.90 [0.82, 0.98], optimised 0.90 (45-point grid, n = 50, 802 s): both of a fixed K*'s failure modes there,
coasting into a high hole and crushing a high hole's part, hit the same (high) holes, and a middle K*z avoids both.

### With the force-aware trajectory (issue 27): a trajectory gap
The same command with the oracle's force-aware lines (the card's
:class:`~impedance_gym.policies.force_aware.PegGuardedInsert`: align over the observed hole and keep aligning on
the way down, descend fast to 1.3 cm above the nominal top, then a guarded descent at ``approach_speed`` until the
F/T force along -z exceeds ``contact_threshold``, then admittance on that force toward ``force_ref``; CMA-ES over
the fixed K* (3 groups), zeta and its 6 params jointly from the best grid point and the family's defaults, 22
trials, 12 515 env steps; the schedule family and the same params from the best scripted schedule, 25 trials,
12 077 env steps; 1469 s on a CPU shared with other jobs; the three scripted lines are the table's above, re-run):
``impedance-gym oracle --env impedance_gym/PegInHole-v1 --episodes 50 --select-episodes 10 --search-episodes 4
--budget 12000 --top-k 3 --grid-K lateral=150,500,1500 vertical=500,1000,1500,2000,2500,3500,5000 rotation=50
--grid-zeta 0.7 1 1.5 --out runs/oracle/peg_v1_traj``

=================================================  ====================  ====================  ===================
configuration                                      success               peak force (N)        time to success (s)
=================================================  ====================  ====================  ===================
best fixed, scripted (as above)                    0.42 [0.28, 0.56]     49.1 [45.7, 52.4]     6.39 (n=35)
optimised schedule, scripted (trial 13; best)      0.88 [0.78, 0.96]     35.5 [34.4, 36.8]     6.09 (n=44)
best fixed, force-aware trajectory (trial 0)       **0.96** [0.90, 1.00] 43.4 [42.7, 44.2]     5.83 (n=48)
optimised schedule, force-aware (trial 10)         0.90 [0.80, 0.98]     46.9 [45.5, 48.8]     4.65 (n=45)
best schedule - best fixed, scripted (paired)      +0.46 [0.32, 0.60]    -13.6 [-16.9, -10.3]  -0.52: no gap
best schedule - best fixed, force-aware (paired)   -0.08 [-0.16, -0.02]  -7.9 [-9.0, -6.7]     +0.24: no gap
  relative, verdict                                -8 %: **trajectory    18 %: **trajectory    no gap
                                                   gap**                 gap**
=================================================  ====================  ====================  ===================

The best fixed gains on the force-aware trajectory are the grid's (K* 500 / 500 / 2500 N/m, 50 N·m/rad, zeta 1.5)
with the family's defaults (CMA-ES's trial 0 won the selection: approach 1 cm/s, threshold 3 N, admittance
1e-4 m/N per step toward 42 N, at most 2 cm/s, no force filter). Those defaults were set by hand on 8-12
episodes of seed 90 at these gains (disjoint from the oracle's seeds), as a hand schedule is. **The whole of this
task's gap is the trajectory's**: a trajectory that moves its target on the measured insertion force seats the
part at a fixed K*z whatever the hidden height, and beats every schedule tried.

## Version history
* v1: initial release (issue 12).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .peg_in_hole_v0 import SUCCESS_DEPTH, PegInHoleEnv
from .scenes.peg_in_hole import FIXTURE_HEIGHT, HOLE_DEPTH, TABLE_TOP
from .task_terms import in_range

ARMATURE_SCALE = 0.02
"""v1's ``armature_scale`` default: robosuite's ``5 / (i + 1)`` kg·m² rotor inertia x 0.02, i.e. 0.1 kg·m² on joint 1
(MuJoCo Menagerie's Panda value) falling to 0.014 on joint 7."""
MAX_SPRING_WRENCH = (100.0, 4.0)
"""v1's ``max_spring_wrench`` default (N, N·m per axis): room for a stiff spring to crush the fragile part."""
K_BOUNDS = ([50.0] * 3 + [5.0] * 3, [5000.0] * 3 + [200.0] * 3)
"""v1's default ``gain_bounds["K"]`` in Cartesian space (N/m, N·m/rad): translational K* up to 5000 N/m (v0: 2000),
so a spring can seat the part from a 0.7 cm deflection. Joint space keeps the base's bounds."""
SEAT_DEPTH = HOLE_DEPTH - 0.002
"""m: the tip is on the hole's floor (within 2 mm) when it is this deep below the true top."""
NOMINAL_TOP = TABLE_TOP + FIXTURE_HEIGHT
"""The hole top's nominal height, world z (m): what the observation reports whatever the true height."""


class PegInHoleV1Env(PegInHoleEnv):
    """PegInHole-v0 with the hole's height hidden and a fragile snap-fit part; see the module docstring."""

    default_armature_scale = ARMATURE_SCALE
    default_max_spring_wrench = MAX_SPRING_WRENCH

    def __init__(self, gain_bounds: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        if kwargs.get("space", "cartesian") == "cartesian":  # joint space keeps the base's per-joint bounds
            gain_bounds = {"K": K_BOUNDS, **dict(gain_bounds or {})}
        super().__init__(gain_bounds=gain_bounds, **kwargs)

    def _configure_task(
        self,
        hole_height_randomisation: float = 0.01,
        force_limit: float = 60.0,
        seat_force: float = 30.0,
        **v0_kwargs: Any,
    ) -> None:
        super()._configure_task(**v0_kwargs)
        self.hole_height_randomisation = in_range("hole_height_randomisation", hole_height_randomisation, 0.0, 0.02)
        self.force_limit = in_range("force_limit", force_limit, 0.0, 1000.0, low_open=True)
        self.seat_force = in_range("seat_force", seat_force, 0.0, self.force_limit, low_open=True)
        self.excess_force_threshold = self.force_limit  # the step mean; the part breaks on the peak first
        self.broken = self.seated = False

    def _reset_task(self) -> None:
        super()._reset_task()  # v0's draws first, in v0's order: the lateral pose and its estimate
        self.hole_height_offset = float(self.np_random.uniform(-1.0, 1.0) * self.hole_height_randomisation)
        top = self.hole_top.copy()
        self.place_hole(top[0], top[1], self.hole_yaw, self.hole_height_offset)
        self.hole_estimate[2] = NOMINAL_TOP  # the height is not observed: the estimate is the nominal top
        self.broken = self.seated = False

    def _task_observation(self) -> np.ndarray:
        obs = super()._task_observation()
        # v0's depth entry reads the true top; here it is measured from the observed (nominal) top.
        obs[self.task_observation_layout["depth"]] = (NOMINAL_TOP - self._ee_pose()[0][2]) / HOLE_DEPTH
        return obs

    def _task_failure(self) -> str | None:
        # Called once after every stable step, before the reward: the part's state changes here.
        if self.arm.peak_contact_force > self.force_limit:
            self.broken = True
            return "broken"
        g = self._geometry()
        if g["inside"] and g["depth"] >= SEAT_DEPTH and self._contact_force() >= self.seat_force:
            self.seated = True  # the snap-fit clicks home (and stays home)
        return None

    def _is_success(self) -> bool:
        return self.seated and not self.broken and super()._is_success()

    def _task_info(self) -> dict[str, Any]:
        info = super()._task_info()
        info.update(broken=self.broken, seated=self.seated, hole_height_offset=self.hole_height_offset)
        return info


__all__ = ["NOMINAL_TOP", "SEAT_DEPTH", "SUCCESS_DEPTH", "PegInHoleV1Env"]
