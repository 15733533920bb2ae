"""Cloth material parameters and presets.

All quantities in SI units. The membrane model is a plane-stress St. Venant-Kirchhoff solid
(Narain et al. 2012; Santesteban et al. 2022, "SNUG"), so the Lame-like constants are derived from
Young's modulus E and Poisson's ratio nu as A = E / (1 - nu^2), mu = A (1 - nu) / 2, lambda = A nu.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

GRAVITY = 9.81
"""Standard gravity [m/s^2], acting along -Y."""


@dataclass(frozen=True)
class Material:
    """Homogeneous cloth material.

    The default values are SNUG's (Santesteban et al. 2022), which the published fitting method uses.
    """

    density: float = 426.0
    """Volumetric density [kg/m^3]."""
    thickness: float = 4.7e-4
    """Sheet thickness h [m]."""
    youngs_modulus: float = 0.7e5
    """Young's modulus E [Pa]."""
    poisson_ratio: float = 0.485
    """Poisson's ratio nu, in [0, 0.5)."""
    bending_multiplier: float = 50.0
    """Scale on the plate bending stiffness A h^3 / 12 (SNUG uses 50)."""
    friction: float = 0.3
    """Coulomb friction coefficient against bodies and the ground."""
    name: str = "snug"
    """Preset name, for records."""

    def __post_init__(self) -> None:
        checks = {
            "density": self.density > 0,
            "thickness": self.thickness > 0,
            "youngs_modulus": self.youngs_modulus > 0,
            "poisson_ratio": 0.0 <= self.poisson_ratio < 0.5,
            "bending_multiplier": self.bending_multiplier >= 0,
            "friction": self.friction >= 0,
        }
        for field, ok in checks.items():
            value = getattr(self, field)
            if not ok or not math.isfinite(value):
                raise ValueError(f"Material.{field}: got {value!r}, which is out of range")

    # --- derived constants -------------------------------------------------------------------
    @property
    def area_density(self) -> float:
        """Mass per unit area rho * h [kg/m^2]."""
        return self.density * self.thickness

    @property
    def plane_stress_modulus(self) -> float:
        """A = E / (1 - nu^2) [Pa]."""
        return self.youngs_modulus / (1.0 - self.poisson_ratio**2)

    @property
    def mu(self) -> float:
        """Shear constant mu = A (1 - nu) / 2 [Pa]."""
        return self.plane_stress_modulus * (1.0 - self.poisson_ratio) / 2.0

    @property
    def lam(self) -> float:
        """Lame-like constant lambda = A nu [Pa]."""
        return self.plane_stress_modulus * self.poisson_ratio

    @property
    def bending_stiffness(self) -> float:
        """kb = A h^3 / 12 * bending_multiplier [N m]."""
        return self.plane_stress_modulus * self.thickness**3 / 12.0 * self.bending_multiplier

    # --- presets -----------------------------------------------------------------------------
    @classmethod
    def snug(cls) -> Material:
        """SNUG's constants: 0.2002 kg/m^2, E = 0.7e5 Pa, nu = 0.485, bending x50."""
        return cls()

    @classmethod
    def cotton(cls) -> Material:
        """A medium-weight woven cotton (about 0.15 kg/m^2), somewhat stiffer than SNUG's."""
        return cls(density=400.0, thickness=3.8e-4, youngs_modulus=1.5e5, poisson_ratio=0.3,
                   bending_multiplier=60.0, friction=0.4, name="cotton")

    @classmethod
    def denim(cls) -> Material:
        """Heavy denim (about 0.41 kg/m^2): stiff in stretch and in bending."""
        return cls(density=540.0, thickness=7.6e-4, youngs_modulus=4.0e5, poisson_ratio=0.25,
                   bending_multiplier=80.0, friction=0.5, name="denim")

    @classmethod
    def silk(cls) -> Material:
        """Light silk (about 0.05 kg/m^2): soft, drapes in fine folds."""
        return cls(density=1300.0, thickness=4.0e-5, youngs_modulus=0.5e5, poisson_ratio=0.35,
                   bending_multiplier=200.0, friction=0.2, name="silk")

    @classmethod
    def preset(cls, name: str) -> Material:
        """A preset by name (:data:`PRESETS`)."""
        if name not in PRESETS:
            raise ValueError(f"material preset {name!r}: expected one of {sorted(PRESETS)}")
        return getattr(cls, name)()


PRESETS = ("snug", "cotton", "denim", "silk")
"""The names of :meth:`Material.preset`'s materials."""
