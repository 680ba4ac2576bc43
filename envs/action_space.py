"""The normalised impedance action shared by every environment: ``Box(-1, 1)`` in named slices.

Layout, in this order (a slice is present only if the gains mode has it)::

    [ trajectory (n) | stiffness (d) | damping_ratio (d) | inertia (d) ]

* ``trajectory``: the virtual-trajectory increment in unit coordinates, in
  [-1, 1]; each environment scales it to metres or radians per policy step.
* ``stiffness`` K* and ``inertia`` M*: log-linear within their bounds,
  ``value = low * (high / low) ** ((a + 1) / 2)``, so a = -1, 0, 1 give low,
  the geometric mean, and high.
* ``damping_ratio`` zeta: linear within its bounds,
  ``value = low + (high - low) * (a + 1) / 2``.
* Damping follows ``B* = 2 zeta sqrt(K* M*)`` per axis
  (:meth:`ImpedanceGains.from_diagonal`).
* Relative inertia (``inertia_scale``, the arm envs): the ``M`` bounds are
  then multiples of a per-axis reference inertia (the arm's own, diag Lambda
  or diag M(q)), so the decoded ``M* = ratio * inertia_scale``; fixed gains
  stay absolute (kg, kg·m²). The rate limit and the observed gains
  (:meth:`ActionLayout.normalised_gains`) then work on ``M* / inertia_scale``;
  the rate limit on a relative M* is strict (no rise from the bound's low).

Gains modes (docs/law.md):

=================  =============================================
mode               slices after ``trajectory``
=================  =============================================
``fixed``          none: K*, zeta, M* all come from the fixed gains
``variable_k``     stiffness
``variable_kd``    stiffness, damping_ratio
``variable_full``  stiffness, damping_ratio, inertia
=================  =============================================

Gains the mode does not decode are held at the *fixed gains*. Fixed gains
need not lie within the bounds: the bounds only limit what a policy can
choose, and a fixed-gain baseline outside that range (say, stiffer than any
learned gain) is a legitimate comparison. Fixed gains are still validated:
K* >= 0, zeta >= 0, M* > 0, finite, one value or one per axis.

Bounds must satisfy ``low <= high`` (``low == high`` pins a gain), with
``low > 0`` for K* and M* (log-linear decoding) and ``low >= 0`` for zeta.

Rate limit (:class:`GainRateLimit`, optional): the gains a policy decodes
may move at most so far per policy step from the gains in force, per axis::

    |ln K*_new - ln K*_old| <= rate["K"]          (a factor e^rate per step)
    |zeta_new - zeta_old|   <= rate["damping_ratio"]
    |ln M*_new - ln M*_old| <= rate["M"]

A request beyond that is moved to the limit (the decoded value is clipped to
``[old e^-r, old e^r]``, resp. ``[old - r, old + r]``); only the gains the
mode decodes are limited (fixed gains are constant anyway). An axis whose old
K* or M* is below the bound's low (a fixed K* may be 0) may rise from ``low``
by the factor instead. :data:`DEFAULT_GAIN_RATE_LIMIT` is the arm envs'
default; ``docs/stability.md`` derives it.

Finite actions outside [-1, 1] are clipped. A wrong shape raises
:class:`ShapeError`, NaN or inf raises :class:`NonFiniteError` (both are
``ValueError``), and nothing is mutated: decoding is a pure function.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from functools import cached_property
from types import MappingProxyType
from typing import Literal, NamedTuple

import gymnasium as gym
import numpy as np

from ..control.exceptions import InvalidGainsError, NonFiniteError, ShapeError
from ..control.gains import ImpedanceGains

GainsMode = Literal["fixed", "variable_k", "variable_kd", "variable_full"]

GAINS_MODES: tuple[str, ...] = ("fixed", "variable_k", "variable_kd", "variable_full")
"""The four gains modes, in order of how many gains the policy sets."""

GAIN_KEYS: tuple[str, ...] = ("K", "damping_ratio", "M")
"""Keys of ``fixed_gains`` and ``gain_bounds``: stiffness, damping ratio, inertia."""

SLICE_NAMES: tuple[str, ...] = ("trajectory", "stiffness", "damping_ratio", "inertia")
"""Names of the action slices, in layout order."""

MODE_GAINS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "fixed": (),
        "variable_k": ("K",),
        "variable_kd": ("K", "damping_ratio"),
        "variable_full": ("K", "damping_ratio", "M"),
    }
)
"""Gain keys each mode decodes from the action."""

_SLICE_OF_KEY = MappingProxyType({"K": "stiffness", "damping_ratio": "damping_ratio", "M": "inertia"})
_LOG_KEYS = frozenset({"K", "M"})


def check_gains_mode(mode: object) -> str:
    """Return ``mode`` if it is one of :data:`GAINS_MODES`.

    Raises:
        ValueError: ``"gains must be one of ['fixed', 'variable_k', 'variable_kd', 'variable_full'], got 'x'"``.
    """
    if not isinstance(mode, str) or mode not in GAINS_MODES:
        raise ValueError(f"gains must be one of {list(GAINS_MODES)}, got {mode!r}")
    return mode


def _check_dim(dim: object) -> int:
    if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim < 1:
        raise ValueError(f"dim must be a positive integer, got {dim!r}")
    return int(dim)


def _per_axis(name: str, value: object, dim: int) -> np.ndarray:
    """``value`` (a scalar or a (dim,) vector) as a new read-only float64 (dim,) array."""
    array = np.array(value, dtype=np.float64)  # a copy: the caller's array is never aliased
    if array.ndim == 0:
        array = np.full(dim, float(array))
    elif array.shape != (dim,):
        raise ShapeError(name, (dim,), array.shape)
    if not np.isfinite(array).all():
        raise NonFiniteError(name)
    array.setflags(write=False)
    return array


def _first_axis(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def _check_unknown_keys(what: str, spec: Mapping[str, object]) -> None:
    if not isinstance(spec, Mapping):
        raise InvalidGainsError(f"{what} must be a dict with keys {list(GAIN_KEYS)}, got {type(spec).__name__}")
    unknown = sorted(set(spec) - set(GAIN_KEYS), key=str)
    if unknown:
        raise InvalidGainsError(f"{what} has unknown keys {unknown}; valid keys are {list(GAIN_KEYS)}")


@dataclasses.dataclass(frozen=True, eq=False)
class GainBounds:
    """Per-axis ``(low, high)`` bounds that the policy's gains are decoded into.

    Each of ``K`` (N/m or N·m/rad), ``damping_ratio`` (dimensionless) and ``M``
    (kg or kg·m²) is given as a ``(low, high)`` pair of scalars or (dim,)
    vectors; after construction each is a pair of read-only (dim,) arrays.

    Raises:
        InvalidGainsError: not a pair; ``low > high``; ``low <= 0`` for K or M;
            ``low < 0`` for damping_ratio. Messages, e.g.
            ``"gain_bounds['K'] low must not exceed high, got low=500 > high=100 on axis 0"``,
            ``"gain_bounds['M'] low must be positive (decoded log-linearly), got 0 on axis 0"``,
            ``"gain_bounds['damping_ratio'] low must be non-negative, got -0.5 on axis 0"``.
        ShapeError: a vector does not have ``dim`` entries.
        NonFiniteError: a bound is NaN or infinite.
    """

    dim: int
    K: tuple[np.ndarray, np.ndarray]
    damping_ratio: tuple[np.ndarray, np.ndarray]
    M: tuple[np.ndarray, np.ndarray]

    def __post_init__(self) -> None:
        dim = _check_dim(self.dim)
        object.__setattr__(self, "dim", dim)
        for key in GAIN_KEYS:
            object.__setattr__(self, key, self._checked_pair(key, getattr(self, key), dim))

    @staticmethod
    def _checked_pair(key: str, value: object, dim: int) -> tuple[np.ndarray, np.ndarray]:
        name = f"gain_bounds[{key!r}]"
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
            raise InvalidGainsError(f"{name} must be a (low, high) pair, got {value!r}")
        low = _per_axis(f"{name} low", value[0], dim)
        high = _per_axis(f"{name} high", value[1], dim)
        inverted = low > high
        if inverted.any():
            i = _first_axis(inverted)
            raise InvalidGainsError(
                f"{name} low must not exceed high, got low={low[i]:.6g} > high={high[i]:.6g} on axis {i}"
            )
        if key in _LOG_KEYS and (low <= 0).any():
            i = _first_axis(low <= 0)
            raise InvalidGainsError(f"{name} low must be positive (decoded log-linearly), got {low[i]:.6g} on axis {i}")
        if key not in _LOG_KEYS and (low < 0).any():
            i = _first_axis(low < 0)
            raise InvalidGainsError(f"{name} low must be non-negative, got {low[i]:.6g} on axis {i}")
        return low, high

    @classmethod
    def from_mapping(cls, spec: Mapping[str, object] | None, default: GainBounds) -> GainBounds:
        """``default`` with the keys in ``spec`` replaced (a missing key keeps its default; None keeps all).

        Raises:
            InvalidGainsError: ``spec`` has a key outside ``K``, ``damping_ratio``, ``M``, e.g.
                ``"gain_bounds has unknown keys ['D']; valid keys are ['K', 'damping_ratio', 'M']"``,
                or a bound is invalid (see the class).
        """
        if spec is None:
            return default
        _check_unknown_keys("gain_bounds", spec)
        return dataclasses.replace(default, **dict(spec))

    def from_unit(self, key: str, unit: np.ndarray) -> np.ndarray:
        """Decode unit coordinates in [-1, 1] (clipped) to gain values, shape (dim,).

        K and M: ``low * (high / low) ** ((a + 1) / 2)``; damping_ratio: ``low + (high - low) (a + 1) / 2``.
        """
        low, high = getattr(self, key)
        fraction = (np.clip(unit, -1.0, 1.0) + 1.0) * 0.5
        if key in _LOG_KEYS:
            values = low * (high / low) ** fraction
        else:
            values = low + (high - low) * fraction
        return np.where(fraction >= 1.0, high, values)  # both endpoints exact, not just to rounding

    def to_unit(self, key: str, value: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`from_unit`; values outside the bounds saturate at -1 or 1; a pinned axis gives 0."""
        low, high = getattr(self, key)
        value = np.clip(np.asarray(value, dtype=np.float64), low, high)
        if key in _LOG_KEYS:
            span, offset = np.log(high / low), np.log(value / low)
        else:
            span, offset = high - low, value - low
        pinned = span <= 0
        fraction = np.where(pinned, 0.5, offset / np.where(pinned, 1.0, span))
        return 2.0 * fraction - 1.0


DEFAULT_GAIN_RATE_LIMIT: Mapping[str, float] = MappingProxyType(
    {"K": math.log(2.0), "damping_ratio": 0.5, "M": math.log(2.0)}
)
"""The arm envs' default ``gain_rate_limit``, per policy step: K* and M* change by at most a factor 2,
zeta by at most 0.5. A factor 2 at most doubles the designed loop's stored energy per step, which the
damper at the default fixed gains takes out again within a step at 20 Hz (``docs/stability.md``)."""


@dataclasses.dataclass(frozen=True, eq=False)
class GainRateLimit:
    """Largest change of each gain per policy step, per axis (see the module docstring).

    ``K`` and ``M``: the largest ``|ln(new / old)|`` (dimensionless; ln 2 lets a gain double or halve);
    ``damping_ratio``: the largest ``|new - old|``. Each is a positive finite scalar or (dim,) vector,
    or None for no limit on that gain; after construction each is a read-only (dim,) array or None.

    Raises:
        InvalidGainsError: a limit is not positive, e.g.
            ``"gain_rate_limit['K'] must be positive, got 0 on axis 0"`` (use None for no limit).
        ShapeError: a vector does not have ``dim`` entries.
        NonFiniteError: a limit is NaN or infinite.
    """

    dim: int
    K: np.ndarray | None = None
    damping_ratio: np.ndarray | None = None
    M: np.ndarray | None = None

    def __post_init__(self) -> None:
        dim = _check_dim(self.dim)
        object.__setattr__(self, "dim", dim)
        for key in GAIN_KEYS:
            value = getattr(self, key)
            if value is None:
                continue
            name = f"gain_rate_limit[{key!r}]"
            values = _per_axis(name, value, dim)
            if (values <= 0).any():
                i = _first_axis(values <= 0)
                raise InvalidGainsError(f"{name} must be positive, got {values[i]:.6g} on axis {i}")
            object.__setattr__(self, key, values)

    @classmethod
    def from_mapping(
        cls, spec: Mapping[str, object] | None, dim: int, default: Mapping[str, object] | None = None
    ) -> GainRateLimit | None:
        """The limit a ``gain_rate_limit`` argument gives: None for None (no limit at all); otherwise
        ``default`` (None: no limits) with the keys in ``spec`` replaced (a missing key keeps its default,
        a key set to None has no limit).

        Raises:
            InvalidGainsError: not a dict, or an unknown key, e.g.
                ``"gain_rate_limit has unknown keys ['B']; valid keys are ['K', 'damping_ratio', 'M']"``,
                or an invalid limit (see the class).
        """
        if spec is None:
            return None
        _check_unknown_keys("gain_rate_limit", spec)
        return cls(dim, **{**dict(default or {}), **dict(spec)})

    def apply(
        self,
        previous: Mapping[str, np.ndarray],
        requested: Mapping[str, np.ndarray],
        keys: tuple[str, ...],
        bounds: GainBounds,
    ) -> dict[str, np.ndarray]:
        """``requested`` with each gain of ``keys`` moved at most the limit from ``previous`` (new dict; pure).

        Args:
            previous: per-axis gains in force, ``{"K", "damping_ratio", "M"}`` each (dim,).
            requested: the decoded gains, same keys.
            keys: the gains to limit (those the action decodes).
            bounds: the decoding bounds (their low is where a gain below it may rise from).
        """
        out = dict(requested)
        for key in keys:
            rate = getattr(self, key)
            if rate is None:
                continue
            old = np.asarray(previous[key], dtype=np.float64)
            new = np.asarray(requested[key], dtype=np.float64)
            if key in _LOG_KEYS:
                factor = np.exp(rate)
                low, high = old / factor, np.maximum(old, bounds.K[0] if key == "K" else bounds.M[0]) * factor
            else:  # an axis with K* = 0 has no finite damping ratio in force: nothing to limit from
                finite = np.isfinite(old)
                low, high = np.where(finite, old - rate, -np.inf), np.where(finite, old + rate, np.inf)
            out[key] = np.minimum(np.maximum(new, low), high)
        return out


@dataclasses.dataclass(frozen=True, eq=False)
class FixedGains:
    """Gains held constant: all of them in ``fixed`` mode, the undecoded ones otherwise.

    ``K`` (N/m or N·m/rad, >= 0), ``damping_ratio`` (>= 0) and ``M`` (kg or
    kg·m², > 0) are each a scalar or a (dim,) vector; after construction each
    is a read-only (dim,) array. They need not lie within the gain bounds.

    Raises:
        InvalidGainsError: e.g. ``"fixed_gains['K'] must be non-negative, got -1 on axis 0"``,
            ``"fixed_gains['M'] must be positive, got 0 on axis 0"``.
        ShapeError: a vector does not have ``dim`` entries.
        NonFiniteError: a value is NaN or infinite.
    """

    dim: int
    K: np.ndarray
    damping_ratio: np.ndarray
    M: np.ndarray

    def __post_init__(self) -> None:
        dim = _check_dim(self.dim)
        object.__setattr__(self, "dim", dim)
        for key in GAIN_KEYS:
            name = f"fixed_gains[{key!r}]"
            values = _per_axis(name, getattr(self, key), dim)
            if key == "M" and (values <= 0).any():
                i = _first_axis(values <= 0)
                raise InvalidGainsError(f"{name} must be positive, got {values[i]:.6g} on axis {i}")
            if (values < 0).any():
                i = _first_axis(values < 0)
                raise InvalidGainsError(f"{name} must be non-negative, got {values[i]:.6g} on axis {i}")
            object.__setattr__(self, key, values)

    @classmethod
    def from_mapping(cls, spec: Mapping[str, object] | None, default: FixedGains) -> FixedGains:
        """``default`` with the keys in ``spec`` replaced (a missing key keeps its default; None keeps all).

        Raises:
            InvalidGainsError: an unknown key, e.g.
                ``"fixed_gains has unknown keys ['B']; valid keys are ['K', 'damping_ratio', 'M']"``,
                or an invalid value (see the class).
        """
        if spec is None:
            return default
        _check_unknown_keys("fixed_gains", spec)
        return dataclasses.replace(default, **dict(spec))

    @cached_property
    def gains(self) -> ImpedanceGains:
        """The fixed gains as matrices, ``B* = 2 zeta sqrt(K* M*)``."""
        return ImpedanceGains.from_diagonal(self.K, self.damping_ratio, self.M, self.dim)


class DecodedAction(NamedTuple):
    """One decoded action.

    Attributes:
        trajectory: virtual-trajectory increment in unit coordinates, shape (n,), in [-1, 1].
        gains: the impedance for this policy step (K*, B*, M* as (d, d) matrices).
        values: per-axis diagonals ``{"K": (d,), "damping_ratio": (d,), "M": (d,)}``.
    """

    trajectory: np.ndarray
    gains: ImpedanceGains
    values: Mapping[str, np.ndarray]


@dataclasses.dataclass(frozen=True, eq=False)
class ActionLayout:
    """The ``Box(-1, 1)`` action of an environment: its slices, and how it decodes.

    Args:
        trajectory_dim: n, entries of the virtual-trajectory increment (>= 0).
        bounds: gain bounds (their ``dim`` is the gain dimension d).
        fixed: fixed gains, same d.
        mode: one of :data:`GAINS_MODES`.
        rate_limit: the largest gain change per policy step (None: none), same d;
            :meth:`decode` and :meth:`gain_values` apply it when given the gains in force.

    Raises:
        ValueError: unknown mode, negative ``trajectory_dim`` or an empty action.
        ShapeError: ``bounds.dim != fixed.dim`` (or ``rate_limit.dim``).
    """

    trajectory_dim: int
    bounds: GainBounds
    fixed: FixedGains
    mode: str = "variable_kd"
    rate_limit: GainRateLimit | None = None

    def __post_init__(self) -> None:
        check_gains_mode(self.mode)
        n = self.trajectory_dim
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f"trajectory_dim must be a non-negative integer, got {n!r}")
        object.__setattr__(self, "trajectory_dim", int(n))
        if self.bounds.dim != self.fixed.dim:
            raise ShapeError("fixed gains", (self.bounds.dim,), (self.fixed.dim,))
        if self.rate_limit is not None and self.rate_limit.dim != self.bounds.dim:
            raise ShapeError("gain rate limit", (self.bounds.dim,), (self.rate_limit.dim,))
        if self.size == 0:
            raise ValueError("the action is empty: trajectory_dim is 0 and the gains are fixed")

    @property
    def gain_dim(self) -> int:
        """d, the number of impedance axes."""
        return self.bounds.dim

    @property
    def variable_gains(self) -> tuple[str, ...]:
        """Gain keys decoded from the action, e.g. ``("K", "damping_ratio")`` for ``variable_kd``."""
        return MODE_GAINS[self.mode]

    @cached_property
    def _slice_table(self) -> dict[str, slice]:
        slices = {"trajectory": slice(0, self.trajectory_dim)} if self.trajectory_dim else {}
        start = self.trajectory_dim
        for key in self.variable_gains:
            slices[_SLICE_OF_KEY[key]] = slice(start, start + self.gain_dim)
            start += self.gain_dim
        return slices

    @property
    def slices(self) -> Mapping[str, slice]:
        """Named slices of the action in layout order, only those this mode has (a read-only view)."""
        return MappingProxyType(self._slice_table)

    @property
    def size(self) -> int:
        """Length of the action vector."""
        return self.trajectory_dim + self.gain_dim * len(self.variable_gains)

    def space(self, dtype: type = np.float32) -> gym.spaces.Box:
        """A fresh ``Box(-1, 1, (size,), dtype)``."""
        return gym.spaces.Box(-1.0, 1.0, shape=(self.size,), dtype=dtype)

    def check(self, action: object) -> np.ndarray:
        """``action`` validated and clipped to [-1, 1], as a new float64 array (the input is untouched).

        Raises:
            ShapeError: ``"action must have shape (3,), got (2,)"``.
            NonFiniteError: ``"action must be finite, got NaN or inf"``.
        """
        array = np.array(action, dtype=np.float64)
        if array.shape != (self.size,):
            raise ShapeError("action", (self.size,), array.shape)
        if not np.isfinite(array).all():
            raise NonFiniteError("action")
        return np.clip(array, -1.0, 1.0)

    def gain_values(
        self,
        action: object,
        previous: Mapping[str, np.ndarray] | None = None,
        inertia_scale: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """Per-axis gain values ``{"K", "damping_ratio", "M"}`` (each (d,)) an action decodes to (see :meth:`check`).

        Decoded gains come from the action, the others are copies of the fixed gains. With
        ``previous`` (the gains in force, same keys) and a :attr:`rate_limit`, the decoded gains
        move at most the limit from ``previous``. With ``inertia_scale`` ((d,), > 0: kg, kg·m²), a
        decoded M* is ``ratio * inertia_scale``, the ratio decoded in the ``M`` bounds (and
        rate-limited from ``previous["M"] / inertia_scale``); a fixed M* is taken as it is.
        """
        unit = self.check(action)
        relative = inertia_scale is not None and "M" in self.variable_gains
        if relative:
            scale = np.asarray(inertia_scale, dtype=np.float64)
            if previous is not None:
                previous = {**previous, "M": np.asarray(previous["M"], dtype=np.float64) / scale}
        values = {}
        for key in GAIN_KEYS:
            if key in self.variable_gains:
                values[key] = self.bounds.from_unit(key, unit[self._slice_table[_SLICE_OF_KEY[key]]])
            else:
                values[key] = getattr(self.fixed, key).copy()
        if previous is not None and self.rate_limit is not None and self.variable_gains:
            values = self.rate_limit.apply(previous, values, self.variable_gains, self.bounds)
            if relative and self.rate_limit.M is not None:
                # Strictly from the M* in force: a ratio below the low end (an absolute fixed M*, or the arm's
                # inertia grown since) climbs by the factor, it does not jump to the low end.
                factor = np.exp(self.rate_limit.M)
                values["M"] = np.clip(values["M"], previous["M"] / factor, previous["M"] * factor)
        if relative:
            values["M"] = values["M"] * scale
        return values

    def decode(
        self,
        action: object,
        previous: Mapping[str, np.ndarray] | None = None,
        inertia_scale: np.ndarray | None = None,
    ) -> DecodedAction:
        """Decode an action: the unit trajectory increment and this step's gains (pure; see :meth:`check`).

        ``previous``: the gains in force, for the rate limit; ``inertia_scale``: the reference inertia
        the ``M`` bounds are relative to (see :meth:`gain_values`).
        """
        unit = self.check(action)
        values = self.gain_values(unit, previous, inertia_scale)
        if self.mode == "fixed":
            gains = self.fixed.gains  # immutable, so it is shared
        else:
            gains = ImpedanceGains.from_diagonal(values["K"], values["damping_ratio"], values["M"], self.gain_dim)
        return DecodedAction(unit[: self.trajectory_dim].copy(), gains, MappingProxyType(values))

    def encode(
        self,
        trajectory: np.ndarray | float | None = None,
        K: np.ndarray | float | None = None,
        damping_ratio: np.ndarray | float | None = None,
        M: np.ndarray | float | None = None,
    ) -> np.ndarray:
        """The action that decodes to these values (the inverse of :meth:`decode`), float64, shape (size,).

        ``trajectory`` is in unit coordinates (None gives 0). A variable gain
        left as None takes its fixed value; values outside the bounds saturate.
        Scripted policies use this to command gains in physical units.

        Raises:
            ValueError: a gain is given that this mode does not decode,
                e.g. ``"M is not part of the action in gains mode 'variable_kd'"``.
        """
        given = {"K": K, "damping_ratio": damping_ratio, "M": M}
        action = np.zeros(self.size)
        if trajectory is not None:
            action[: self.trajectory_dim] = np.clip(trajectory, -1.0, 1.0)
        for key, value in given.items():
            if key not in self.variable_gains:
                if value is not None:
                    raise ValueError(f"{key} is not part of the action in gains mode {self.mode!r}")
                continue
            values = getattr(self.fixed, key) if value is None else _per_axis(key, value, self.gain_dim)
            action[self._slice_table[_SLICE_OF_KEY[key]]] = self.bounds.to_unit(key, values)
        return action

    def normalised_gains(self, values: Mapping[str, np.ndarray], inertia_scale: np.ndarray | None = None) -> np.ndarray:
        """Per-axis gain values in unit coordinates of the bounds, ``[K | damping_ratio | M]``, shape (3 d,).

        Every gain is included whatever the mode (for observations); values
        outside the bounds saturate at -1 or 1. With ``inertia_scale`` the M bounds are relative
        (see :meth:`gain_values`): M* is observed as ``M* / inertia_scale`` in them.
        """
        inertia = values["M"] if inertia_scale is None else np.asarray(values["M"]) / inertia_scale
        return np.concatenate([self.bounds.to_unit(key, inertia if key == "M" else values[key]) for key in GAIN_KEYS])
