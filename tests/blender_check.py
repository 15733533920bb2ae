"""Run inside Blender's Python (bpy): import a USD stage and report what Blender sees as JSON.

    python blender_check.py STAGE OUT.json
"""

import json
import sys

import bpy  # noqa: F401  (only in a Blender Python)


def main(stage: str, out: str) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=stage, set_frame_range=True)
    scene = bpy.context.scene
    meshes = {}
    for obj in scene.objects:
        if obj.type == "MESH":
            mesh = obj.data
            meshes[obj.name] = {"vertices": len(mesh.vertices), "faces": len(mesh.polygons),
                                "uv_layers": [uv.name for uv in mesh.uv_layers],
                                "modifiers": [m.type for m in obj.modifiers]}
    with open(out, "w") as fh:
        json.dump({"frame_start": scene.frame_start, "frame_end": scene.frame_end,
                   "fps": scene.render.fps, "meshes": meshes}, fh)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
