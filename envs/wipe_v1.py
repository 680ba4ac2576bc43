"""Wipe-v1: wipe a fragile table of unknown height, the force in a band: Wipe-v0 redesigned so that gains matter.

## Description
Wipe-v0's scene, trail, tool, reward terms and action space
(:mod:`impedance_gym.envs.wipe_v0`), with three changes (issue 12). On Wipe-v0
the best gain schedule does not beat the best fixed gains (``docs/results.md``,
oracle section): its scripted wiper reads the true table top and sets its goal
``force / K*z`` below it, and the observation gives the table height, so the
gains only shape transients. Wipe-v1 uses three of the levers the literature on
variable impedance names (VICES, Buchli et al.), for these reasons:

- **Uncertain contact.** The table height is drawn per episode, uniform in
  ``table_height_range`` (±2 cm), and is *not observed*: every table-relative
  entry of the observation is relative to the *nominal* top (``observed_table_top``),
  so the height shows only through contact, in the F/T reading. A policy that plans
  its path, as in Hogan's classic setting, plans it on the nominal top.
- **A hard force limit.** The table is fragile: a physics step whose contact force
  on the tool (``info["peak_contact_force"]``) exceeds ``force_limit`` (70 N) breaks
  it. The episode then ends as a failure (``terminated``, ``info["broken"]``,
  ``is_success`` False), paid like a diverged step (see Rewards), so breaking never
  pays better than continuing.
- **A force-dependent success.** Success needs the wiping (``success_fraction``
  of the trail; wiping takes a real normal force) *and* the normal force in the band
  (5 to 15 N) on at least ``in_band_fraction`` (70 %) of the steps from the first
  contact (``F_n > 1 N``) to the episode's end (steps that lose contact count as out
  of band), and an unbroken table. This is what the task teaches: force regulation
  under uncertain contact, not merely touching the table.

Why a fixed K*z loses (the analytic argument). The scripted baseline
(:class:`~impedance_gym.policies.scripted.WipeNominalSweep`) knows only the nominal
top: it hovers 6 cm above it, descends at 2 mm per step until the F/T sensor reads
the contact, and keeps its goal a fixed ``d = 2.5 cm`` below the *nominal* top,
whatever K*z is. On a table ``e`` above the nominal the spring then rests deflected
by the penetration ``p = d + e``, so the steady normal force is ``F = K*z (d + e)``
(the tool sinks under 1 mm; tested at two K*z in ``tests/test_wipe_v1.py``). With
``e`` in [-2, 2] cm, ``p`` spans [0.5, 4.5] cm, a ratio of 9, while the band's ratio
is 15 / 5 = 3. A fixed K*z keeps ``F`` in the band only for ``p`` in
[5 N / K*z, 15 N / K*z]; the widest such range within [0.5, 4.5] cm is [1.5, 4.5] cm
(K*z = 333 N/m), 3/4 of the heights, and every other K*z covers fewer. A schedule that
corrects K*z from the observed force, ``K*z <- K*z (F_ref / F)``, settles at
``F_ref / p``, between 222 and 2000 N/m for ``F_ref = 10 N``: inside the gain bounds
(50 to 2000 N/m), so it can hold the band at every height. A stiff fixed K*z that
presses deep also meets the force limit: the spring bound caps its steady push at
40 N, but with K*z >= 800 N/m and p >= 2.5 cm the landing transient reached 66 to 74 N
(measured, one episode per setting), at or above the 70 N limit; on the oracle's
selection episodes the fixed K*z >= 1000 N/m had mean peaks of 59 to 80 N.

**Caveat: the gap is the scripted trajectory's, as on UnitMass-v0.** The argument
holds for the registered trajectory (depth 2.5 cm), which the oracle keeps. A fixed-gain
policy free to choose its trajectory can press deeper with a softer spring: the ratio
``(d + 2 cm) / (d - 2 cm)`` falls below 3 for ``d`` above 4 cm. It pays for that in
settling time (``sqrt(K*z / M*)`` with M* at least 0.6 Lambda), which the in-band
count, started at the first contact, charges only in part: on the oracle's 50 evaluation
episodes, the same wiper with ``depth=0.125`` and fixed K*z = 100 N/m succeeds in 0.82
(zeta 1; 0.56 at zeta 1.5), against the hand schedule's 0.96: +17 %, under the 20 %
of a gap. So a learner with fixed gains that may also move its goal can come close; what
the gains add here is settling speed at the found depth.

The trade-off also changes within the episode, though less than it might: the landing
impact is mostly the arm's momentum (Lambda about 44 kg along z, landing at 4 cm/s),
47 to 64 N in the probes at small penetration whatever K*z, so the limit sits above
it; what changes at contact is which K*z the unknown penetration needs, and only the
contact reveals it.
Axes needing different stiffness is not a lever here (the oracle's fixed grid is per
axis group).

## Action space
As Wipe-v0.

## Observation space
As Wipe-v0 (12 task entries), except that the end effector's position, the
nearest unwiped marker and the markers' centroid are given as if the table were
at its nominal height: ``position - observed_table_top``, and each marker
shifted down by the table's offset before it is compared with the end effector.
Until the tool touches the table, two episodes of the same seed with different
table heights observe the same values, bit for bit (tested).

## Rewards
Wipe-v0's terms and weights. A step that breaks the table (or diverges) earns
``worst_step_reward() * (T - t + 1)`` (``info["reward/broken"]``; -7 per step by
default) in place of its terms: that step and every step it cuts off paid at the
worst rate a stable step can, so continuing never earns less. (``excess_force``
keeps its form, but a step whose peak exceeds the limit ends the episode, so it pays 0
on any step that is not the last.)

## Episode end
Truncated after 200 steps, as Wipe-v0; terminated when the simulation diverges or
the table breaks. Success is ``info["is_success"]`` at the last step (see above).

``info`` adds to Wipe-v0's: ``broken`` (the table broke this episode) and
``in_band_fraction`` (the fraction so far of the steps since the first contact with
``F_n`` in the band; 0 before contact). ``table_height`` still reports the true
offset (info, not observation).

## Arguments
Wipe-v0's, with these defaults changed or added:
- ``force_limit``: N, default 70 (the fragile limit; must exceed the band's upper end);
- ``success_fraction``: default 0.8;
- ``in_band_fraction``: default 0.7, in [0, 1].

## Oracle (issue 12)
Measured with ``impedance-gym oracle`` (``eval/oracle/``: the scripted trajectory
unchanged, gains mode ``variable_kd``; n = 50 evaluation episodes, the same for
every row and seen by no choice)::

    impedance-gym oracle --env impedance_gym/Wipe-v1 --episodes 50 --select-episodes 10 \
        --search-episodes 4 --budget 12000 --top-k 3 --grid-K lateral=1500 \
        vertical=150,200,250,330,400,500,700,1000,1500,2000 rotation=50 \
        --grid-zeta 0.7 1.0 1.5 --out runs/oracle/wipe_v1

30 fixed points (10 vertical K* over the bounds x 3 zeta; lateral and rotational K*
as the hand schedule's), 10 selection episodes each; CMA-ES 16 trials, 12 273 env
steps. The headline metric is success (defined above), then force RMSE in contact.
Means with 95 % bootstrap CIs; differences paired over the same episodes:

=================================  ===================  ===================  ==================
configuration                      success              force RMSE (N)       peak force (N)
=================================  ===================  ===================  ==================
best fixed (K*z 400, zeta 1.5)     0.70 [0.58, 0.82]    6.43 [6.00, 6.90]    50.0 [49.1, 51.0]
hand schedule (best schedule)      0.96 [0.90, 1.00]    3.89 [3.71, 4.09]    52.0 [50.3, 53.6]
optimised schedule (trial 11)      0.90 [0.82, 0.98]    5.91 [4.69, 8.12]    51.2 [47.8, 54.0]
hand - best fixed                  +0.26 [0.14, 0.38]   -2.54 [-3.01, -2.11] +1.9 [0.2, 3.7]
                                   +37 %: gap           39 %: gap            no gap
optimised - best fixed             +0.20 [0.06, 0.34]   -0.52 [-2.00, 1.96]  +1.2 [-2.4, 3.9]
                                   +29 %: gap           no gap               no gap
=================================  ===================  ===================  ==================

The best fixed gains reach 0.70, near the 3/4 of the analytic argument. In a 12-episode
probe the hand schedule's loop ended at K*z from 254 to 2000 N/m, depending on the table.
``docs/results.md`` (oracle section, "Wipe-v1") has the budgets and wall-clock.

### With the force-aware trajectory (issue 27): a trajectory gap
The same command with the oracle's force-aware lines (the card's
:class:`~impedance_gym.policies.force_aware.WipeGuardedAdmittance`: the baseline's hover and sweep, a guarded
landing at ``approach_speed`` until the F/T normal force exceeds ``contact_threshold``, then admittance on the
low-passed normal force toward ``force_ref``; CMA-ES over the fixed K* (3 groups), zeta and its 6 params jointly
from the best grid point and the family's defaults, 16 trials, 12 149 env steps; the schedule family and the
same params from the hand schedule, 20 trials, 12 379 env steps; 1430 s on a shared CPU)::

    impedance-gym oracle --env impedance_gym/Wipe-v1 --episodes 50 --select-episodes 10 \
        --search-episodes 4 --budget 12000 --top-k 3 --grid-K lateral=1500 \
        vertical=150,200,250,330,400,500,700,1000,1500,2000 rotation=50 \
        --grid-zeta 0.7 1.0 1.5 --out runs/oracle/wipe_v1_traj

=================================  ===================  ===================  ==================
configuration                      success              force RMSE (N)       peak force (N)
=================================  ===================  ===================  ==================
best fixed, scripted (as above)    0.70 [0.58, 0.82]    6.43 [6.00, 6.90]    50.0 [49.1, 51.0]
hand schedule (best schedule)      0.96 [0.90, 1.00]    3.89 [3.71, 4.09]    51.9 [50.3, 53.6]
best fixed, force-aware (trial 0)  0.94 [0.88, 1.00]    3.78 [3.58, 3.98]    48.2 [46.6, 49.7]
schedule, force-aware (trial 0)    0.96 [0.90, 1.00]    3.65 [3.41, 3.89]    49.2 [47.3, 51.0]
hand - best fixed, force-aware     +0.02 [-0.06, 0.10]  +0.11 [-0.12, 0.33]  +3.8 [1.9, 5.8]
                                   2 %: no gap          -3 %: no gap         no gap
verdict                            **trajectory gap**   **trajectory gap**   no gap
=================================  ===================  ===================  ==================

The best fixed gains on the force-aware trajectory are the grid's (K* 1500 / 1500 / 400 N/m, 50 N·m/rad,
zeta 1.5) with the family's defaults (trial 0: landing 4 cm/s, threshold 2 N, admittance 1e-4 m/N per step
toward 10 N, at most 2 cm/s, force low-pass weight 0.8; set by hand on a few episodes of seed 90 at these
gains). **The whole of this task's gap is the trajectory's**: regulating the normal force through the target
at a fixed K*z holds the band at any table height, as the schedule's force loop on K*z does.

## Version history
* v1: Wipe-v0 with an unobserved table height, a fragile table and an in-band success
  (issue 12); v0 is unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .task_terms import in_range
from .wipe_v0 import CONTACT_THRESHOLD, WipeEnv


class WipeV1Env(WipeEnv):
    """Wipe a fragile table of unknown height with the force in a band; see the module docstring."""

    def _configure_task(
        self,
        table_height_range: tuple[float, float] = (-0.02, 0.02),
        force_band: tuple[float, float] = (5.0, 15.0),
        force_limit: float = 70.0,
        success_fraction: float = 0.8,
        in_band_fraction: float = 0.7,
        **weights: float,
    ) -> None:
        super()._configure_task(
            table_height_range=table_height_range,
            force_band=force_band,
            force_limit=force_limit,
            success_fraction=success_fraction,
            **weights,
        )
        self.in_band_fraction = in_range("in_band_fraction", in_band_fraction, 0.0, 1.0)

    def _reset_task(self) -> None:
        super()._reset_task()
        self.broken = False
        self._contact_steps = 0  # steps since the first contact, that one included
        self._band_steps = 0  # of those, steps with the true normal force in the band

    def _observed_table_top(self) -> np.ndarray:
        """The nominal top: the table's true height is found only by touching it."""
        return self.table_top - np.array([0.0, 0.0, self.table_height])

    def _task_failure(self) -> str | None:
        self.broken = self.broken or self.arm.peak_contact_force > self.force_limit
        return "broken" if self.broken else None

    def _reward_terms(self) -> dict[str, float]:
        terms = super()._reward_terms()
        normal, _ = self._forces()
        if self._contact_steps or normal > CONTACT_THRESHOLD:
            self._contact_steps += 1
            self._band_steps += int(self._band_error(normal) == 0.0)
        return terms

    @property
    def band_fraction(self) -> float:
        """Fraction of the steps since the first contact with the true normal force in the band (0 before it)."""
        return self._band_steps / self._contact_steps if self._contact_steps else 0.0

    def _is_success(self) -> bool:
        return not self.broken and super()._is_success() and self.band_fraction >= self.in_band_fraction

    def _task_info(self) -> dict[str, Any]:
        return {**super()._task_info(), "broken": self.broken, "in_band_fraction": self.band_fraction}
