"""Shared pieces of the task files: argument range checks, reward-weight validation and penalty shapes.

Every task validates its keyword arguments with these checks (one message format per kind of check)
and builds its bounded penalties from :func:`capped_excess` and :func:`band_distance`, so that a task
file states *which* range and *which* cap, not how to check or clip. Errors are
:class:`~impedance_gym.control.exceptions.InvalidTaskArgumentError` (a ``ValueError``);
reward weights raise its subclass :class:`~impedance_gym.control.exceptions.InvalidRewardWeightError`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..control.exceptions import InvalidRewardWeightError, InvalidTaskArgumentError


def _number(name: str, value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {value!r}") from None


def in_range(name: str, value: Any, low: float, high: float, *, low_open: bool = False) -> float:
    """``value`` as a float, checked to lie in ``[low, high]`` (``(low, high]`` with ``low_open``).

    Raises:
        InvalidTaskArgumentError: ``"clearance must be in (0.0, 0.01], got 0.0"`` (NaN fails too).
        TypeError: ``"x must be a number, got 'a'"``.
    """
    number = _number(name, value)
    if not (math.isfinite(number) and (low < number if low_open else low <= number) and number <= high):
        raise InvalidTaskArgumentError(f"{name} must be in {'(' if low_open else '['}{low}, {high}], got {number!r}")
    return number


def positive(name: str, value: Any) -> float:
    """``value`` as a float, checked finite and > 0.

    Raises:
        InvalidTaskArgumentError: ``"wall_stiffness must be positive and finite, got 0.0"``.
    """
    number = _number(name, value)
    if not (math.isfinite(number) and number > 0):
        raise InvalidTaskArgumentError(f"{name} must be positive and finite, got {number!r}")
    return number


def non_negative(name: str, value: Any) -> float:
    """``value`` as a float, checked finite and >= 0.

    Raises:
        InvalidTaskArgumentError: ``"force_limit must be non-negative and finite, got -1.0"``.
    """
    number = _number(name, value)
    if not (math.isfinite(number) and number >= 0):
        raise InvalidTaskArgumentError(f"{name} must be non-negative and finite, got {number!r}")
    return number


def interval(
    name: str, value: Sequence[float], *, within: tuple[float, float] | None = None, positive: bool = False
) -> tuple[float, float]:
    """A ``(low, high)`` pair as floats, checked finite with ``low <= high``, inside ``within`` if given, and
    with ``low > 0`` if ``positive``.

    Raises:
        InvalidTaskArgumentError: ``"force_band must be a (low, high) pair, got 5.0"``,
            ``"... must be a finite (low, high) pair with low <= high, got (15.0, 5.0)"``,
            ``"table_height_range must lie within [-0.1, 0.1], got (0.0, 0.5)"``,
            ``"radius_range must be positive, got (0.0, 0.1)"``.
    """
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise InvalidTaskArgumentError(f"{name} must be a (low, high) pair, got {value!r}")
    low, high = _number(name, value[0]), _number(name, value[1])
    if not (math.isfinite(low) and math.isfinite(high) and low <= high):
        raise InvalidTaskArgumentError(f"{name} must be a finite (low, high) pair with low <= high, got {value!r}")
    if within is not None and not (within[0] <= low and high <= within[1]):
        raise InvalidTaskArgumentError(f"{name} must lie within [{within[0]}, {within[1]}], got {value!r}")
    if positive and low <= 0:
        raise InvalidTaskArgumentError(f"{name} must be positive, got {value!r}")
    return low, high


def reward_weights(**terms: tuple[str, Any]) -> dict[str, float]:
    """The task's reward weights (constructor arguments, Gymnasium MuJoCo v5 style) by term,
    ``term=(argument name, value)``, each checked finite and >= 0: a term's sign is the task's, its weight only
    scales it.

    Returns:
        term -> weight, float, in the order given.

    Raises:
        InvalidRewardWeightError: ``"insertion_reward_weight must be non-negative and finite, got -1.0"``.
        TypeError: ``"insertion_reward_weight must be a number, got 'a'"``.
    """
    out = {}
    for term, (name, value) in terms.items():
        number = _number(name, value)
        if not (math.isfinite(number) and number >= 0):
            raise InvalidRewardWeightError(f"{name} must be non-negative and finite, got {number!r}")
        out[term] = number
    return out


def capped_excess(value: float, limit: float, scale: float = 1.0, cap: float = math.inf) -> float:
    """``min(max(0, value - limit) / scale, cap)``: how far ``value`` exceeds ``limit``, in units of ``scale``,
    at most ``cap`` (>= 0; the bounded shape of every excess-force penalty)."""
    return min(max(0.0, value - limit) / scale, cap)


def band_distance(value: float, low: float, high: float) -> float:
    """The distance of ``value`` outside ``[low, high]`` (0 inside), in ``value``'s units."""
    return max(0.0, low - value) + max(0.0, value - high)


def raised_cosine_fade(time: Any, ramp: float) -> Any:
    """A fade-in, 0 at ``time`` 0 and exactly 1 from ``ramp`` (s) on (``cos(pi) = -1`` in floating point): numpy's
    cos, for floats as for arrays, so a single env and a batched one agree bit for bit."""
    return 0.5 - 0.5 * np.cos(np.pi * np.minimum(time, ramp) / ramp)


def faded_sine(amplitude: Any, phase: Any, freq: float, ramp: float, time: Any) -> Any:
    """``A sin(2 pi f t + phi)`` faded in by :func:`raised_cosine_fade` over ``ramp`` s: a vibration disturbance (N)
    at ``time`` (s) since it began."""
    return raised_cosine_fade(time, ramp) * amplitude * np.sin(2.0 * np.pi * freq * time + phase)
