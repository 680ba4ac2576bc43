"""Small array checks shared by the law and the environments."""

from __future__ import annotations

import numpy as np

from .exceptions import NonFiniteError, ShapeError


def as_array(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    """Return ``value`` as a new float64 array of ``shape``.

    Raises:
        ShapeError: the shape differs.
        NonFiniteError: an entry is NaN or infinite.
    """
    array = np.array(value, dtype=np.float64)  # a copy: callers' arrays are never aliased
    if array.shape != shape:
        raise ShapeError(name, shape, array.shape)
    if not np.isfinite(array).all():
        raise NonFiniteError(name)
    return array


def check_shape(name: str, array: np.ndarray, shape: tuple[int, ...]) -> None:
    """Raise :class:`ShapeError` unless ``array.shape == shape`` (no copy, for hot paths)."""
    if np.shape(array) != shape:
        raise ShapeError(name, shape, np.shape(array))
