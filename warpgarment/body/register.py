"""Registering an Anny body to a body given by another model (an SMPL body, say).

The shape prior's skinning field and the deformation model D are built on Anny's canonical body
and its skeleton, so a body that comes from another model cannot pose their garments directly.
:func:`register_anny` finds the Anny body nearest to it instead: the phenotypes, the rotations of
:data:`JOINT_NAMES` and a translation that bring Anny's semantic joints and surface onto the
given ones (Adam on Anny's own differentiable forward pass; first the joints alone, then joints
and a two-way surface Chamfer, which settles the twists that joint positions leave open). A body
given as a bare mesh of any topology, without joints, is registered by its surface alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .types import JOINT_NAMES, Body, translated

JOINT_ITERATIONS = 100
"""Adam steps on the joints alone (the pose's large rotations)."""
SURFACE_ITERATIONS = 150
"""Adam steps on joints and surface together."""
SAMPLES = 2000
"""Vertices of each surface in the Chamfer term."""
TRUNK_WEIGHT = 0.25
"""Weight of the pelvis, spine, neck, head and collar joints against the limbs' 1: models place
their trunk joints at different depths in the body; the surface term settles the trunk."""


@dataclass(frozen=True)
class Registration:
    """An Anny body registered to a target body."""

    body: Body
    """The Anny body (posed, translated by ``offset``)."""
    shape: dict
    """Anny phenotypes, each in [0, 1]."""
    pose: dict
    """Rotation vector [rad] per semantic joint (:data:`JOINT_NAMES`)."""
    offset: np.ndarray
    """Translation [m] added to the posed Anny body, (3,)."""
    joint_rms_m: float
    """RMS distance between Anny's and the target's semantic joints [m]; NaN without joints."""
    surface_mean_m: float
    """Mean distance from a target vertex to the nearest Anny vertex [m]."""
    surface_p95_m: float
    """Its 95th percentile [m]."""


def _rodrigues(r):
    import torch

    theta = torch.sqrt((r * r).sum(-1, keepdim=True) + 1e-16)
    k = r / theta
    kx, ky, kz = k.unbind(-1)
    zero = torch.zeros_like(kx)
    K = torch.stack([zero, -kz, ky, kz, zero, -kx, -ky, kx, zero], -1).reshape(*r.shape[:-1], 3, 3)
    s, c = torch.sin(theta)[..., None], torch.cos(theta)[..., None]
    eye = torch.eye(3, dtype=r.dtype).expand_as(K)
    return eye + s * K + (1 - c) * (K @ K)


def rest_arm_angle(model) -> float:
    """How far below horizontal Anny's rest pose holds its left upper arm [rad]."""
    from .anny_model import SEMANTIC_BONES

    rest = model.body()
    j = {n: rest.joints[rest.joint_names.index(b)] for n, b in SEMANTIC_BONES.items()}
    d = j["elbow_l"] - j["shoulder_l"]
    return float(np.arctan2(-d[1], d[0]))


def smpl_initial_pose(theta: np.ndarray, arm_angle: float) -> dict:
    """A starting Anny pose from SMPL's 24 axis-angles (72,): the semantic joints' rotations,
    with the shoulders turned from SMPL's T-pose rest to Anny's A-pose rest, whose upper arms
    hang ``arm_angle`` [rad] below horizontal (:func:`rest_arm_angle`)."""
    from scipy.spatial.transform import Rotation

    from .smpl_model import SEMANTIC_JOINTS

    theta = np.asarray(theta, np.float64).reshape(24, 3)
    pose = {name: theta[SEMANTIC_JOINTS[name]].copy() for name in JOINT_NAMES}
    for name, sign in (("shoulder_l", 1.0), ("shoulder_r", -1.0)):
        # the A-pose arm, turned up by the rest angle, lies where SMPL's rest arm does
        lift = Rotation.from_rotvec([0.0, 0.0, sign * arm_angle])
        pose[name] = (Rotation.from_rotvec(pose[name]) * lift).as_rotvec()
    return pose


LIMB_JOINTS = tuple(f"{j}_{s}" for j in ("hip", "knee", "ankle", "shoulder", "elbow", "wrist")
                    for s in "lr")
"""The joints a registration with joints needs (the trunk's are optional)."""


def _targets(vertices, joints: dict | None) -> tuple[np.ndarray, list, np.ndarray]:
    """:func:`register_anny`'s inputs checked: (the target's vertices (N, 3), the names of the
    given joints in :data:`JOINT_NAMES` order, their positions (J, 3))."""
    target = np.asarray(vertices, np.float64)
    if target.ndim != 2 or target.shape[1] != 3 or len(target) < 10 or \
            not np.isfinite(target).all():
        raise ValueError(f"vertices: expected finite (N, 3) points, N >= 10, got {target.shape}")
    joints = dict(joints or {})
    unknown = sorted(set(joints) - set(JOINT_NAMES))
    if unknown:
        raise ValueError(f"joints: unknown semantic joint(s) {unknown}")
    missing = [j for j in LIMB_JOINTS if j not in joints]
    if joints and missing:
        raise ValueError(f"joints: missing the limb joint(s) {missing}")
    names = [j for j in JOINT_NAMES if j in joints]
    goal = np.array([np.asarray(joints[j], np.float64).reshape(-1) for j in names] or
                    np.zeros((0, 3)))
    if goal.shape != (len(names), 3) or not np.isfinite(goal).all():
        raise ValueError("joints: expected a finite (3,) position per joint")
    return target, names, goal


def register_anny(vertices, joints: dict | None = None, *, init_pose: dict | None = None,
                  joint_iterations: int = JOINT_ITERATIONS,
                  surface_iterations: int = SURFACE_ITERATIONS, samples: int = SAMPLES,
                  seed: int = 0, progress: bool = False) -> Registration:
    """The Anny body nearest a target body.

    Args:
        vertices: the target's surface vertices [m], (N, 3), in the project's frame (Y up,
            facing +Z); any topology (SMPL, SMPL-X, a scan).
        joints: semantic joint name (:data:`JOINT_NAMES`) -> target position [m], (3,); at
            least the limbs' joints (hips, knees, ankles, shoulders, elbows, wrists). None (or
            empty): the surface alone, from a standing start (``init_pose``, the rest pose by
            default) placed at the centre of the target's extent; the first phase then moves
            only the whole body (placement, root rotation, phenotypes), the second every joint.
        init_pose: a starting pose (semantic joint -> rotation vector); zeros by default.
        joint_iterations, surface_iterations: Adam steps of the two phases.
        samples: target and Anny vertices used by the surface term.
        seed: picks those samples.
        progress: show a progress bar.
    """
    import torch
    from tqdm import tqdm

    from .anny_model import SEMANTIC_BONES, Z_UP_TO_Y_UP, AnnyModel

    target, names, goal = _targets(vertices, joints)
    model = AnnyModel()
    m = model.torch_model
    dt = m.dtype
    bones = torch.tensor([model.bone_names.index(SEMANTIC_BONES[j]) for j in JOINT_NAMES])
    picked = torch.tensor([JOINT_NAMES.index(j) for j in names], dtype=torch.long)
    weight = torch.tensor([1.0 if j in LIMB_JOINTS else TRUNK_WEIGHT for j in names], dtype=dt)
    conv = torch.from_numpy(Z_UP_TO_Y_UP).to(dt)
    rng = np.random.default_rng(seed)
    t_idx = rng.choice(len(target), min(samples, len(target)), replace=False)
    goal_t = torch.from_numpy(goal).to(dt)
    target_t = torch.from_numpy(target[t_idx]).to(dt)

    r0 = np.zeros((len(JOINT_NAMES), 3))
    for j, r in (init_pose or {}).items():
        if j not in JOINT_NAMES:
            raise ValueError(f"init_pose: unknown joint {j!r}")
        r0[JOINT_NAMES.index(j)] = np.asarray(r, np.float64)
    rot = torch.tensor(r0, dtype=dt, requires_grad=True)
    logits = torch.zeros(len(model.phenotype_names), dtype=dt, requires_grad=True)
    offset = torch.zeros(3, dtype=dt, requires_grad=True)
    eye4 = torch.eye(4, dtype=dt)[None, None].repeat(1, len(model.bone_names), 1, 1)

    def forward():
        delta = eye4.clone()
        # rotations about the rest pose's world axes, in Anny's Z-up frame
        delta[0, bones, :3, :3] = _rodrigues(rot @ conv)
        ph = {k: torch.sigmoid(logits[i])[None] for i, k in enumerate(model.phenotype_names)}
        out = m(pose_parameters=delta, phenotype_kwargs=ph)
        v = out["vertices"][0] @ conv.T + offset
        j = out["bone_poses"][0, bones[picked], :3, 3] @ conv.T + offset
        return v, j

    with torch.no_grad():
        v, j = forward()
        if names:
            offset += (goal_t - j).mean(0)
        else:  # a standing start at the centre of the target's extent
            centre = (target.min(0) + target.max(0)) / 2
            offset += torch.from_numpy(centre).to(dt) - (v.min(0).values + v.max(0).values) / 2
    a_idx = torch.from_numpy(rng.choice(len(v), min(samples, len(v)), replace=False))

    def chamfer(a, b):
        d = torch.cdist(a, b)
        return (d.min(1).values ** 2).mean() + (d.min(0).values ** 2).mean()

    # with joints: the joints alone, then joints and surface; without: the surface, first moving
    # only the whole body (the root joint's rotation, placement and phenotypes), then all
    whole = torch.zeros(len(JOINT_NAMES), 1, dtype=dt)
    whole[JOINT_NAMES.index("pelvis")] = 1.0
    steps = [(joint_iterations, 0.05, not names), (surface_iterations, 0.01, True)]
    bar = tqdm(total=joint_iterations + surface_iterations, desc="register Anny", unit="step",
               disable=not progress, leave=False)
    for phase, (count, lr, surface) in enumerate(steps):
        opt = torch.optim.Adam([rot, logits, offset], lr=lr if names or phase else 0.02)
        for _ in range(count):
            v, j = forward()
            loss = (weight * ((j - goal_t) ** 2).sum(-1)).sum() / weight.sum() if names else 0.0
            if surface:
                loss = loss + chamfer(v[a_idx], target_t)
            loss = loss + 1e-5 * (rot ** 2).sum()
            opt.zero_grad()
            loss.backward()
            if not names and phase == 0:
                rot.grad *= whole
            opt.step()
            bar.update(1)
            bar.set_postfix(loss_mm=f"{np.sqrt(max(loss.item(), 0.0)) * 1e3:.1f}")
    bar.close()

    shape = {k: float(torch.sigmoid(logits[i].detach()))
             for i, k in enumerate(model.phenotype_names)}
    pose = {name: rot[i].detach().numpy().tolist() for i, name in enumerate(JOINT_NAMES)}
    return _registration(model, shape, pose, offset.detach().numpy().copy(), names, goal,
                         target)


def _registration(model, shape: dict, pose: dict, offset: np.ndarray, names: list,
                  goal: np.ndarray, target: np.ndarray) -> Registration:
    """The registered body and how far it lies from the target's joints and surface."""
    from scipy.spatial import cKDTree

    from .anny_model import SEMANTIC_BONES

    body = translated(model.body(shape=shape, pose=pose), offset)
    got = np.array([body.joints[body.joint_names.index(SEMANTIC_BONES[n])] for n in names])
    dist = cKDTree(body.vertices).query(target)[0]
    rms = float(np.sqrt(((got - goal) ** 2).sum(-1).mean())) if names else float("nan")
    return Registration(body=body, shape=shape, pose=pose, offset=offset, joint_rms_m=rms,
                        surface_mean_m=float(dist.mean()),
                        surface_p95_m=float(np.percentile(dist, 95)))
