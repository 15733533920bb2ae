"""Benchmark of the physics loss: sim.physics_energy against a vectorised pure-torch version.

    python bench/physics.py [--repeats 15] [--triangles 20000]

Forward + backward of the total energy for a ~20k-triangle garment around a ~10k-vertex body.
The torch path finds collisions by brute force over body vertices, as the published code does.
Also measures the compute limit: the same arithmetic as the kernels, on registers only (no
gathers, scatters or launches), in a plain Warp kernel on one core.
"""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch
import warp as wp
from common import garment_on_body, median_time, timing_parser

import reference_physics as ref
import sim
from sim.kernels_bend import hinge_kernels
from sim.kernels_strain import triangle_kernels


def torch_path(x, cloth, body_v, body_n, faces, rest, margin, kappa, *, collision=True):
    m = cloth.material
    dm_inv, area = cloth.dm_inv, cloth.rest_area
    hinges = cloth.hinges.long()
    masses = cloth.vertex_mass

    def total(y):
        e = ref.strain(y, faces, dm_inv, area, m.mu, m.lam, m.thickness)
        theta = ref.dihedral(y, hinges)
        e = e + (0.5 * cloth.hinge_stiffness * (theta - cloth.hinge_rest_angle) ** 2).sum()
        e = e + ref.gravity(y, masses)
        if collision:
            e = e + ref.collision_nearest_vertex(y, body_v, body_n, margin, kappa)
        return e

    def run():
        y = x.detach().clone().requires_grad_()
        total(y).backward()
        return y.grad

    return run


def warp_path(x, cloth, collider, margin, kappa, *, step=0.0, cold=False):
    """Forward + backward of sim.physics_energy. ``step``: each call moves every vertex by a fresh
    random offset of this size [m], as an optimiser's iterations do. ``cold``: the body moves
    2 mm and its BVH is refit before each call, as in a simulation with a moving body, so the
    contact queries soon cannot reuse what they learnt."""
    gen = torch.Generator().manual_seed(0)
    rest_body = collider.vertices.clone() if cold else None
    calls = [0]

    def run():
        y = x.detach().clone()
        if step:
            y += step * torch.randn(y.shape, generator=gen, dtype=y.dtype)
        if cold:
            calls[0] += 1
            shift = torch.tensor([0.002 * (calls[0] % 2), 0.0, 0.0], dtype=rest_body.dtype)
            collider.update(rest_body + shift)
        y.requires_grad_()
        sim.physics_energy(y, cloth, collider, margin=margin, collision_stiffness=kappa)[
            "total"].backward()
        return y.grad

    return run


def make_arith_kernels(scalar):
    """The energy kernels' arithmetic (forward, and Warp's adjoint of it) on registers: each
    thread reads one vec3 and builds its element's vertices from it by a few additions, so there
    are no indexed gathers, no scatters of the gradient and no per-element rest data."""
    t, h = triangle_kernels(scalar), hinge_kernels(scalar)
    vec3 = wp.types.vector(3, scalar)
    mat22 = wp.types.matrix((2, 2), scalar)

    @wp.kernel(module="unique")
    def triangle_arith(seed: wp.array(dtype=vec3), mu: scalar, lam: scalar,
                       out_strain: wp.array(dtype=scalar), out_gravity: wp.array(dtype=scalar)):
        i = wp.tid()
        x0 = seed[i]
        x1 = x0 + vec3(scalar(0.01), scalar(0.0), scalar(0.0))
        x2 = x0 + vec3(scalar(0.0), scalar(0.001), scalar(0.01))
        dmi = mat22(scalar(95.0), scalar(-5.0), scalar(0.0), scalar(102.0))
        area = scalar(5.0e-5)
        out_strain[i] = area * scalar(4.7e-4) * t.stvk_density(
            t.deformation_gradient(x0, x1, x2, dmi), mu, lam)
        out_gravity[i] = scalar(1.96) * area / scalar(3.0) * (x0[1] + x1[1] + x2[1])

    @wp.kernel(module="unique")
    def hinge_arith(seed: wp.array(dtype=vec3), out: wp.array(dtype=scalar)):
        i = wp.tid()
        x1 = seed[i]
        x2 = x1 + vec3(scalar(0.01), scalar(0.0), scalar(0.0))
        x0 = x1 + vec3(scalar(0.004), scalar(0.0), scalar(0.01))
        x3 = x1 + vec3(scalar(0.005), scalar(0.002), scalar(-0.01))
        d = h.dihedral_angle(x0, x1, x2, x3) - scalar(0.05)
        out[i] = scalar(0.5) * scalar(3.0e-5) * d * d

    return triangle_arith, hinge_arith


def compute_limit(face_count, hinge_count, scalar, repeats, *, two_threads=False):
    """Seconds, on one core, for forward + adjoint of the triangle and hinge arithmetic of a mesh
    with these counts, without memory traffic or launch bookkeeping (the compute limit); with
    ``two_threads``, the same work split in halves run at once on both cores."""
    triangle_arith, hinge_arith = make_arith_kernels(scalar)
    rng = np.random.default_rng(0)
    n = max(face_count, hinge_count)
    np_dtype = np.float32 if scalar == wp.float32 else np.float64
    seed = wp.array(rng.normal(scale=0.1, size=(n, 3)).astype(np_dtype), dtype=triangle_arith.adj.args[0].type.dtype)
    adj_seed = wp.zeros_like(seed)
    outs = [wp.zeros(n, dtype=scalar) for _ in range(3)]
    ones = [wp.ones(n, dtype=scalar) for _ in range(3)]
    mu, lam = scalar(23569.0), scalar(44392.0)

    def fwd_bwd(lo=0, hi_f=face_count, hi_h=hinge_count):
        # a launch over [lo, hi) is a launch on views of the arrays
        def part(a, n):
            return a[lo:n] if lo or n != a.shape[0] else a
        sf, sh = part(seed, hi_f), part(seed, hi_h)
        af, ah = part(adj_seed, hi_f), part(adj_seed, hi_h)
        of = [part(o, hi_f) for o in outs[:2]]
        oh = [part(outs[2], hi_h)]
        gf = [part(o, hi_f) for o in ones[:2]]
        gh = [part(ones[2], hi_h)]
        wp.launch(triangle_arith, hi_f - lo, inputs=[sf, mu, lam], outputs=of, device="cpu")
        wp.launch(hinge_arith, hi_h - lo, inputs=[sh], outputs=oh, device="cpu")
        wp.launch(triangle_arith, hi_f - lo, inputs=[sf, mu, lam], outputs=of,
                  adj_inputs=[af, None, None], adj_outputs=gf, adjoint=True, device="cpu")
        wp.launch(hinge_arith, hi_h - lo, inputs=[sh], outputs=oh, adj_inputs=[ah],
                  adj_outputs=gh, adjoint=True, device="cpu")

    if two_threads:
        pool = ThreadPoolExecutor(max_workers=1)

        def both():
            future = pool.submit(fwd_bwd, 0, face_count // 2, hinge_count // 2)
            fwd_bwd(0, face_count - face_count // 2, hinge_count - hinge_count // 2)
            future.result()

        return median_time(both, repeats=repeats)
    return median_time(fwd_bwd, repeats=repeats)


def main(*, repeats: int = 15, triangles: int = 20000, threads: int = 2) -> dict:
    torch.set_num_threads(threads)
    sim.init_warp()
    body_v, body_f, rest, faces, x0 = garment_on_body(triangles)
    margin, kappa = 2e-3, 2500.0
    cloth = sim.Cloth.from_mesh(rest, faces)
    collider = sim.Collider.from_mesh(body_v, body_f)
    body_n = collider.vertex_normals().float()
    bv = torch.tensor(body_v, dtype=torch.float32)
    x = torch.tensor(x0, dtype=torch.float32)
    print(f"garment: {cloth.vertex_count} vertices, {cloth.face_count} triangles, "
          f"{cloth.hinge_count} hinges; body: {collider.vertex_count} vertices, "
          f"{collider.face_count} faces; float32; torch threads {threads}; "
          f"Warp: one launch per thread, two threads")
    ours = warp_path(x, cloth, collider, margin, kappa, step=1e-4)
    moving = sim.Collider.from_mesh(body_v, body_f)
    ours_cold = warp_path(x, cloth, moving, margin, kappa, cold=True)
    ours_nc = warp_path(x, cloth, None, margin, kappa)
    theirs = torch_path(x, cloth, bv, body_n, faces, rest, margin, kappa)
    theirs_nc = torch_path(x, cloth, bv, body_n, faces, rest, margin, kappa, collision=False)
    # same answers for the terms both compute (collision differs by design: exact distance vs
    # nearest body vertex)
    g_ours, g_theirs = ours_nc(), theirs_nc()
    rel = float((g_ours - g_theirs).norm() / g_theirs.norm())
    contacts = int((sim.physics_gradient_hessian(x, cloth, collider, margin=margin).distance
                    < margin).sum())

    t = {}
    t["warp_total"] = median_time(ours, repeats=repeats)
    t["warp_total_cold"] = median_time(ours_cold, repeats=repeats)
    t["torch_total"] = median_time(theirs, repeats=max(3, repeats // 3), warmup=1)
    t["warp_no_collision"] = median_time(ours_nc, repeats=repeats)
    t["torch_no_collision"] = median_time(theirs_nc, repeats=repeats)
    t["limit_one_core"] = compute_limit(cloth.face_count, cloth.hinge_count, wp.float32, repeats)
    t["limit_two_cores"] = compute_limit(cloth.face_count, cloth.hinge_count, wp.float32, repeats,
                                         two_threads=True)

    print(f"contacts within margin: {contacts} vertices; "
          f"strain+bend+gravity gradient, warp vs torch: relative difference {rel:.1e}")
    print(f"total (fwd+bwd), x moving 0.1 mm a call: warp {t['warp_total']*1e3:8.2f} ms   "
          f"torch {t['torch_total']*1e3:9.2f} ms   speed-up x{t['torch_total']/t['warp_total']:.1f}")
    print(f"total (fwd+bwd), body moving, refit:     warp {t['warp_total_cold']*1e3:8.2f} ms   "
          f"torch {t['torch_total']*1e3:9.2f} ms   "
          f"speed-up x{t['torch_total']/t['warp_total_cold']:.1f}")
    print(f"strain+bend+gravity (fwd+bwd):           warp {t['warp_no_collision']*1e3:8.2f} ms   "
          f"torch {t['torch_no_collision']*1e3:9.2f} ms   "
          f"speed-up x{t['torch_no_collision']/t['warp_no_collision']:.1f}")
    print(f"compute limit for strain+bend+gravity arithmetic (registers only, fwd+adjoint): "
          f"{t['limit_one_core']*1e3:.2f} ms on one core, {t['limit_two_cores']*1e3:.2f} ms on two; "
          f"warp takes x{t['warp_no_collision']/t['limit_one_core']:.2f} the one-core and "
          f"x{t['warp_no_collision']/t['limit_two_cores']:.2f} the two-core limit")
    return t


if __name__ == "__main__":
    p = timing_parser(__doc__)
    p.add_argument("--triangles", type=int, default=20000)
    p.add_argument("--threads", type=int, default=2)
    main(**vars(p.parse_args()))
