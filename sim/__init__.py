"""Cloth energies as NVIDIA Warp kernels on the CPU, a torch bridge, and a time stepper.

Importing this package does no work: Warp is initialised on first use.
"""

from ._warp import ensure_init as init_warp
from .cloth import Cloth, dihedral_angles
from .collider import Collider
from .energy import TERMS, GradientHessian, physics_energy, physics_gradient_hessian
from .material import GRAVITY, Material
from .solver import FrameStats, SimulationError, Simulator

__all__ = [
    "GRAVITY",
    "TERMS",
    "Cloth",
    "Collider",
    "FrameStats",
    "GradientHessian",
    "Material",
    "SimulationError",
    "Simulator",
    "dihedral_angles",
    "init_warp",
    "physics_energy",
    "physics_gradient_hessian",
]
