"""The MLP inverse kinematics y_d -> theta (the CLI's `ik train` models)."""

from ._purkinje import MLP

__all__ = ["MLP"]
