"""The data factory: per garment, a seeded pattern draped to rest on the canonical body, carried by
the simulator onto a sampled body and through a motion, and rendered at several frames.

One garment is one task (:func:`garment_task`): a pure function of the run's settings and the
garment's index that writes its samples' folders and returns their manifest rows. Executors run
tasks in this process, in local worker processes, or on a Ray cluster; the results are gathered
into the same layout either way (:func:`synthesize`).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import ranges
from .sample import sample_files

SAMPLES_PER_GARMENT = 6
ATTEMPTS = 3
"""Patterns tried per garment (each with its own seed) before the garment is recorded rejected."""
MAX_DRAPED_ANGLE = 150.0
"""Largest triangle angle [deg] a kept draped garment may have."""
MAX_PENETRATION = 1e-3
"""Deepest a kept draped garment's vertex may be inside the body [m]."""
MAX_SEAM_GAP = 1e-3
"""Largest seam gap before welding a kept garment may have had [m]."""
MAX_DROP = 0.2
"""Farthest a kept garment may have slid down from where its pattern puts it [m] (the median over
its vertices of pattern height minus draped height). Drapes that settle sit up to about 11 cm low
(trousers on a soft waistband); skirts that slid off the hips sat 35-50 cm low."""


DESIGNS = ("own", "wide", "templates", "all")
"""Design sources of ``synth --designs``: the project's own generator in its standard ranges
(:data:`~warpgarment.pattern.DESIGN_RANGES`, what the shipped priors were trained on), the own
generator in its widened ranges (:data:`~warpgarment.pattern.designs.WIDE_RANGES`; skirts and
dresses also in 2 to 8 gores), the category's templates, or all: the widened generator and the
templates, half and half."""


def shared_templates() -> list[Path]:
    """The public templates beside the project (``../shared/patterns``, in a checkout of the
    workplace; none elsewhere)."""
    folder = Path(__file__).resolve().parents[3] / "shared" / "patterns"
    return sorted(folder.glob("*.json")) if folder.is_dir() else []


@dataclass(frozen=True)
class SynthConfig:
    """The settings of a run; the same settings make the same dataset."""

    category: str
    count: int
    seed: int = 0
    samples_per_garment: int = SAMPLES_PER_GARMENT
    size: int = 256
    """Image side [px]."""
    spacing: float = 0.035
    """Mesh spacing [m] (about 1,000 vertices per garment)."""
    shape: tuple = ()
    """Fixed body phenotypes as (name, value) pairs, instead of drawn ones (each in its range)."""
    designs: str = "own"
    """Where each garment's design comes from (:data:`DESIGNS`)."""
    templates: tuple = ()
    """Template files (GarmentCode-format JSON) of the category to draw from; empty: those of
    :func:`shared_templates`."""
    holdout: tuple = ()
    """Template names (file stems) no garment is drawn from (kept for a test set)."""
    motions: tuple = ()
    """Built-in motions drawn from (equally likely); empty: :data:`ranges.MOTION_CHOICES`."""

    def __post_init__(self) -> None:
        from ..body.motion import MOTIONS
        from ..pattern import CATEGORIES

        bad = sorted(set(self.motions) - set(MOTIONS))
        if bad:
            raise ValueError(f"--motions {bad}: expected built-in motions, of {list(MOTIONS)}")
        if self.designs not in DESIGNS:
            raise ValueError(f"--designs {self.designs!r}: expected one of {list(DESIGNS)}")
        if self.designs in ("templates", "all") and not self.template_files():
            raise ValueError(f"--designs {self.designs}: no {self.category} template to draw "
                             f"from (--template FILE.json, or the shared templates; held out: "
                             f"{list(self.holdout)})")

        if self.category not in CATEGORIES:
            raise ValueError(f"--category {self.category!r}: expected one of {list(CATEGORIES)}")
        if int(self.count) != self.count or self.count < 1:
            raise ValueError(f"--count {self.count!r}: expected at least 1 garment")
        most = ranges.MOTION_FRAMES - int(round(0.5 * ranges.FPS))
        if int(self.samples_per_garment) != self.samples_per_garment or \
                not 1 <= self.samples_per_garment <= most:
            raise ValueError(f"--samples-per-garment {self.samples_per_garment!r}: expected 1 to "
                             f"{most} (frames of the motion after its ease-in)")
        if int(self.size) != self.size or not 32 <= self.size <= 2048:
            raise ValueError(f"--size {self.size!r}: expected an image side in [32, 2048] px")
        if not 0.01 <= self.spacing <= 0.1:
            raise ValueError(f"spacing {self.spacing!r}: expected [0.01, 0.1] m")
        ranges.check_shape(dict(self.shape))

    def command(self, out) -> str:
        """The ``warpgarment synth`` command that makes this run into ``out`` (flags at their
        defaults left out)."""
        words = ["warpgarment synth", f"--category {self.category}", f"--count {self.count}",
                 f"--seed {self.seed}", f"--samples-per-garment {self.samples_per_garment}"]
        if self.size != 256:
            words.append(f"--size {self.size}")
        if self.spacing != 0.035:
            words.append(f"--spacing {self.spacing!r}")
        if self.shape:
            words.append("--shape " + " ".join(f"{k}={v!r}" for k, v in self.shape))
        if self.designs != "own":
            words.append(f"--designs {self.designs}")
        for flag, values in (("--template", self.templates), ("--holdout", self.holdout),
                             ("--motions", self.motions)):
            if values:
                words.append(flag + " " + " ".join(map(str, values)))
        return " ".join(words + [f"--out {out}"])

    def template_files(self) -> list[Path]:
        """The template files garments are drawn from: :attr:`templates` (else the shared
        ones) whose names say the category, less those held out."""
        from ..pattern.spec import category_of

        files = [Path(t) for t in self.templates] or shared_templates()
        return [f for f in files if category_of(f.name) == self.category
                and f.stem not in set(self.holdout)]


def garment_id(config: SynthConfig, index: int) -> str:
    return f"{config.category}_{config.seed}_{index:05d}"


def sample_id(config: SynthConfig, index: int, k: int) -> str:
    return f"{garment_id(config, index)}_{k:02d}"


def _rng(config: SynthConfig, index: int, *stream: int) -> np.random.Generator:
    from ..pattern import CATEGORIES

    return np.random.default_rng([config.seed, CATEGORIES.index(config.category), index, *stream])


def garment_seed(config: SynthConfig, index: int, attempt: int) -> int:
    """The pattern seed of a garment's ``attempt``-th try (a fixed function of the run's seed,
    the category and the index)."""
    return int(_rng(config, index, 1, attempt).integers(0, 2**31 - 1))


def check_drape(garment, body) -> str:
    """Why a draped garment may not be kept ('' when it may): manifold (the simulator's cloth
    builds), seams closed, still where its pattern puts it (not slid down the body), no vertex
    inside the body, no collapsed triangle."""
    from ..pattern import triangle_angles

    r = garment.report
    if r["largest_seam_gap_before_welding"] > MAX_SEAM_GAP:
        return f"seam gap {r['largest_seam_gap_before_welding'] * 1e3:.2f} mm"
    if garment.pattern.frame == "body":
        drop = float(np.median(garment.uv[:, 1] - garment.rest_positions[:, 1]))
    else:  # a specification's panels lie in their own frames: the waist's drop
        from ..garment import waist_drop

        drop = waist_drop(garment, body) or 0.0
    if drop > MAX_DROP:
        return f"slid {drop * 100:.0f} cm down the body"
    depth = float(-body.collider(query_radius=0.05).signed_distance(garment.rest_positions).max())
    if depth > MAX_PENETRATION:
        return f"a vertex {depth * 1e3:.2f} mm inside the body"
    largest = float(triangle_angles(garment.rest_positions, garment.faces).max())
    if not largest <= MAX_DRAPED_ANGLE:
        return f"a draped triangle angle of {largest:.1f} degrees"
    try:
        garment.cloth()
    except ValueError as exc:
        return f"not manifold ({exc})"
    return ""


def design_source(config: SynthConfig, index: int) -> str | None:
    """The template file a garment is drawn from (None: the project's own generator), a fixed
    function of the run's settings and the garment's index."""
    if config.designs in ("own", "wide"):
        return None
    rng = _rng(config, index, 4)
    if config.designs == "all" and rng.random() < 0.5:
        return None
    files = config.template_files()
    return str(files[int(rng.integers(len(files)))])


WIDE_GORES = {"skirt": (2, 2, 4, 6, 8), "dress": (2, 2, 2, 4, 6, 8)}
"""Panel counts a widened design of a skirt or a dress is drawn from (equally likely entries)."""


def garment_pattern(category: str, source: str, canonical, seed: int, template=None):
    """The pattern of a garment the factory draws by ``seed``: from the project's generator in
    its standard ranges (``source`` "own") or its widened ones ("wide", skirts and dresses also
    gored, :data:`WIDE_GORES`), or from the GarmentCode-format ``template`` file ("template":
    varied within its own ranges, graded to the canonical body)."""
    from ..body.measure import measure
    from ..pattern import make_pattern
    from ..pattern.grading import spec_pattern
    from ..pattern.spec import read_spec

    if source == "own":
        return make_pattern(category, measure(canonical), seed=seed)
    if source == "wide":
        gores = WIDE_GORES.get(category, (2,))
        panels = gores[int(np.random.default_rng([seed, 1]).integers(len(gores)))]
        return make_pattern(category, measure(canonical), seed=seed, panels=panels, wide=True)
    if source != "template" or template is None:
        raise ValueError(f"design source {source!r}: expected own, wide, or template with a file")
    spec = read_spec(template)
    if spec.parameters:
        spec = spec.varied(seed)
    pattern, _ = spec_pattern(spec, canonical)
    return pattern


def _pattern(config: SynthConfig, canonical, seed: int, template: str | None):
    source = "template" if template is not None else ("own" if config.designs == "own"
                                                      else "wide")
    return garment_pattern(config.category, source, canonical, seed, template)


def _drape(config: SynthConfig, index: int, canonical):
    """The rest garment (first attempt whose drape passes :func:`check_drape`), cut into the
    category's canonical panels where its pattern is not already them
    (:func:`warpgarment.isp.canonical.cut`), or (None, reasons): (garment, seed, reasons,
    canonical cut or None, template file or None)."""
    from dataclasses import replace

    from ..garment import drape, settle_again
    from ..isp.canonical import cut, is_canonical

    template = design_source(config, index)
    reasons = []
    for attempt in range(ATTEMPTS):
        seed = garment_seed(config, index, attempt)
        try:
            pattern = _pattern(config, canonical, seed, template)
            garment = drape(pattern, canonical, spacing=config.spacing)
            why = check_drape(garment, canonical)
            canon = None
            if not why and not is_canonical(garment.pattern):
                # the cut mesh's new triangles and hinges hold the drape a little out of
                # equilibrium: it is settled again (up to centimetres) and checked again
                canon = cut(garment, canonical, config.category)
                garment = settle_again(canon.garment, canonical)
                canon = replace(canon, garment=garment)
                why = check_drape(garment, canonical)
        except ValueError as exc:  # a pattern that cannot be sewn or cut
            why = str(exc)
        if not why:
            return garment, seed, reasons, canon, template
        reasons.append(f"seed {seed}: {why}")
    return None, None, reasons, None, template


def _motion_poses(config: SynthConfig, index: int):
    """(motion name, per-frame poses, offsets, jitter, the motion's holds) over the morph and the
    motion."""
    from ..body import builtin_motion
    from ..body.motion import blend_pose

    rng = _rng(config, index, 2)
    choices = tuple(config.motions) or ranges.MOTION_CHOICES
    name = choices[int(rng.integers(len(choices)))]
    jitter = ranges.draw_jitter(rng)
    motion = builtin_motion(name)
    phase = float(rng.uniform(0.0, motion.duration))
    if motion.holds:  # the hands take the garment at their moment: from the motion's start
        phase = 0.0
    frames = ranges.MOTION_FRAMES
    rot, off = motion.sample(ranges.FPS, int(round(phase * ranges.FPS)) + frames)
    rot, off = rot[-frames:], off[-frames:] - off[-frames]
    ramp = int(round(0.5 * ranges.FPS))
    poses, offsets = [], []
    for k in range(frames):
        pose = {j: rot[k, i] for i, j in enumerate(motion.joints)}
        for j, r in jitter.items():
            pose[j] = pose.get(j, np.zeros(3)) + r
        w = min(1.0, (k + 1) / ramp)
        poses.append(blend_pose(pose, w))
        offsets.append(off[k] * w)
    return name, poses, np.asarray(offsets), jitter, motion.holds


def garment_task(config: SynthConfig, index: int,
                 skip: frozenset = frozenset()) -> tuple[list[dict], dict]:
    """Make one garment's samples, on one torch thread (the factory's results depend on it; the
    caller's thread count is restored afterwards).

    Returns: (manifest rows, {sample id: {file name: bytes}}). One row
    with ``rejected`` (and no files) when no attempt drapes cleanly; samples whose ids are in
    ``skip`` (already written) get a row but no files. Writes nothing itself, so that any
    executor (a local process, a Ray worker on another machine) can run it.

    Steps: a pattern drawn by the garment's seed, draped at rest on the canonical body; a body
    shape drawn from :data:`ranges.PHENOTYPE_RANGES` and a motion with a static pose jitter; the
    simulator carries the garment over :data:`ranges.MORPH_FRAMES` frames from the canonical body
    to the sampled one (vertices interpolated), then through :data:`ranges.MOTION_FRAMES` frames
    of the motion; ``samples_per_garment`` states are taken at evenly spaced frames of the motion
    after its half-second ease-in, each rendered from a random yaw and pitch.
    """
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _garment_task(config, index, skip)
    finally:
        torch.set_num_threads(threads)


def _garment_task(config: SynthConfig, index: int, skip: frozenset):
    import sim

    from ..body import body_model
    from ..render import GARMENT_DEPTH_OFFSET, Camera, body_maps, encode_normals, render

    t0 = time.perf_counter()
    model = body_model("anny")
    canonical = model.body()
    gid = garment_id(config, index)
    garment, seed, reasons, canon, template = _drape(config, index, canonical)
    if garment is None:
        return [{"id": gid, "garment": gid, "rejected": "; ".join(reasons), "attempts": ATTEMPTS,
                 "seconds": round(time.perf_counter() - t0, 3), "category": config.category}], {}
    drape_seconds = time.perf_counter() - t0
    rng = _rng(config, index, 3)
    shape = dict(config.shape) or ranges.draw_shape(rng)
    shape_full = model.full_shape(shape)
    motion, poses, offsets, jitter, holds = _motion_poses(config, index)
    target_rest = model.posed_vertices(shapes=[shape_full], poses=[{}])[0]
    bodies = model.posed_vertices(shapes=[shape_full] * len(poses), poses=poses) + \
        offsets[:, None, :]
    ramp = int(round(0.5 * ranges.FPS))
    picks = np.linspace(ramp, len(poses) - 1, config.samples_per_garment).round().astype(int)
    collider = canonical.collider(query_radius=0.05)
    s = sim.Simulator(garment.cloth(), garment.rest_positions, collider, dt=1.0 / ranges.FPS)
    for k in range(1, ranges.MORPH_FRAMES + 1):
        a = k / ranges.MORPH_FRAMES
        a = a * a * (3 - 2 * a)  # smooth start and stop
        s.step(collider_vertices=(1 - a) * canonical.vertices + a * target_rest)
    states, penetrations = _through_motion(s, bodies, set(picks), holds, canonical.parts)
    sim_seconds = time.perf_counter() - t0 - drape_seconds
    rows, files = [], {}
    split = ranges.split_of(seed)
    faces = garment.faces
    for j, k in enumerate(picks):
        ts = time.perf_counter()
        sid = sample_id(config, index, j)
        yaw = float(rng.uniform(*ranges.YAW_RANGE))
        pitch = float(rng.uniform(*ranges.PITCH_RANGE))
        row = {"id": sid, "garment": gid, "category": config.category, "garment_seed": seed,
               "body_seed": [config.seed, index, 3], "motion": motion,
               "frame": int(ranges.MORPH_FRAMES + k + 1), "yaw": yaw, "pitch": pitch,
               "split": split, "vertices": garment.vertex_count,
               "design_source": ("template" if template is not None else
                                 "wide" if config.designs in ("wide", "all") else "own"),
               "template": None if template is None else Path(template).stem,
               "penetration_m": float(penetrations[k]), "attempts": len(reasons) + 1}
        if sid in skip:
            rows.append({**row, "seconds": 0.0})
            continue
        body_v = bodies[k]
        camera = Camera.framing(body_v, size=config.size, yaw=yaw, pitch=pitch)
        x = states[k].astype(np.float64)
        r = render([(x, faces), (body_v, canonical.faces)], camera,
                   depth_offsets=(GARMENT_DEPTH_OFFSET, 0.0))
        mask = r.mask(0)
        body_obj = _BodyView(body_v, canonical.faces, canonical.parts)
        maps = body_maps(body_obj, camera)
        normals = np.where(mask[..., None], r.normals, 0.0).astype(np.float32)
        pose = poses[k]
        joints = sorted(pose)
        arrays = {
            "rest_positions": garment.rest_positions.astype(np.float32),
            "positions": states[k], "faces": faces.astype(np.int32),
            "uv": garment.uv.astype(np.float32), "face_uv": garment.face_uv.astype(np.float32),
            "panel_ids": garment.panel_ids.astype(np.int32),
            "panel_names": np.array(garment.panel_names),
            "seam_edges": garment.seam_edges.astype(np.int32),
            "category": np.array(config.category),
            "design": np.array(json.dumps(garment.pattern.design, sort_keys=True)),
            "garment_seed": np.array(seed, np.int64),
            "body_shape": np.array(json.dumps(shape_full, sort_keys=True)),
            "pose_joints": np.array(joints),
            "pose_rotations": np.array([pose[j] for j in joints], np.float32).reshape(-1, 3),
            "pose_offset": offsets[k].astype(np.float32),
            "body_vertices": body_v.astype(np.float32),
            "normals": normals, "mask": mask, "body_mask": r.mask(1),
            "front_parts": maps.front_parts, "front_xyz": maps.front_xyz.astype(np.float16),
            "back_parts": maps.back_parts, "back_xyz": maps.back_xyz.astype(np.float16),
            "camera": np.array(json.dumps(camera.to_dict(), sort_keys=True)),
            "frame": np.array(row["frame"], np.int64),
        }
        if canon is not None:
            arrays.update(canonical_arrays(canon))
        body_json = {"backend": "anny", "shape": shape_full,
                     "pose": {j: [float(v) for v in pose[j]] for j in joints},
                     "offset": [float(v) for v in offsets[k]], "camera": camera.to_dict()}
        files[sid] = sample_files(arrays=arrays, body_json=body_json,
                                  normal_png=encode_normals(normals, mask),
                                  mask_png=(mask * 255).astype(np.uint8))
        rows.append({**row, "seconds": round(time.perf_counter() - ts + (drape_seconds +
                                                                        sim_seconds)
                                             / len(picks), 3)})
    return rows, files


def _through_motion(s, bodies, picks: set, holds, parts):
    """Step the simulator ``s`` through the motion's ``bodies`` and its ``holds``
    (:class:`~warpgarment.holding.Holding`); (states, deepest penetrations) at the frames in
    ``picks``."""
    from ..holding import Holding

    holding = Holding(holds, parts, ranges.FPS)
    states, penetrations = {}, {}
    for k in range(len(bodies)):
        s, stats = holding.step(s, k, bodies[k])
        if k in picks:
            states[k] = s.x.numpy().astype(np.float32).copy()
            penetrations[k] = stats.max_penetration
    return states, penetrations


def canonical_arrays(canon) -> dict:
    """The ``canon_*`` arrays of a sample whose garment was cut into canonical panels, and its
    ``face_stiffness`` where it has a waistband (:data:`~warpgarment.synth.sample.SAMPLE_KEYS`)."""
    panels = canon.pattern.panels
    out = {
        "canon_face_uv": canon.face_uv.astype(np.float32),
        "canon_panel_ids": canon.panel_ids.astype(np.int32),
        "canon_panel_names": np.array([p.name for p in panels]),
        "canon_panel_sides": np.array([p.side for p in panels], np.int32),
        "canon_outline": np.concatenate([p.outline for p in panels]).astype(np.float64),
        "canon_outline_panel": np.concatenate([np.full(len(p.outline), k, np.int32)
                                               for k, p in enumerate(panels)]),
        "canon_outline_labels": np.array([lab for p in panels for lab in p.labels]),
    }
    if canon.garment.face_stiffness is not None:  # the waistband it is simulated with
        out["face_stiffness"] = np.asarray(canon.garment.face_stiffness, np.float32)
    return out


def canonical_pattern(sample, category: str):
    """The canonical pattern a sample's ``canon_*`` arrays hold (None without them)."""
    from ..pattern.pattern import Panel, Pattern

    if "canon_outline" not in sample:
        return None
    owner = np.asarray(sample["canon_outline_panel"])
    labels = np.asarray(sample["canon_outline_labels"]).astype(str)
    outline = np.asarray(sample["canon_outline"], np.float64)
    panels = tuple(Panel(str(n), outline[owner == k], tuple(str(x) for x in labels[owner == k]),
                         int(side))
                   for k, (n, side) in enumerate(zip(sample["canon_panel_names"],
                                                     sample["canon_panel_sides"])))
    return Pattern(category, {}, panels)


@dataclass(frozen=True)
class _BodyView:
    """The posed body as render and body_maps need it."""

    vertices: np.ndarray
    faces: np.ndarray
    parts: np.ndarray


def write_folder(final: Path, files: dict[str, bytes]) -> None:
    """Write files into a temporary folder beside ``final`` and move it into place (nothing
    half-written is ever at ``final``)."""
    from ..io import umask

    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=final.parent))
    try:
        for name, data in files.items():
            (tmp / name).write_bytes(data)
        os.chmod(tmp, 0o777 & ~umask())
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def config_dict(config: SynthConfig) -> dict:
    d = asdict(config)
    d["shape"] = dict(config.shape)
    return d
