"""``impedance-gym oracle``: can the best gain schedule beat the best fixed gains on a task's scripted trajectory?

Issue #12: before any RL, a contact task must be able to reward varying the
gains. For one task this runs the task's scripted baseline
(:func:`~impedance_gym.policies.scripted_policy`) with its trajectory unchanged,
in a variable gains mode, with three kinds of gains, on the same seeded
episodes:

1. **best fixed**: a grid over per-axis-group K* (and zeta, and M* in
   ``variable_full``), held by :class:`~impedance_gym.policies.FixedGainsPolicy`;
   the grid point with the best selection score on the *selection* episodes wins.
2. **hand schedule**: the task's :data:`~impedance_gym.policies.schedules.HAND_SCHEDULES` entry.
3. **optimised schedule**: :class:`~impedance_gym.policies.schedules.PhaseSchedule`
   parameters (per phase: log K* per axis group, one zeta, log M* per group in
   ``variable_full``; a contact force loop's gain and target force) searched by
   optuna's CMA-ES sampler, warm-started at the hand schedule. Each trial runs
   ``search_episodes`` *search* episodes and scores their mean return; the
   search stops once it has spent ``search_budget`` env steps. The ``top_k``
   trials are then re-run on the selection episodes and the best by the
   selection score wins.

The best schedule is the better of 2 and 3 on the selection episodes. All
three are then run on the *evaluation* episodes (n = ``episodes``), which no
choice has seen. Every episode runs through the one rollout loop
(:func:`~impedance_gym.policies.rollout`): episode i of seed s is reset with
:func:`~impedance_gym.policies.episode_seed` ``(s, i)`` = ``SEED_STRIDE * s + i``;
the evaluation, selection and search seeds differ.

Selection score: the objective metrics (the task card's
:class:`~impedance_gym.envs.task_card.OracleCard`: success on every task; ``objective`` may name
others, e.g. success then peak force), each in its better direction, compared lexicographically,
then the mean return to break ties.

Gap rule (per headline metric): the paired difference ``schedule - fixed``
over the evaluation episodes (both finite), with a 95 % percentile-bootstrap
CI. A **gap** is an improvement of at least :data:`~impedance_gym.eval.stats.gap.GAP_THRESHOLD` (20 %)
relative to the best fixed gains' mean, in the metric's better direction,
with the CI of the paired difference excluding 0 on that side. With a fixed
mean of 0 any significant improvement counts as a gap.

A run directory holds the same files as ``impedance-gym eval`` where they
apply: ``metrics.csv`` (one row per evaluation episode and configuration),
``summary.csv`` (:func:`~impedance_gym.eval.stats.statistics.summarize`),
``results.json``, ``bars.png``, ``report.md``/``report.html``; and the
oracle's own ``gaps.csv`` (the paired differences and verdicts),
``grid.csv``, ``search.csv`` (every CMA-ES trial) and ``gains_vs_force.png``
(the schedules' K* against the observed contact force over one episode).

The modules, in the order of a run: :mod:`.settings` (the settings and their errors), :mod:`.grid` (the fixed-gain
grid), :mod:`.runner` (running candidates, the judged evaluation), :mod:`.selection` (selection scores and the
choices), :mod:`.search` (the searched schedule family and CMA-ES), :mod:`.run` (the whole run), :mod:`.report`
and :mod:`.plot` (its report and figure). The candidates themselves are in
:mod:`impedance_gym.eval.configs.candidates` (the eval reads oracle runs through them) and the gap rule in
:mod:`impedance_gym.eval.stats.gap`; both are handed on here.
"""

from ..configs.candidates import Candidate, fixed_candidate, make_policy, oracle_run
from ..errors import OracleError
from ..stats.gap import GAP_THRESHOLD, GapVerdict, gap_verdict
from .grid import Grid, GridError, GridOverride, default_grid, parse_group_values
from .run import run_oracle
from .runner import compare_candidates
from .search import SearchSpace
from .selection import selection_score
from .settings import (
    OracleSettings,
    OutputDirError,
    UnknownTaskError,
    check_out_dir,
    oracle_task,
    oracle_tasks,
    smoke_settings,
)

__all__ = [
    "GAP_THRESHOLD",
    "Candidate",
    "GapVerdict",
    "Grid",
    "GridError",
    "GridOverride",
    "OracleError",
    "OracleSettings",
    "OutputDirError",
    "SearchSpace",
    "UnknownTaskError",
    "check_out_dir",
    "compare_candidates",
    "default_grid",
    "fixed_candidate",
    "gap_verdict",
    "make_policy",
    "oracle_run",
    "oracle_task",
    "oracle_tasks",
    "parse_group_values",
    "run_oracle",
    "selection_score",
    "smoke_settings",
]
