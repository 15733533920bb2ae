"""Optional: a written stage opens in Blender as it should.

Needs a Python with Blender's ``bpy`` (5.0.1 from PyPI runs headless but needs numpy<2, so it
lives in its own virtual environment), given by ``$WARPGARMENT_BLENDER_PYTHON``; skipped
otherwise. Set-up:

    python3 -m venv .venv-blender && .venv-blender/bin/pip install "numpy<2" bpy==5.0.1
    WARPGARMENT_BLENDER_PYTHON=.venv-blender/bin/python .venv/bin/python -m pytest tests/test_blender.py
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh
from conftest import grid_mesh

import usd_export

BLENDER_PYTHON = os.environ.get("WARPGARMENT_BLENDER_PYTHON")


@pytest.mark.skipif(not BLENDER_PYTHON, reason="set WARPGARMENT_BLENDER_PYTHON to a Python "
                    "with bpy to run the Blender import check")
def test_stage_imports_in_blender(tmp_path):
    pos, faces = grid_mesh(6, 0.4)
    frames = np.stack([pos + [0, -0.02 * t, 0] for t in range(5)]).astype(np.float32)
    garment = usd_export.MeshAsset(name="garment", points=frames, faces=faces,
                                   uv=pos[:, [0, 2]] / 0.4, rest_points=pos)
    s = trimesh.creation.icosphere(2, radius=0.15)
    body = usd_export.MeshAsset(name="body", points=np.asarray(s.vertices, np.float32),
                                faces=np.asarray(s.faces))
    stage = usd_export.write_stage(tmp_path / "stage.usdc", [garment], fps=24, start_frame=1,
                                   body=body)
    out = tmp_path / "blender.json"
    script = Path(__file__).with_name("blender_check.py")
    subprocess.run([BLENDER_PYTHON, str(script), str(stage), str(out)], check=True, timeout=300)
    seen = json.loads(out.read_text())
    g = seen["meshes"]["garment"]
    assert (g["vertices"], g["faces"]) == (len(pos), len(faces))
    assert "st" in g["uv_layers"]
    assert "MESH_SEQUENCE_CACHE" in g["modifiers"]  # the time-sampled points
    assert (seen["frame_start"], seen["frame_end"], seen["fps"]) == (1, 5, 24)
    assert seen["meshes"]["body"]["vertices"] == len(s.vertices)
