"""Plain numpy meshes to write as USD, and their validation. No pxr here.

Dimensions: T time samples, V vertices, F triangles, S seams.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Skeleton:
    """A joint hierarchy for UsdSkel: joints at rest are translations only (their rest frames are
    axis-aligned), so a DCC poses them by rotating about world-aligned axes."""

    joint_names: tuple[str, ...]
    """Joint names, (J,); characters other than letters, digits and underscores become '_'."""
    parents: np.ndarray
    """Parent of each joint, -1 for a root, parents before children, (J,) int."""
    positions: np.ndarray
    """Rest (bind) position of each joint [m], (J, 3)."""


@dataclass(frozen=True)
class MeshAsset:
    """A triangle mesh, optionally animated, with the garment data DCC tools and simulators use."""

    name: str
    """Prim name: letters, digits and underscores, not starting with a digit."""
    points: np.ndarray
    """Vertex positions [m], (V, 3) or time samples (T, V, 3); written as float32."""
    faces: np.ndarray
    """Triangles, (F, 3) int, counter-clockwise seen from outside."""
    uv: np.ndarray | None = None
    """Texture coordinates per vertex, (V, 2); written as faceVarying indexed ``primvars:st``."""
    rest_points: np.ndarray | None = None
    """Rest shape [m], (V, 3); written as the ``primvars:rest`` point primvar."""
    pattern: np.ndarray | None = None
    """Sewing-pattern coordinates [m], (V, 2); written as ``primvars:pattern``."""
    panel_ids: np.ndarray | None = None
    """Panel index of each face, (F,) int in [0, len(panel_names))."""
    panel_names: tuple[str, ...] = ()
    """Name of each panel; one GeomSubset (familyName "panel") per panel."""
    seams: np.ndarray | None = None
    """Sewn vertex pairs, (S, 2) int; written as ``warpgarment:seams``."""
    display_color: tuple[float, float, float] = (0.8, 0.8, 0.8)
    """Base colour, linear RGB in [0, 1]."""
    material: dict = field(default_factory=dict)
    """Cloth material parameters by name (density, thickness, youngs_modulus, poisson_ratio,
    bending_multiplier, ...), SI units; written as ``warpgarment:material:<name>``."""
    attributes: dict = field(default_factory=dict)
    """Extra custom attributes, name -> float, int, str, bool or 1-D numeric array; written under
    the ``warpgarment:`` namespace."""
    collider: bool = False
    """Apply UsdPhysics collision to the mesh (a body)."""
    skeleton: Skeleton | None = None
    """Skin the mesh to this skeleton with UsdSkel (needs joint_indices and joint_weights)."""
    joint_indices: np.ndarray | None = None
    """Joints influencing each vertex, (V, K) int."""
    joint_weights: np.ndarray | None = None
    """Their weights, summing to 1 per vertex, (V, K) float."""
    state: str = ""
    """With ``states``: the name of the state ``points`` holds, the variant selected."""
    states: dict = field(default_factory=dict)
    """Other states of the same mesh, name -> vertex positions [m], (V, 3): with them the mesh
    gets a ``state`` variant set, one variant per state (``state`` and each of these), each
    setting ``points`` (a DCC switches between them; readers that know no variants see the
    selected one). Not with time samples."""

    @property
    def frame_count(self) -> int:
        return 1 if np.asarray(self.points).ndim == 2 else int(np.asarray(self.points).shape[0])

    @property
    def vertex_count(self) -> int:
        return int(np.asarray(self.points).shape[-2])


def validate_asset(asset: MeshAsset) -> None:
    """Raise ValueError naming the asset and the problem when it cannot be written as it is."""
    n = f"asset {asset.name!r}"
    if not isinstance(asset.name, str) or not _NAME.match(asset.name):
        raise ValueError(f"asset name {asset.name!r}: expected letters, digits and underscores, "
                         "not starting with a digit")
    pts = np.asarray(asset.points)
    if pts.ndim not in (2, 3) or pts.shape[-1] != 3 or pts.shape[-2] == 0:
        raise ValueError(f"{n}: points must have shape (V, 3) or (T, V, 3), got {pts.shape}")
    if not np.issubdtype(pts.dtype, np.number) or not np.isfinite(pts).all():
        raise ValueError(f"{n}: points contain NaN or inf (or are not numeric)")
    v = pts.shape[-2]
    faces = np.asarray(asset.faces)
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.shape[0] == 0:
        raise ValueError(f"{n}: faces must have shape (F, 3), got {faces.shape}")
    if not np.issubdtype(faces.dtype, np.integer):
        raise ValueError(f"{n}: faces must be integer vertex indices, got dtype {faces.dtype}")
    if faces.min() < 0 or faces.max() >= v:
        raise ValueError(f"{n}: face index out of range [0, {v}): min {faces.min()}, "
                         f"max {faces.max()}")
    for label, arr, cols in (("uv", asset.uv, 2), ("rest_points", asset.rest_points, 3),
                             ("pattern", asset.pattern, 2)):
        if arr is None:
            continue
        a = np.asarray(arr)
        if a.shape != (v, cols):
            raise ValueError(f"{n}: {label} must have shape ({v}, {cols}), got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"{n}: {label} contains NaN or inf")
    if asset.panel_ids is not None:
        ids = np.asarray(asset.panel_ids)
        if ids.shape != (faces.shape[0],) or not np.issubdtype(ids.dtype, np.integer):
            raise ValueError(f"{n}: panel_ids must be (F,) = ({faces.shape[0]},) integers, "
                             f"got {ids.shape} {ids.dtype}")
        if ids.min() < 0 or ids.max() >= len(asset.panel_names):
            raise ValueError(f"{n}: panel_ids must index panel_names ({len(asset.panel_names)} "
                             "names)")
        for name in asset.panel_names:
            if not _NAME.match(name):
                raise ValueError(f"{n}: panel name {name!r} is not a valid prim name")
    if asset.seams is not None:
        s = np.asarray(asset.seams)
        if s.size and (s.ndim != 2 or s.shape[1] != 2 or s.min() < 0 or s.max() >= v):
            raise ValueError(f"{n}: seams must be (S, 2) vertex indices in [0, {v})")
    if asset.skeleton is not None:
        sk = asset.skeleton
        j = len(sk.joint_names)
        parents = np.asarray(sk.parents)
        if parents.shape != (j,) or np.asarray(sk.positions).shape != (j, 3):
            raise ValueError(f"{n}: skeleton parents and positions must be ({j},) and ({j}, 3)")
        if any(p >= k for k, p in enumerate(parents)):
            raise ValueError(f"{n}: skeleton parents must come before their children")
        idx, w = asset.joint_indices, asset.joint_weights
        if idx is None or w is None or np.asarray(idx).shape != np.asarray(w).shape or \
                np.asarray(idx).ndim != 2 or np.asarray(idx).shape[0] != v:
            raise ValueError(f"{n}: a skeleton needs joint_indices and joint_weights of shape "
                             f"({v}, K)")
        if np.asarray(idx).min() < 0 or np.asarray(idx).max() >= j:
            raise ValueError(f"{n}: joint_indices must be in [0, {j})")
    if asset.states or asset.state:
        if pts.ndim != 2:
            raise ValueError(f"{n}: states are alternatives to one set of points, not to time "
                             f"samples (points {pts.shape})")
        if not _NAME.match(asset.state or ""):
            raise ValueError(f"{n}: state {asset.state!r}: the selected state needs a name of "
                             "letters, digits and underscores")
        for key, value in asset.states.items():
            a = np.asarray(value)
            if not isinstance(key, str) or not _NAME.match(key) or key == asset.state:
                raise ValueError(f"{n}: state name {key!r}: expected letters, digits and "
                                 f"underscores, other than the selected {asset.state!r}")
            if a.shape != (v, 3) or not np.isfinite(a).all():
                raise ValueError(f"{n}: state {key!r} must be finite ({v}, 3) positions, got "
                                 f"{a.shape}")
    for key in (*asset.material, *asset.attributes):
        if not _NAME.match(key):
            raise ValueError(f"{n}: attribute name {key!r} is not a valid identifier")


def validate_assets(assets) -> None:
    """Validate every asset and check that names are unique and time samples agree."""
    names = [a.name for a in assets]
    if len(set(names)) != len(names):
        raise ValueError(f"assets: names must be unique, got {names}")
    counts = {a.name: a.frame_count for a in assets}
    animated = {k: c for k, c in counts.items() if c > 1}
    if len(set(animated.values())) > 1:
        raise ValueError(f"assets: time-sample counts differ: {animated}")
    for a in assets:
        validate_asset(a)
