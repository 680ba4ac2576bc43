"""Energy tank that keeps time-varying impedance passive (Ferraguti et al. 2013).

The designed closed loop ``M* ë + B* ė + K* e = F^`` (e = x* - x, F^ the fed-back
wrench the robot exerts) stores ``V = ½ ėᵀ M* ė + ½ eᵀ K* e``. With constant gains
``dV/dt = -ėᵀ B* ė + ėᵀ F^``: V only falls, by the power the damper dissipates,
except for the work of the port (ė, F^). Changing gains changes V instantly by

    dV = ½ eᵀ (K*_new - K*_old) e + ½ ėᵀ (M*_new - M*_old) ė,

so a policy that stiffens when the spring is stretched and softens when it is
not can pump energy without bound. The tank pays for every gain change (a change
that would drain it below zero is scaled back to what the tank can pay), and is
refilled, up to ``capacity``, by what the loop actually loses.

What the loop loses is *observed*, not assumed (:meth:`EnergyTank.book`): over
each physics step the tank is credited ``-(V_after - V_before) + F^ᵀ (e_after -
e_before)``, the change of V that the port's work does not explain, with the
gains in force. For the designed loop that is the damper's dissipation; on the
simulated arm it also carries what the design does not: torque saturation, the
zero-order hold, the one-step-old force feedback, the virtual trajectory's
discontinuities. Any of those that *adds* energy drains the tank, and can drive
it below zero (a debt): while in debt no costly gain change is admitted, and, once
any gain change was asked for, the arm raises its damping and saturates its
torques passively (``ImpedanceArm``) until the loop has paid the debt back. A tank
never asked to change the gains is transparent.
Hence, with ``W`` the port's work and ``T`` the tank's energy,

    V(t) + T(t) <= V(0) + T(0) + W(t)      at all times,

exactly, with T(t) allowed negative; the energy the arm really has is bounded by
``V(0) + T(0) + W(t) + D(t)`` where ``D(t) = max(0, -min T)`` is the largest debt so far
(:attr:`EnergyTank.largest_debt`), zero unless something outside the gains added energy.
"""

from __future__ import annotations

import numpy as np

from .gains import ImpedanceGains


def impedance_energy(gains: ImpedanceGains, error: np.ndarray, error_rate: np.ndarray) -> float:
    """``½ ėᵀ M* ė + ½ eᵀ K* e``, J; ``error`` = x* - x and ``error_rate`` = xd* - xd, shape (d,)."""
    return 0.5 * float(error_rate @ gains.inertia @ error_rate + error @ gains.stiffness @ error)


CHANGE_RTOL = 1e-9
"""Gains within this relative difference of those in force are no change (the action decode's rounding)."""


class EnergyTank:
    """The tank's state and its operations; one per controlled arm.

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
        self.reset()

    def reset(self) -> None:
        """Back to the initial energy, no debt, no change asked for."""
        self.energy = self.initial
        self.largest_debt = 0.0
        self.asked_to_change = False
        self._first_admission = True

    @property
    def in_debt(self) -> bool:
        """True while the tank holds less than nothing: the loop gained energy no gain change paid for."""
        return self.energy < 0.0

    def store(self, energy: float) -> None:
        """Add dissipated energy (J, >= 0), up to the capacity."""
        self.energy = min(self.capacity, self.energy + max(float(energy), 0.0))

    def book(self, energy: float) -> None:
        """Credit (energy > 0) or charge (energy < 0) what the loop lost or gained beyond the port's work, J.

        The tank keeps at most its capacity; a charge it cannot pay leaves it in debt (energy < 0)."""
        self.energy = min(self.capacity, self.energy + float(energy))
        if self.energy < -self.largest_debt:
            self.largest_debt = -self.energy

    @property
    def answers_for_debt(self) -> bool:
        """True while in debt once any gain change was asked of the tank: the arm then raises its damping and
        saturates its torques passively (:func:`passive_saturation`). A tank never asked to change the gains is
        transparent, so a constant-gain loop runs bit for bit as without it (a debt it runs up is the actuator's
        saturation, which no gain change caused; it is still booked and reported in :attr:`largest_debt`)."""
        return self.energy < 0.0 and self.asked_to_change

    @staticmethod
    def dissipated_power(gains: ImpedanceGains, error_rate: np.ndarray) -> float:
        """``ėᵀ B* ė``, W: what the damper takes out of the designed loop."""
        return float(error_rate @ gains.damping @ error_rate)

    def admit(
        self, old: ImpedanceGains, new: ImpedanceGains, error: np.ndarray, error_rate: np.ndarray
    ) -> ImpedanceGains:
        """The gains to switch to: ``new`` if the tank can pay for it, else the affordable part of the change.

        The change is scaled by ``lam`` in [0, 1] (all three matrices interpolate,
        so they stay SPD); the energy it costs (or returns) is booked. A change that
        returns energy is always admitted (it pays back a debt first); in debt, no
        change that costs energy is.
        """
        if self._first_admission:  # the loop's own gains replace the arm's reset gains: not a change of the loop
            self._first_admission = False
        elif not self.asked_to_change:
            self.asked_to_change = not all(
                np.allclose(a, b, rtol=CHANGE_RTOL, atol=0.0)
                for a, b in ((new.stiffness, old.stiffness), (new.damping, old.damping), (new.inertia, old.inertia))
            )
        cost = impedance_energy(new, error, error_rate) - impedance_energy(old, error, error_rate)
        if cost <= self.energy or cost <= 0.0:
            self.energy = min(self.capacity, self.energy - cost)
            return new
        lam = max(self.energy, 0.0) / cost  # cost > max(energy, 0) >= 0, and the cost is linear in lam
        if lam == 0.0:
            return old
        self.energy = 0.0
        return ImpedanceGains(
            old.stiffness + lam * (new.stiffness - old.stiffness),
            old.damping + lam * (new.damping - old.damping),
            old.inertia + lam * (new.inertia - old.inertia),
        )


DEBT_DAMPING_RATIO = 1.0
"""While the tank is in debt the arm's damping ratio is raised to at least this (critical damping) on every axis."""


def with_damping_ratio_at_least(gains: ImpedanceGains, ratio: float) -> ImpedanceGains:
    """``gains`` with each diagonal ``B*_ii`` raised to at least ``2 ratio sqrt(K*_ii M*_ii)`` (``gains`` itself if
    none is below). B* is not part of the stored energy, so this costs the tank nothing; adding a non-negative
    diagonal keeps B* symmetric positive semidefinite."""
    k, m = np.diag(gains.stiffness), np.diag(gains.inertia)
    raise_by = np.maximum(2.0 * ratio * np.sqrt(k * m) - np.diag(gains.damping), 0.0)
    if not (raise_by > 0.0).any():
        return gains
    return ImpedanceGains.valid_by_construction(gains.stiffness, gains.damping + np.diag(raise_by), gains.inertia)


def passive_saturation(torque: np.ndarray, low: np.ndarray, high: np.ndarray, power: np.ndarray) -> np.ndarray:
    """The torque in ``[low, high]`` nearest ``torque`` (N·m, shape (n,)) whose difference from it feeds the
    designed loop no power: ``power · (tau - torque) <= 0``, with ``power`` (shape (n,), W per N·m) the loop's
    energy rate per unit of torque error. It is ``clip(torque - mu power)`` for the smallest ``mu >= 0`` that
    meets the bound (found by bisection; the box's most dissipative corner if none does)."""

    def saturated(mu: float) -> np.ndarray:
        return np.minimum(np.maximum(torque - mu * power, low), high)

    def passive(candidate: np.ndarray) -> bool:
        return float(power @ (candidate - torque)) <= 0.0

    clipped = saturated(0.0)
    if passive(clipped):
        return clipped
    lo_mu, hi_mu = 0.0, float(np.max(high - low)) / max(float(np.max(np.abs(power))), 1e-300)
    for _ in range(60):  # bracket: double mu until the clip is passive
        candidate = saturated(hi_mu)
        if passive(candidate):
            break
        hi_mu *= 2.0
    else:
        return candidate
    for _ in range(50):
        mid = 0.5 * (lo_mu + hi_mu)
        if passive(saturated(mid)):
            hi_mu = mid
        else:
            lo_mu = mid
    return saturated(hi_mu)
