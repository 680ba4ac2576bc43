"""What every impedance_gym env offers, whatever simulates it (numpy UnitMass or a robosuite arm).

Callers ask the protocol, never the env's name or ``hasattr``: a new task that implements it works with
the residual wrapper, the oracle and the benchmarks unchanged (``isinstance(env.unwrapped,
ImpedanceTaskEnv)`` checks the members exist).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from .action_space import ActionLayout


@runtime_checkable
class ImpedanceTaskEnv(Protocol):
    """The members an impedance_gym env exposes on ``env.unwrapped``.

    Attributes:
        layout: the action layout (trajectory then gains; its bounds and fixed gains).
        control_freq: the policy rate, Hz.
        force_limit: the task's contact-force limit, N (None: it has none).
        inertia_scale: what the ``M`` gain bounds are multiples of now, (d,) kg or kg·m² (None: the bounds
            are absolute, as on UnitMass).
    """

    layout: ActionLayout
    control_freq: float
    force_limit: float | None

    @property
    def inertia_scale(self) -> np.ndarray | None: ...

    def gains_in_force(self) -> dict[str, np.ndarray]:
        """Per-axis ``K``, ``damping_ratio`` and ``M`` the law uses now, each (d,)."""
        ...

    def fixed_gains_in_force(self) -> dict[str, np.ndarray]:
        """Per-axis gains an env of the same kwargs in ``gains="fixed"`` would apply now, each (d,)."""
        ...
