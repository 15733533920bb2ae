"""The work behind the ``garment`` and ``simulate`` commands."""

from __future__ import annotations

import csv
import json
import math
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

import sim

from .body import body_model, builtin_motion
from .body.motion import blend_between
from .export import BODY_COLOR, GARMENT_COLOR, read_garment_stage, write_garment_stage
from .io import GARMENT_STATES, atomic_path, write_json, write_ply
from .pattern import draw_pattern
from .render import PreviewMesh, contact_sheet, preview, save_png


def garment_command(category: str | None, out: Path, *, seed: int | None = None,
                    spacing: float = 0.02, shape: dict | None = None, usd: Path | None = None,
                    quiet: bool = False, design: dict | None = None,
                    pattern_spec: Path | None = None, write_spec: Path | None = None,
                    panels: int = 2, grade_waist: bool | None = None) -> dict:
    """Design (or read from a JSON specification: ``pattern_spec``, varied by ``seed``), mesh,
    sew and drape one garment on the rest-pose Anny body; write its files.

    ``grade_waist``: whether a specification's skirt or trousers is graded to the body
    (:func:`~warpgarment.pattern.grading.spec_pattern`; None: one drafted elsewhere is)."""
    from .body.measure import measure
    from .garment import drape, waist_drop
    from .pattern.mesh import triangle_angles
    from .synth.factory import check_drape
    from .pattern import make_pattern
    from .pattern.grading import spec_pattern
    from .pattern.spec import read_spec
    from .pattern.spec_write import to_spec

    out = Path(out)
    spec = None
    if pattern_spec is not None:  # read and checked before any work
        spec = read_spec(pattern_spec)
        if seed is not None:
            spec = spec.varied(seed)
    t0 = time.perf_counter()
    body = body_model("anny").body(shape=shape)
    bars: list = []  # made at the first report, so no empty bar shows before work starts
    current = [None]

    def progress(stage, i, n, value):
        if not bars:
            bars.append(tqdm(total=n, desc=stage, unit="step", disable=quiet))
            current[0] = stage
        bar = bars[0]
        if stage != current[0]:  # a new stage: restart the bar
            current[0] = stage
            bar.reset(total=n)
            bar.set_description(stage)
        bar.total = n
        bar.update(1)
        name = "seam_gap" if stage == "sewing" else "motion_10_frames"
        bar.set_postfix({name: f"{value * 1e3:.2f} mm"})

    graded = False
    if spec is not None:
        pattern, graded = spec_pattern(spec, body, grade_waist)
    else:
        if grade_waist:
            raise ValueError("--grade-waist: grades a specification (--pattern-spec)")
        pattern = make_pattern(category, measure(body), seed=seed, panels=panels,
                               **(design or {}))
    garment = drape(pattern, body, spacing=spacing, progress=progress)
    for bar in bars:
        bar.close()
    seconds = time.perf_counter() - t0
    category = pattern.category
    write_ply(out / "garment.ply", garment.rest_positions, garment.faces)
    write_ply(out / "body.ply", body.vertices, body.faces)
    save_png(out / "pattern.png", draw_pattern(garment.pattern))
    meshes = [PreviewMesh(body.vertices, body.faces, BODY_COLOR),
              PreviewMesh(garment.rest_positions, garment.faces, GARMENT_COLOR)]
    views = [preview(meshes, size=420, yaw=yaw, pitch=0.1, title=title)
             for yaw, title in ((0.0, "front"), (1.2, "side"), (math.pi, "back"))]
    save_png(out / "drape.png", np.concatenate(views, axis=1))
    report = {"category": category, "seed": seed, "design": garment.pattern.design,
              "shape": body.shape, "vertices": garment.vertex_count,
              "faces": int(len(garment.faces)), "seconds": seconds,
              "largest_seam_gap": garment.report["largest_seam_gap_before_welding"],
              "largest_penetration": garment.report["largest_penetration"],
              "rest_area_ratio": garment.report["area_ratio"],
              "largest_angle_pattern_deg": garment.report["largest_angle_pattern_deg"],
              "largest_angle_draped_deg": float(triangle_angles(garment.rest_positions,
                                                                garment.faces).max()),
              "drape_check": check_drape(garment, body) or "ok",
              "sewing_iterations": garment.report["sewing_iterations"],
              "settle_motion_last_10_frames_m": garment.report["settle_motion_last_10_frames_m"],
              "waistband_faces": garment.report["waistband_faces"],
              "waist_drop_m": waist_drop(garment, body),
              "panels": len(pattern.panels), "graded": graded,
              "pattern_spec": str(pattern_spec) if pattern_spec is not None else None}
    write_json(out / "garment.json", report)
    if write_spec is not None:
        with atomic_path(Path(write_spec)) as tmp:
            Path(tmp).write_text(json.dumps(to_spec(pattern), indent=1))
    if usd is not None:
        write_garment_stage(usd, garment, body)
    return report


def simulate_command(stage: Path, out: Path, *, motion: str = "walk", frames: int = 120,
                     fps: float = 30.0, ramp: float = 0.5, start: str = "settled",
                     quiet: bool = False) -> dict:
    """Drive a stage's body through a motion and simulate its garment; write an animated stage,
    a contact sheet and a per-frame diagnostics CSV (``out`` is the stage to write). A stage
    whose body records a pose (a fitted image's) starts from that pose and eases from it into
    the motion; ``still`` holds it. ``start``: which of a fitted stage's states the garment
    starts from (:data:`~warpgarment.io.GARMENT_STATES`: at rest, no jump at frame 0; or as
    the image shows it, the garment then moves from it); a stage with a single state
    (``garment --usd``) starts from it."""
    if start not in GARMENT_STATES:
        raise ValueError(f"--start {start!r}: expected one of {', '.join(GARMENT_STATES)}")
    data = read_garment_stage(stage)
    if data["states"] and start not in data["states"]:
        raise ValueError(f"{stage}: no {start!r} state in it (it holds "
                         f"{', '.join(sorted(data['states']))}); pass --start with one of them")
    first = data["states"][start] if data["states"] else data["garment_points"]
    if data["backend"] != "anny":
        raise ValueError(f"{stage}: body backend {data['backend']!r} cannot be re-posed here "
                         "(only 'anny' bodies are built in)")
    from .holding import Holding

    model = body_model("anny")
    moves = builtin_motion(motion)
    poses = moves.poses(fps, frames)
    cloth = sim.Cloth.from_pattern(data["uv"], data["faces"], material=data["material"],
                                   face_uv=data["face_uv"], face_stiffness=data["face_stiffness"])
    start_pose, start_offset = data["pose"], data["offset"]
    rest_body = model.body(shape=data["shape"], pose=start_pose)
    if not np.allclose(rest_body.vertices + start_offset, data["body_points"], atol=1e-4):
        raise ValueError(f"{stage}: its body does not match the Anny body of the recorded shape"
                         " and pose")
    collider = rest_body.collider(query_radius=0.05)
    collider.update(rest_body.vertices + start_offset)
    s = sim.Simulator(cloth, first, collider, dt=1.0 / fps)
    holding = Holding(moves.holds, rest_body.parts, fps)  # the hands of hold_out take the cloth
    ramp_frames = max(1, int(round(ramp * fps)))
    garment_frames, body_frames = [s.x.numpy().copy()], [rest_body.vertices + start_offset]
    rows = []
    t0 = time.perf_counter()
    for k in tqdm(range(frames), desc=f"simulating {motion}", unit="frame", disable=quiet):
        pose, offset = poses[k]
        if motion == "still":
            pose = start_pose
        body = model.body(shape=data["shape"],
                          pose=blend_between(start_pose, pose, (k + 1) / ramp_frames))
        verts = body.vertices + start_offset + offset * min(1.0, (k + 1) / ramp_frames)
        s, stats = holding.step(s, k, verts)
        garment_frames.append(s.x.numpy().copy())
        body_frames.append(verts)
        rows.append({"frame": stats.frame, "substeps": stats.substeps,
                     "max_penetration_m": stats.max_penetration, "max_speed_m_s": stats.max_speed,
                     "fraction_inside": stats.fraction_inside,
                     **{f"energy_{k2}_J": v for k2, v in stats.energies.items()}})
    seconds = time.perf_counter() - t0
    out = Path(out)
    _write_anim_stage(out, data, np.stack(garment_frames), np.stack(body_frames), fps)
    with atomic_path(out.with_suffix(".csv")) as tmp:
        with open(tmp, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    lo = np.minimum(np.stack(garment_frames).min((0, 1)), np.stack(body_frames).min((0, 1)))
    hi = np.maximum(np.stack(garment_frames).max((0, 1)), np.stack(body_frames).max((0, 1)))
    shots = [preview([PreviewMesh(body_frames[k], data["body_faces"], BODY_COLOR),
                     PreviewMesh(garment_frames[k], data["faces"], GARMENT_COLOR)], size=300,
                    yaw=0.5, pitch=0.1, bounds=(lo, hi), title=f"frame {k}")
             for k in np.linspace(0, frames, 8).astype(int)]
    save_png(out.with_suffix(".png"), contact_sheet(shots, columns=4))
    report = {"motion": motion, "frames": frames, "fps": fps, "seconds": seconds,
              "start": start if data["states"] else None,
              "vertices": cloth.vertex_count,
              "max_penetration_m": max(r["max_penetration_m"] for r in rows),
              "min_fraction_outside": 1.0 - max(r["fraction_inside"] for r in rows),
              "max_speed_m_s": max(r["max_speed_m_s"] for r in rows)}
    write_json(out.with_suffix(".json"), report)
    return report


def _write_anim_stage(path, data, garment_frames, body_frames, fps):
    import json

    import usd_export

    from .export import material_attributes

    usd_export.write_stage(path, [usd_export.MeshAsset(
        name="garment", points=garment_frames, faces=data["faces"], uv=data["uv"],
        rest_points=data["rest_points"], pattern=data["uv"], panel_ids=data["panel_ids"],
        panel_names=data["panel_names"], display_color=GARMENT_COLOR,
        material=material_attributes(data["material"]),
        attributes={"category": data["category"], "face_uv": data["face_uv"].reshape(-1)})],
        fps=fps, body=usd_export.MeshAsset(
            name="body", points=body_frames, faces=data["body_faces"], display_color=BODY_COLOR,
            attributes={"backend": data["backend"],
                        "shape": json.dumps(data["shape"], sort_keys=True)}))
