"""Rendering: PNG previews of meshes (flat-shaded, ray cast on a Warp BVH)."""

from .preview import PreviewMesh, contact_sheet, render, save_png

__all__ = ["PreviewMesh", "contact_sheet", "render", "save_png"]
