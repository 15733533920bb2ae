"""Sewing patterns: categories and design parameters, panel meshing, pictures."""

from .draw import draw_pattern
from .mesh import PanelMesh, mesh_panel, triangle_angles
from .pattern import CATEGORIES, DESIGN_RANGES, FREE, Panel, Pattern, make_pattern

__all__ = ["CATEGORIES", "DESIGN_RANGES", "FREE", "Panel", "PanelMesh", "Pattern",
           "draw_pattern", "make_pattern", "mesh_panel", "triangle_angles"]
