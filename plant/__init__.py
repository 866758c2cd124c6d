"""Wheeled mobile robot kinematics (paper eq. 1-3), plain Python, no FMI."""
from .wmr import WmrPlant, axle_point, kinematics, sinc, zoh_step

__all__ = ["WmrPlant", "axle_point", "kinematics", "sinc", "zoh_step"]
