"""The built-in demos.

:func:`run_demo` (``warpgarment demo``): the whole method on a scene made here. The data factory
dresses a posed Anny body in a simulated garment and renders its normal map and mask; the normals
are corrupted as an estimator's would be (:func:`corrupt_normals`); the garment is recovered from
the image alone (D, ISP, both fitting stages, settling) and then simulated on a walk. ``demo.json``
reports CD and IoU against the scene's own ground truth.

:func:`run_drape_demo` (``warpgarment drape-demo``): the physics alone, a cloth square dropped
onto a sphere, simulated, and exported: ``drape.ply`` (final cloth), ``drape.usda`` (animated
cloth and the sphere as a collision body), ``drape.png`` (a contact sheet of frames) and
``drape.json`` (energies and diagnostics).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

import sim
import usd_export

from .io import atomic_folder, write_json, write_ply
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


def run_drape_demo(out: Path, *, frames: int = 90, resolution: int = 31, material: str = "snug",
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


DEMO_CATEGORY = "skirt"
"""The demo's garment: a loose skirt, as the issue asks."""
DEMO_SEEDS = {"skirt": 13, "shirt": 7}
"""The factory seed of each category's demo scene (training uses 0, ``warpgarment eval`` by
default 1): skirt 13 is a loose one (flare 0.95 of the range, hem 52 cm below the waist)."""


def _demo_picture(scene: dict, fit_dir: Path, last: str) -> np.ndarray:
    """Input normals (estimated), the true normals, and the fit's overlays after stage B and
    settled, cropped to the garment and titled, side by side."""
    import cv2

    def rgb(path):
        return cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)

    mask = cv2.imread(str(scene["mask"]), cv2.IMREAD_GRAYSCALE) > 0
    ys, xs = np.nonzero(mask)
    pad = max(8, int(0.15 * max(np.ptp(ys), np.ptp(xs))))
    y0, y1 = max(ys.min() - pad, 0), min(ys.max() + pad + 1, mask.shape[0])
    x0, x1 = max(xs.min() - pad, 0), min(xs.max() + pad + 1, mask.shape[1])
    tiles = []
    for path, title in ((scene["normal"], "input (estimated normals)"),
                        (scene["truth"].parent / "normal.png", "truth"),
                        (fit_dir / "overlay_vertex.png", "fit (stages A+B)"),
                        (fit_dir / f"overlay_{last}.png", "fit, settled")):
        img = rgb(path)
        k = img.shape[0] // mask.shape[0]  # overlays are drawn at a multiple of the input size
        img = img[y0 * k:y1 * k, x0 * k:x1 * k]
        img = cv2.resize(img, (int(320 * img.shape[1] / img.shape[0]), 320),
                         interpolation=cv2.INTER_NEAREST)
        img = np.ascontiguousarray(img)
        img[:22] = 30
        cv2.putText(img, title, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1,
                    cv2.LINE_AA)
        tiles.append(img)
    return np.concatenate(tiles, axis=1)


def make_scene(folder, *, category: str = DEMO_CATEGORY, seed: int | None = None,
               quiet: bool = True) -> dict:
    """The demo's scene in ``folder``: ``scene/`` (the factory's one sample: the true garment,
    body, normal map and mask; garment ``seed`` of the factory, default :data:`DEMO_SEEDS`) and
    ``input/`` (what the fitter
    reads: the normal map corrupted as an estimator's would be, the true mask, ``body.json``).
    Returns the paths: ``normal``, ``mask``, ``body``, ``truth`` (the sample's ``sample.npz``),
    ``scene`` (its id)."""
    import shutil

    import cv2

    from .render import encode_normals
    from .synth import SynthConfig, synthesize
    from .synth.corrupt import corrupt_normals
    from .synth.sample import read_sample

    folder = Path(folder)
    seed = DEMO_SEEDS.get(category, 7) if seed is None else seed
    config = SynthConfig(category=category, count=1, seed=seed, samples_per_garment=1)
    synthesize(config, folder / "scene", quiet=quiet)
    (sid,) = [p.name for p in (folder / "scene").iterdir() if (p / "sample.npz").is_file()]
    sample = folder / "scene" / sid
    s = read_sample(sample)
    normals, mask = corrupt_normals(s["normals"], s["mask"], np.random.default_rng(seed),
                                    boundary=False)
    inp = folder / "input"
    inp.mkdir(parents=True, exist_ok=True)
    save_png(inp / "normal.png", encode_normals(normals, mask))
    cv2.imwrite(str(inp / "mask.png"), mask.astype(np.uint8) * 255)
    shutil.copy(sample / "body.json", inp / "body.json")
    return {"normal": inp / "normal.png", "mask": inp / "mask.png", "body": inp / "body.json",
            "truth": sample / "sample.npz", "scene": sid}


def run_demo(out: Path, *, category: str = DEMO_CATEGORY, seed: int | None = None,
             frames: int = 45,
             stage_iterations: int | None = None, quiet: bool = False) -> dict:
    """Make a scene (:func:`make_scene`), recover its garment from the image, simulate it on a
    walk; write everything in ``out``: ``scene/`` and ``input/``, ``fit/`` (everything
    ``warpgarment fit`` writes, with CD and IoU against the truth), ``walk.usdc`` (+ ``.png``,
    ``.csv``, ``.json``: the fitted garment simulated on a walk), ``demo.png`` (the input normal
    map, the true one and the fit's overlay side by side) and ``demo.json``. Written into a
    temporary folder and moved into place at the end. ``stage_iterations`` caps both fitting
    stages (tests). Returns ``demo.json``'s content."""
    from .commands import simulate_command
    from .deform.predict import WEIGHTS_DIR
    from .fit.run import fit_command
    from .fit.settings import FitSettings

    if not (WEIGHTS_DIR / f"{category}.safetensors").is_file():
        raise ValueError(f"--category {category!r}: no shipped deformation model (D) for it yet")
    if int(frames) != frames or frames < 1:
        raise ValueError(f"--frames {frames!r}: expected at least 1")
    seed = DEMO_SEEDS.get(category, 7) if seed is None else seed
    settings = FitSettings.for_category(category, None if stage_iterations is None else {
        "stage_a.iterations": stage_iterations, "stage_b.iterations": stage_iterations})
    t0 = time.perf_counter()
    with atomic_folder(out) as tmp:
        scene = make_scene(tmp, category=category, seed=seed, quiet=quiet)
        t_scene = time.perf_counter()
        report = fit_command(scene["normal"], scene["mask"], scene["body"], category,
                             tmp / "fit", truth=scene["truth"], quiet=quiet, settings=settings)
        t_fit = time.perf_counter()
        walk = simulate_command(tmp / "fit" / "garment.usdc", tmp / "walk.usdc", motion="walk",
                                frames=frames, quiet=quiet)
        t_walk = time.perf_counter()
        last = "settle" if "settle" in report["stages"] else "vertex"
        save_png(tmp / "demo.png", _demo_picture(scene, tmp / "fit", last))
        summary = {
            "category": category, "seed": seed, "scene": scene["scene"],
            "stages": {k: {m: round(v[m], 4) for m in ("cd_x1e3", "iou", "max_penetration_m")
                           if m in v} for k, v in report["stages"].items()},
            "walk": {"frames": walk["frames"], "max_penetration_m": walk["max_penetration_m"],
                     "seconds": round(walk["seconds"], 2)},
            "seconds": {"scene": round(t_scene - t0, 1), "fit": round(t_fit - t_scene, 1),
                        "walk": round(t_walk - t_fit, 1),
                        "total": round(time.perf_counter() - t0, 1)},
        }
        write_json(tmp / "demo.json", summary)
    return summary
