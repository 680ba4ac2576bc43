"""Energy tank that keeps time-varying impedance passive (Ferraguti et al. 2013).

The designed closed loop ``M* ë + B* ė + K* e = 0`` (e = x* - x, no external
input) stores ``V = ½ ėᵀ M* ė + ½ eᵀ K* e``. With constant gains V only falls,
by the power ``ėᵀ B* ė`` the damper dissipates. Changing gains changes V
instantly by

    dV = ½ eᵀ (K*_new - K*_old) e + ½ ėᵀ (M*_new - M*_old) ė,

so a policy that stiffens when the spring is stretched and softens when it is
not can pump energy without bound. The tank stores what the damper
dissipates (up to ``capacity``) and pays for every gain change: a change that
would drain it below zero is scaled back to what the tank can pay. Hence
``V(t) + T(t) <= V(0) + T(0)`` at all times, and V never exceeds its initial
value plus the tank's capacity.
"""

from __future__ import annotations

import numpy as np

from .gains import ImpedanceGains


def impedance_energy(gains: ImpedanceGains, error: np.ndarray, error_rate: np.ndarray) -> float:
    """``½ ėᵀ M* ė + ½ eᵀ K* e``, J; ``error`` = x* - x and ``error_rate`` = xd* - xd, shape (d,)."""
    return 0.5 * float(error_rate @ gains.inertia @ error_rate + error @ gains.stiffness @ error)


class EnergyTank:
    """The tank's state and its two operations; one per controlled arm.

    Args:
        capacity: the most energy it holds, J (> 0).
        initial: the energy it starts with, J, in [0, capacity] (default: capacity / 2).
    """

    def __init__(self, capacity: float, initial: float | None = None) -> None:
        if not (np.isfinite(capacity) and capacity > 0):
            raise ValueError(f"capacity must be positive and finite, got {capacity!r}")
        initial = 0.5 * capacity if initial is None else float(initial)
        if not 0.0 <= initial <= capacity:
            raise ValueError(f"initial must be in [0, capacity], got {initial!r}")
        self.capacity = float(capacity)
        self.initial = initial
        self.energy = initial

    def reset(self) -> None:
        """Back to the initial energy."""
        self.energy = self.initial

    def store(self, energy: float) -> None:
        """Add dissipated energy (J, >= 0), up to the capacity."""
        self.energy = min(self.capacity, self.energy + max(float(energy), 0.0))

    @staticmethod
    def dissipated_power(gains: ImpedanceGains, error_rate: np.ndarray) -> float:
        """``ėᵀ B* ė``, W: what the damper takes out of the designed loop."""
        return float(error_rate @ gains.damping @ error_rate)

    def admit(
        self, old: ImpedanceGains, new: ImpedanceGains, error: np.ndarray, error_rate: np.ndarray
    ) -> ImpedanceGains:
        """The gains to switch to: ``new`` if the tank can pay for it, else the affordable part of the change.

        The change is scaled by ``lam`` in [0, 1] (all three matrices interpolate,
        so they stay SPD); the energy it costs (or returns) is booked.
        """
        cost = impedance_energy(new, error, error_rate) - impedance_energy(old, error, error_rate)
        if cost <= self.energy:
            self.energy = min(self.capacity, self.energy - cost)
            return new
        lam = self.energy / cost  # cost > energy >= 0, and the cost is linear in lam
        self.energy = 0.0
        return ImpedanceGains(
            old.stiffness + lam * (new.stiffness - old.stiffness),
            old.damping + lam * (new.damping - old.damping),
            old.inertia + lam * (new.inertia - old.inertia),
        )
