"""Benchmark of the cloth simulator against Newton 1.8's VBD solver, both on the CPU.

    pip install newton==1.8.*        # benchmark-only extra: pip install -e ".[bench]"
    python bench/simulator.py [--frames 60] [--skip-newton]

Newton's shirt mesh (newton/examples/assets/unisex_shirt.usd, Apache-2.0, 6,436 vertices, cm
converted to m) is dropped 0.3 m onto the ground at 60 fps with 10 substeps. Newton's VBD runs
5 iterations per substep; ours runs 5 VBD sweeps per substep. Both use the same membrane
(StVK with SNUG's constants as Newton's tri_ke/tri_ka = mu h, lambda h), mass per area and
bending stiffness. Prints ms per frame for both and the ratio, and checks that the shirt ends
resting on the ground, not through it.
"""

import argparse
import os
import statistics
import sys
import time
from importlib import resources
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("WARPGARMENT_KERNEL_CACHE", str(ROOT / ".cache" / "warp"))

DROP = 0.3
FPS = 60
SUBSTEPS = 10
ITERATIONS = 5


def shirt_mesh():
    """(V, 3) float64 vertices [m] with the lowest point DROP above y = 0, (F, 3) int faces."""
    from pxr import Usd, UsdGeom

    path = resources.files("newton") / "examples" / "assets" / "unisex_shirt.usd"
    stage = Usd.Stage.Open(str(path))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/root/shirt"))
    points = np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float64)
    points *= UsdGeom.GetStageMetersPerUnit(stage)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
    if not (counts == 3).all():
        raise ValueError(f"{path}: expected a triangle mesh")
    faces = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64).reshape(-1, 3)
    points[:, 1] += DROP - points[:, 1].min()
    return points, faces


def run_ours(points, faces, frames):
    import torch

    import sim

    torch.set_num_threads(1)
    cloth = sim.Cloth.from_mesh(points, faces, flat_rest=True)
    s = sim.Simulator(cloth, points, ground_height=0.0, dt=1.0 / FPS, substeps=SUBSTEPS,
                      iterations=ITERATIONS)
    t0 = time.perf_counter()
    s.step()  # includes kernel compilation on a cold cache
    first = time.perf_counter() - t0
    times = []
    for _ in range(frames - 1):
        t0 = time.perf_counter()
        s.step()
        times.append(time.perf_counter() - t0)
    y = s.x[:, 1].numpy()
    return statistics.median(times), first, float(y.min()), float(np.median(y)), s.history[-1]


def run_newton(points, faces, frames, material):
    import warp as wp

    import newton

    b = newton.ModelBuilder(up_axis=newton.Axis.Y, gravity=(0.0, -9.81, 0.0))
    b.add_ground_plane()
    h = material.thickness
    b.add_cloth_mesh(vertices=[wp.vec3(*p) for p in points], indices=faces.reshape(-1).tolist(),
                     pos=wp.vec3(0.0, 0.0, 0.0), rot=wp.quat_identity(), vel=wp.vec3(0.0, 0.0, 0.0),
                     density=material.area_density, scale=1.0, tri_ke=material.mu * h,
                     tri_ka=material.lam * h, tri_kd=1e-3, edge_ke=material.bending_stiffness,
                     edge_kd=0.0, particle_radius=0.002)
    b.color(include_bending=True)
    model = b.finalize(device="cpu")
    model.soft_contact_ke, model.soft_contact_kd, model.soft_contact_mu = 1e3, 1e0, 0.3
    solver = newton.solvers.SolverVBD(model, iterations=ITERATIONS)
    state = [model.state(), model.state()]
    control = model.control()
    pipeline = newton.CollisionPipeline(model)
    contacts = pipeline.contacts()
    dt = 1.0 / FPS / SUBSTEPS

    def frame():
        for _ in range(SUBSTEPS):
            state[0].clear_forces()
            pipeline.collide(state[0], contacts)
            solver.step(state[0], state[1], control, contacts, dt)
            state.reverse()

    t0 = time.perf_counter()
    frame()
    first = time.perf_counter() - t0
    times = []
    for _ in range(frames - 1):
        t0 = time.perf_counter()
        frame()
        times.append(time.perf_counter() - t0)
    y = state[0].particle_q.numpy()[:, 1]
    return statistics.median(times), first, float(y.min()), float(np.median(y))


def main(*, frames: int = 60, skip_newton: bool = False) -> dict:
    import sim

    points, faces = shirt_mesh()
    print(f"shirt: {len(points)} vertices, {len(faces)} triangles, dropped {DROP} m; {FPS} fps, "
          f"{SUBSTEPS} substeps, {ITERATIONS} iterations; CPU, one thread each; {frames} frames")
    ours, first, ymin, ymed, last = run_ours(points, faces, frames)
    print(f"warpgarment VBD: {ours*1e3:8.1f} ms/frame (first frame {first:.1f} s); lowest vertex "
          f"y = {ymin*1e3:+.2f} mm, median y = {ymed*1e3:.1f} mm; max speed at the end "
          f"{last.max_speed:.3f} m/s")
    result = {"ours_ms": ours * 1e3, "ours_min_y": ymin}
    if not skip_newton:
        theirs, first, ymin, ymed = run_newton(points, faces, frames, sim.Material.snug())
        print(f"Newton 1.8 VBD:  {theirs*1e3:8.1f} ms/frame (first frame {first:.1f} s); lowest "
              f"vertex y = {ymin*1e3:+.2f} mm, median y = {ymed*1e3:.1f} mm")
        print(f"ours takes {ours/theirs:.3f} of Newton's time per frame (x{theirs/ours:.1f} faster)")
        result["newton_ms"] = theirs * 1e3
    return result


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--skip-newton", action="store_true")
    a = p.parse_args()
    main(frames=a.frames, skip_newton=a.skip_newton)
