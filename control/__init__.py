"""The seed's impedance law, as pure functions of state, target, gains and model terms."""

from .exceptions import ImpedanceGymError, InvalidGainsError, NonFiniteError, ShapeError
from .gains import ImpedanceGains
from .law import (
    CartesianTarget,
    JointTarget,
    NullSpacePosture,
    cartesian_impedance_acceleration,
    cartesian_impedance_torque,
    joint_impedance_acceleration,
    joint_impedance_torque,
    operational_space_inertia,
    pose_error,
)
from .so3 import orientation_error, so3_exp, so3_log
from .terms import EndEffectorKinematics, ModelTerms

__all__ = [
    "CartesianTarget",
    "EndEffectorKinematics",
    "ImpedanceGains",
    "ImpedanceGymError",
    "InvalidGainsError",
    "JointTarget",
    "ModelTerms",
    "NonFiniteError",
    "NullSpacePosture",
    "ShapeError",
    "cartesian_impedance_acceleration",
    "cartesian_impedance_torque",
    "joint_impedance_acceleration",
    "joint_impedance_torque",
    "operational_space_inertia",
    "orientation_error",
    "pose_error",
    "so3_exp",
    "so3_log",
]
