"""Sewing patterns: categories and design parameters, the JSON specification of the public
datasets (and the frames its generators draft in), grading a specification to a body, panel
meshing, pictures."""

from .designs import DESIGN_RANGES
from .draw import draw_pattern
from .mesh import PanelMesh, mesh_panel, triangle_angles
from .pattern import CATEGORIES, FREE, GORES, WAISTED, Panel, Pattern, Stitch, make_pattern
from .spec import PatternSpec, SpecError, read_spec
from .spec_write import to_spec

__all__ = ["CATEGORIES", "DESIGN_RANGES", "FREE", "GORES", "WAISTED", "Panel", "PanelMesh",
           "Pattern", "PatternSpec", "SpecError", "Stitch", "draw_pattern", "make_pattern",
           "mesh_panel", "read_spec", "to_spec", "triangle_angles"]
