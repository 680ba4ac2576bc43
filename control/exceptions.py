"""Typed errors raised for bad input (messages are asserted by the tests)."""


class ImpedanceGymError(Exception):
    """Base class of every error impedance_gym raises on purpose."""


class ShapeError(ImpedanceGymError, ValueError):
    """An array has the wrong shape."""

    def __init__(self, name: str, expected: object, got: object) -> None:
        self.name, self.expected, self.got = name, expected, got
        super().__init__(f"{name} must have shape {expected}, got {got}")


class NonFiniteError(ImpedanceGymError, ValueError):
    """An array holds NaN or infinity."""

    def __init__(self, name: str) -> None:
        self.name = name
        super().__init__(f"{name} must be finite, got NaN or inf")


class InvalidGainsError(ImpedanceGymError, ValueError):
    """Impedance gains are not symmetric, not (semi)definite, negative or badly bounded."""


class InvalidTaskArgumentError(ImpedanceGymError, ValueError):
    """A task's keyword argument is out of its range (``impedance_gym.envs.task_terms``)."""


class InvalidRewardWeightError(InvalidTaskArgumentError):
    """A reward weight is negative or not finite."""
