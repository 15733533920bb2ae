"""The built-in physics demo: a cloth square dropped onto a sphere, simulated, and exported.

Writes ``drape.ply`` (final cloth), ``drape.usda`` (animated cloth and the sphere as a collision
body), ``drape.png`` (a contact sheet of frames) and ``drape.json`` (energies and diagnostics).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

import sim
import usd_export

from .io import write_json, write_ply
from .render import PreviewMesh, contact_sheet, preview, save_png


def grid(n: int, size: float):
    """An n x n vertex square in the XZ plane, faces facing +Y: (V, 3), (F, 3)."""
    u, v = np.meshgrid(np.linspace(-size / 2, size / 2, n), np.linspace(-size / 2, size / 2, n),
                       indexing="ij")
    verts = np.stack([u.ravel(), np.zeros(n * n), v.ravel()], 1)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    faces = np.concatenate([np.stack([a, a + 1, a + n], 1), np.stack([a + 1, a + n + 1, a + n], 1)])
    return verts, faces


def icosphere(radius: float, subdivisions: int = 3):
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(s.vertices), np.asarray(s.faces)


def run_demo(out: Path, *, frames: int = 90, resolution: int = 31, material: str = "snug",
             fps: float = 60.0, quiet: bool = False) -> dict:
    """Drop a 0.8 m cloth square from 0.3 m above a 0.25 m sphere and let it settle."""
    out = Path(out)
    cloth_v, cloth_f = grid(resolution, 0.8)
    cloth_v[:, 1] = 0.55
    body_v, body_f = icosphere(0.25)
    cloth = sim.Cloth.from_mesh(cloth_v, cloth_f, material=sim.Material.preset(material))
    collider = sim.Collider.from_mesh(body_v, body_f)
    s = sim.Simulator(cloth, cloth_v, collider, ground_height=-0.25, dt=1.0 / fps)
    frames_x = [s.x.numpy().copy()]
    t0 = time.perf_counter()
    for _ in tqdm(range(frames), desc="simulating", unit="frame", disable=quiet):
        s.step()
        frames_x.append(s.x.numpy().copy())
    seconds = time.perf_counter() - t0
    last = s.history[-1]
    write_ply(out / "drape.ply", frames_x[-1], cloth_f)
    m = cloth.material
    usd_export.write_stage(
        out / "drape.usda",
        [usd_export.MeshAsset(name="cloth", points=np.stack(frames_x), faces=cloth_f,
                              rest_points=cloth_v, display_color=(0.25, 0.45, 0.8),
                              material={"density": m.density, "thickness": m.thickness,
                                        "youngs_modulus": m.youngs_modulus,
                                        "poisson_ratio": m.poisson_ratio,
                                        "bending_multiplier": m.bending_multiplier})],
        fps=fps, body=usd_export.MeshAsset(name="sphere", points=body_v, faces=body_f))
    lo = np.minimum(np.min([f.min(0) for f in frames_x], 0), body_v.min(0))
    hi = np.maximum(np.max([f.max(0) for f in frames_x], 0), body_v.max(0))
    shots = [preview([PreviewMesh(body_v, body_f, (0.85, 0.75, 0.65)),
                     PreviewMesh(frames_x[k], cloth_f, (0.25, 0.45, 0.8))], size=320,
                    bounds=(lo, hi), title=f"frame {k}")
             for k in np.linspace(0, frames, 8).astype(int)]
    save_png(out / "drape.png", contact_sheet(shots, columns=4))
    report = {"frames": frames, "fps": fps, "seconds": seconds,
              "ms_per_frame": 1e3 * seconds / frames, "vertices": cloth.vertex_count,
              "energies": last.energies, "max_penetration": last.max_penetration,
              "max_speed": last.max_speed}
    write_json(out / "drape.json", report)
    return report
