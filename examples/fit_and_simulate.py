"""Recover a garment from one image, then animate it: the whole method in one script.

    python examples/fit_and_simulate.py --out out/example

1. The input: a normal map, a garment mask and ``body.json`` (body shape, pose, camera). Without
   ``--input DIR``, the demo's scene is made first (a simulated loose skirt on a posed Anny body,
   rendered, its normals corrupted as an estimator's would be).
2. The fit: D's prediction, fine-tuning D (stage A), refining the vertices (stage B), and
   settling with the simulator: the garment as the image shows it, and at rest.
3. The animation: ``sim.Simulator`` on the settled garment (its rest state is the recovered
   pattern, re-flattened from the fit), the body easing from the image's pose into a walk.
4. The outputs: ``fitted.usdc`` (the fitted garment, its settled state and its body,
   simulation-ready),
   ``walk.usdc`` (the animation: open it in Blender or usdview) and ``walk.png`` (a preview).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import sim
from warpgarment.body import body_model
from warpgarment.body.motion import blend_between, builtin_motion
from warpgarment.deform import DeformationModel
from warpgarment.demo import DEMO_CATEGORY, make_scene
from warpgarment.export import write_garment_stage
from warpgarment.fit import FitSettings, fit
from warpgarment.fit.observation import read_observation
from warpgarment.render import PreviewMesh, contact_sheet, preview, save_png


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="out/example")
    p.add_argument("--input", default=None,
                   help="a folder holding normal.png, mask.png and body.json "
                        "(default: make the demo's scene in OUT)")
    p.add_argument("--category", default=DEMO_CATEGORY)
    p.add_argument("--frames", type=int, default=60, help="frames of the walk, 30 per second")
    p.add_argument("--iterations", type=int, default=None,
                   help="cap on each fitting stage's iterations (default: the full schedule)")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    # 1. the input
    if args.input is None:
        files = make_scene(out, category=args.category)
    else:
        files = {name: Path(args.input) / f"{name}{ext}"
                 for name, ext in (("normal", ".png"), ("mask", ".png"), ("body", ".json"))}
    obs = read_observation(files["normal"], files["mask"], files["body"])
    spec = json.loads(Path(files["body"]).read_text())

    # 2. the fit
    caps = {} if args.iterations is None else {"stage_a.iterations": args.iterations,
                                                "stage_b.iterations": args.iterations}
    result = fit(obs, DeformationModel.load(args.category),
                 FitSettings.for_category(args.category, caps))
    garment = result.settled  # at rest on the still body: the walk starts without a jump
    pose = {j: np.asarray(r, float) for j, r in spec["pose"].items()}
    offset = np.asarray(spec.get("offset", (0.0, 0.0, 0.0)), float)
    # the stage holds the garment as the image shows it, and at rest (its "settled" variant)
    write_garment_stage(out / "fitted.usdc", result.garment, obs.body, skinned=False, pose=pose,
                        offset=offset, states={"settled": garment.positions})

    # 3. the animation: the body eases from the image's pose into a walk over half a second
    anny = body_model("anny")
    fps = 30.0
    walk = builtin_motion("walk").poses(fps, args.frames)
    ramp = int(fps / 2)
    collider = obs.body.collider(query_radius=0.05)
    simulator = sim.Simulator(garment.cloth(), garment.positions, collider, dt=1.0 / fps)
    garment_frames, body_frames = [garment.positions], [np.asarray(obs.body.vertices)]
    for k, (walk_pose, walk_offset) in enumerate(walk):
        w = min(1.0, (k + 1) / ramp)
        body = anny.body(shape=obs.body.shape, pose=blend_between(pose, walk_pose, w))
        verts = body.vertices + offset + walk_offset * w
        simulator.step(collider_vertices=verts)
        garment_frames.append(simulator.x.numpy().copy())
        body_frames.append(verts)

    # 4. the outputs
    write_garment_stage(out / "walk.usdc", garment, obs.body, skinned=False,
                        garment_frames=np.stack(garment_frames),
                        body_frames=np.stack(body_frames), fps=fps)
    shots = [preview([PreviewMesh(body_frames[k], obs.body.faces, (0.85, 0.75, 0.65)),
                      PreviewMesh(garment_frames[k], garment.faces, (0.25, 0.45, 0.8))],
                     size=240, yaw=0.5, pitch=0.1, title=f"frame {k}")
             for k in np.linspace(0, args.frames, 4).astype(int)]
    save_png(out / "walk.png", contact_sheet(shots, columns=4))
    settled = result.stages["settle"].losses[0]
    summary = {"vertices": garment.vertex_count, "frames": args.frames,
               "fit_seconds": result.seconds["total"], "settle_frames": settled["frames"],
               "settle_last_frame_move_m": settled["last_frame_move_m"],
               "walk_max_penetration_m": float(simulator.penetration().max())}
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
