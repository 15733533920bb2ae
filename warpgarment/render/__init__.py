"""Rendering: the Camera, normal maps, masks, depth, face ids, the front two surface layers, body
part and xyz maps, the fitter's visibility set (a Warp triangle rasteriser), and PNG previews.

Normal maps are camera-frame unit normals (x right, y up, z toward the viewer); as PNG they are
``round((n + 1) / 2 * 255)`` RGB with a black background.
"""

from .camera import Camera, reframe
from .preview import PreviewMesh, contact_sheet, preview, save_png
from .raster import Fragments, rasterize, raycast
from .render import (GARMENT_DEPTH_OFFSET, BodyMaps, Render, body_maps, decode_normals,
                     encode_normals, render, vertex_normals, visible_faces)

__all__ = ["GARMENT_DEPTH_OFFSET", "BodyMaps", "Camera", "Fragments", "PreviewMesh", "Render",
           "body_maps", "contact_sheet", "decode_normals", "encode_normals", "preview",
           "rasterize", "raycast", "reframe", "render", "save_png", "vertex_normals",
           "visible_faces"]
