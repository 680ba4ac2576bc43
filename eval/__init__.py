"""impedance_gym.eval: evaluation, statistics and reports, in subpackages that import one way only.

From the bottom up (each imports only those below it; a test, ``tests/test_layering.py``, checks it):

* :mod:`.errors`, :mod:`.figures`: the eval's typed input error and matplotlib's Agg pyplot;
* :mod:`.stats`: per-episode metrics, bootstrap statistics and verdicts, the gap rule, paired differences;
* :mod:`.configs`: what is evaluated (configurations, stiffness levels, the oracle's candidates);
* :mod:`.records`: rollouts of configurations to records and metrics (in processes), videos, an eval's
  configurations with their grid searches;
* :mod:`.robustness`: the robustness sweeps;
* :mod:`.report`: ``impedance-gym eval`` (its pipeline, content, plots, passivity-guard section and rendering);
* :mod:`.oracle`: ``impedance-gym oracle`` (grid, search, selection, the run, its report);
* :mod:`.campaign`: the demo, campaign learning curves and the campaign sections of ``docs/results.md``.

:mod:`.physics` (the physics checks and probes of the envs) stands beside them and imports none of them.
Nothing here imports :mod:`impedance_gym.cli`: the command line calls these modules, not the reverse.
"""
