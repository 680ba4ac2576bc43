"""The eval's typed input error, at the bottom of the package so that every layer can raise it."""

from __future__ import annotations

from ..control.exceptions import ImpedanceGymError


class OracleError(ImpedanceGymError, ValueError):
    """Bad oracle input (the message says which).

    Also the base of the errors of what reads oracle runs and their statistics: the gap verdict
    (:func:`impedance_gym.eval.stats.gap.gap_verdict`), paired differences, campaign curves and campaign reports.
    """
