"""Writing MeshAssets as a USD stage and reading them back.

The stage has one Xform root (the default prim, ``/World``), one UsdGeom.Mesh per asset with its
first frame as the default value of ``points`` (some readers, Newton's among them, read only that)
and every frame as a time sample (or, for a mesh with several states, a ``state`` variant set
whose variants each set ``points``), a UsdPreviewSurface material per asset, and the body (if any)
with UsdPhysics collision. Files are written to a temporary name beside the target and moved
into place, so a crash never leaves a half-written stage.
"""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .asset import MeshAsset, Skeleton, validate_assets

NAMESPACE = "warpgarment"
"""Namespace of the custom attributes this package writes."""

_EXTENSIONS = (".usda", ".usd", ".usdc")
STATE_VARIANT_SET = "state"
"""Name of the variant set that holds a mesh's states (:attr:`MeshAsset.states`)."""


def _pxr():
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt
    except ImportError as exc:  # pragma: no cover - usd-core is a dependency
        raise ImportError("usd_export needs OpenUSD's Python bindings: pip install usd-core") from exc
    return Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt


def _check_path(path) -> Path:
    path = Path(path)
    if path.suffix.lower() not in _EXTENSIONS:
        raise ValueError(f"{path}: expected a .usda, .usd or .usdc file name")
    return path


def write_stage(path, assets: Sequence[MeshAsset], *, fps: float = 30.0, start_frame: int = 0,
                up_axis: str = "Y", meters_per_unit: float = 1.0, body: MeshAsset | None = None,
                root_attributes: dict | None = None) -> Path:
    """Write meshes (and a collision body) as a USD stage.

    Args:
        path: ``.usda`` (text), ``.usdc`` or ``.usd`` (binary crate) file; parent folders are made.
        assets: garments and other meshes.
        fps: time codes per second (one time code per frame).
        start_frame: time code of the first frame.
        up_axis: ``"Y"`` or ``"Z"``.
        meters_per_unit: stage scale.
        body: a body mesh, written with UsdPhysics collision (its ``collider`` flag is implied).
        root_attributes: custom attributes for the root prim (``warpgarment:<name>``).

    Returns:
        The path written.

    Raises:
        ValueError: an asset is malformed (nothing is written).
    """
    path = _check_path(path)
    everything = list(assets) + ([body] if body is not None else [])
    if not everything:
        raise ValueError("assets: nothing to write")
    validate_assets(everything)
    if up_axis not in ("Y", "Z"):
        raise ValueError(f"up_axis: expected 'Y' or 'Z', got {up_axis!r}")
    if not fps > 0 or not meters_per_unit > 0:
        raise ValueError("fps and meters_per_unit must be positive")
    _, _, Usd, UsdGeom, _, _, _ = _pxr()
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    os.unlink(tmp)  # USD refuses to create a stage over an existing file
    try:
        stage = Usd.Stage.CreateNew(tmp)
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if up_axis == "Y" else UsdGeom.Tokens.z)
        UsdGeom.SetStageMetersPerUnit(stage, float(meters_per_unit))
        frames = max(a.frame_count for a in everything)
        stage.SetStartTimeCode(start_frame)
        stage.SetEndTimeCode(start_frame + frames - 1)
        stage.SetTimeCodesPerSecond(fps)
        stage.SetFramesPerSecond(fps)
        root = UsdGeom.Xform.Define(stage, "/World")
        stage.SetDefaultPrim(root.GetPrim())
        _set_custom(root.GetPrim(), root_attributes or {}, prefix=NAMESPACE)
        for asset in assets:
            _write_mesh(stage, asset, start_frame, collider=asset.collider)
        if body is not None:
            _write_mesh(stage, body, start_frame, collider=True)
        stage.GetRootLayer().Save()
        del stage
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def _set_custom(prim, values: dict, *, prefix: str) -> None:
    _, Sdf, _, _, _, _, Vt = _pxr()
    for key, value in values.items():
        name = f"{prefix}:{key}"
        if isinstance(value, bool):
            prim.CreateAttribute(name, Sdf.ValueTypeNames.Bool, custom=True).Set(value)
        elif isinstance(value, (int, np.integer)):
            prim.CreateAttribute(name, Sdf.ValueTypeNames.Int64, custom=True).Set(int(value))
        elif isinstance(value, (float, np.floating)):
            prim.CreateAttribute(name, Sdf.ValueTypeNames.Double, custom=True).Set(float(value))
        elif isinstance(value, str):
            prim.CreateAttribute(name, Sdf.ValueTypeNames.String, custom=True).Set(value)
        else:
            arr = np.asarray(value)
            if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.number):
                raise ValueError(f"attribute {key!r}: expected a number, string, bool or 1-D "
                                 f"numeric array, got {type(value).__name__}")
            if np.issubdtype(arr.dtype, np.integer):
                prim.CreateAttribute(name, Sdf.ValueTypeNames.Int64Array, custom=True).Set(
                    Vt.Int64Array(arr.astype(np.int64).tolist()))
            else:
                prim.CreateAttribute(name, Sdf.ValueTypeNames.DoubleArray, custom=True).Set(
                    Vt.DoubleArray(arr.astype(np.float64).tolist()))


def _joint_paths(skeleton) -> list[str]:
    names = [re.sub(r"[^A-Za-z0-9_]", "_", n) or "joint" for n in skeleton.joint_names]
    names = [n if not n[0].isdigit() else "_" + n for n in names]
    paths: list[str] = []
    for k, p in enumerate(np.asarray(skeleton.parents)):
        paths.append(names[k] if p < 0 else f"{paths[p]}/{names[k]}")
    return paths


def _write_skeleton(stage, asset: MeshAsset) -> str:
    """A SkelRoot with the asset's Skeleton; returns the path the mesh goes to, under it."""
    Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
    from pxr import UsdSkel

    root = UsdSkel.Root.Define(stage, f"/World/{asset.name}_rig")
    skel = UsdSkel.Skeleton.Define(stage, f"{root.GetPath()}/skeleton")
    sk = asset.skeleton
    pos = np.asarray(sk.positions, dtype=np.float64)
    parents = np.asarray(sk.parents)
    local = np.where(parents[:, None] >= 0, pos - pos[np.maximum(parents, 0)], pos)
    skel.CreateJointsAttr(Vt.TokenArray(_joint_paths(sk)))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray(
        [Gf.Matrix4d(1.0).SetTranslate(Gf.Vec3d(*p.tolist())) for p in pos]))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray(
        [Gf.Matrix4d(1.0).SetTranslate(Gf.Vec3d(*p.tolist())) for p in local]))
    UsdSkel.BindingAPI.Apply(root.GetPrim())
    return f"{root.GetPath()}/{asset.name}"


def _bind_skin(mesh, asset: MeshAsset) -> None:
    Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
    from pxr import UsdSkel

    idx = np.asarray(asset.joint_indices, dtype=np.int32)
    w = np.asarray(asset.joint_weights, dtype=np.float32)
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([mesh.GetPath().GetParentPath().AppendChild("skeleton")])
    binding.CreateJointIndicesPrimvar(False, idx.shape[1]).Set(Vt.IntArray.FromNumpy(idx.reshape(-1)))
    binding.CreateJointWeightsPrimvar(False, w.shape[1]).Set(Vt.FloatArray.FromNumpy(w.reshape(-1)))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))


def _write_mesh(stage, asset: MeshAsset, start: int, *, collider: bool) -> None:
    Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
    path = _write_skeleton(stage, asset) if asset.skeleton is not None else f"/World/{asset.name}"
    mesh = UsdGeom.Mesh.Define(stage, path)
    prim = mesh.GetPrim()
    faces = np.asarray(asset.faces, dtype=np.int32)
    pts = np.asarray(asset.points, dtype=np.float32)
    frames = pts[None] if pts.ndim == 2 else pts
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.reshape(-1)))
    points_attr, extent_attr = mesh.CreatePointsAttr(), mesh.CreateExtentAttr()

    def extent(p):
        return Vt.Vec3fArray([Gf.Vec3f(*p.min(0).tolist()), Gf.Vec3f(*p.max(0).tolist())])

    if asset.states:
        # points only inside the variants: a direct opinion would be stronger than any variant
        variants = mesh.GetPrim().GetVariantSets().AddVariantSet(STATE_VARIANT_SET)
        for name, p in ((asset.state, frames[0]), *asset.states.items()):
            p = np.asarray(p, dtype=np.float32)
            variants.AddVariant(name)
            variants.SetVariantSelection(name)
            with variants.GetVariantEditContext():
                points_attr.Set(Vt.Vec3fArray.FromNumpy(p))
                extent_attr.Set(extent(p))
        variants.SetVariantSelection(asset.state)
    else:
        points_attr.Set(Vt.Vec3fArray.FromNumpy(frames[0]))
        extent_attr.Set(extent(frames[0]))
    if len(frames) > 1:
        for t, p in enumerate(frames):
            points_attr.Set(Vt.Vec3fArray.FromNumpy(p), Usd.TimeCode(start + t))
            extent_attr.Set(extent(p), Usd.TimeCode(start + t))
    api = UsdGeom.PrimvarsAPI(prim)
    api.CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                      UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([Gf.Vec3f(*asset.display_color)]))
    if asset.uv is not None:
        st = api.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
        st.Set(Vt.Vec2fArray.FromNumpy(np.asarray(asset.uv, dtype=np.float32)))
        st.SetIndices(Vt.IntArray.FromNumpy(faces.reshape(-1)))
    if asset.rest_points is not None:
        api.CreatePrimvar("rest", Sdf.ValueTypeNames.Point3fArray, UsdGeom.Tokens.vertex).Set(
            Vt.Vec3fArray.FromNumpy(np.asarray(asset.rest_points, dtype=np.float32)))
    if asset.pattern is not None:
        api.CreatePrimvar("pattern", Sdf.ValueTypeNames.Float2Array, UsdGeom.Tokens.vertex).Set(
            Vt.Vec2fArray.FromNumpy(np.asarray(asset.pattern, dtype=np.float32)))
    if asset.panel_ids is not None:
        ids = np.asarray(asset.panel_ids)
        for k, name in enumerate(asset.panel_names):
            UsdGeom.Subset.CreateGeomSubset(
                mesh, name, UsdGeom.Tokens.face,
                Vt.IntArray.FromNumpy(np.flatnonzero(ids == k).astype(np.int32)), "panel",
                UsdGeom.Tokens.partition)
        UsdGeom.Subset.SetFamilyType(mesh, "panel", UsdGeom.Tokens.partition)
    if asset.seams is not None:
        seams = np.asarray(asset.seams, dtype=np.int32).reshape(-1, 2)
        prim.CreateAttribute(f"{NAMESPACE}:seams", Sdf.ValueTypeNames.Int2Array, custom=True).Set(
            Vt.Vec2iArray.FromNumpy(seams))
    _set_custom(prim, asset.material, prefix=f"{NAMESPACE}:material")
    _set_custom(prim, asset.attributes, prefix=NAMESPACE)
    if asset.skeleton is not None:
        _bind_skin(mesh, asset)
    if collider:
        UsdPhysics.CollisionAPI.Apply(prim)
        UsdPhysics.MeshCollisionAPI.Apply(prim).CreateApproximationAttr(UsdPhysics.Tokens.none)
    # a preview material per asset
    look = UsdShade.Material.Define(stage, f"/World/Looks/{asset.name}_material")
    shader = UsdShade.Shader.Define(stage, f"/World/Looks/{asset.name}_material/preview")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*asset.display_color))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.8 if not collider else 0.5)
    look.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(look)


def read_stage(path) -> list[MeshAsset]:
    """Read the meshes a :func:`write_stage` stage holds (the body last, with ``collider=True``).

    Points come back as float32 (USD's point3f), time samples as (T, V, 3); faces, UV, pattern,
    panels, seams, material and custom attributes as written.
    """
    path = _check_path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such stage")
    Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
    from pxr import Tf

    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException:  # pxr raises (rather than returning None) on a non-stage file
        raise ValueError(f"{path}: not a readable USD stage") from None
    if stage is None:
        raise ValueError(f"{path}: not a readable USD stage")
    out = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        out.append(_read_mesh(prim))
    return sorted(out, key=lambda a: a.collider)


def _read_mesh(prim) -> MeshAsset:
    Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt = _pxr()
    mesh = UsdGeom.Mesh(prim)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
    if not (counts == 3).all():
        raise ValueError(f"{prim.GetPath()}: only triangle meshes are read")
    faces = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64).reshape(-1, 3)
    points_attr = mesh.GetPointsAttr()
    times = points_attr.GetTimeSamples()
    if times:
        points = np.stack([np.asarray(points_attr.Get(t), dtype=np.float32) for t in times])
    else:
        points = np.asarray(points_attr.Get(), dtype=np.float32)
    state, states = "", {}
    variants = prim.GetVariantSets()
    if variants.HasVariantSet(STATE_VARIANT_SET):
        vset = variants.GetVariantSet(STATE_VARIANT_SET)
        state = vset.GetVariantSelection()
        layer = prim.GetStage().GetRootLayer()
        for name in vset.GetVariantNames():
            if name == state:
                continue
            spec = layer.GetAttributeAtPath(prim.GetPath().AppendVariantSelection(
                STATE_VARIANT_SET, name).AppendProperty("points"))
            if spec is not None and spec.default is not None:
                states[name] = np.asarray(spec.default, dtype=np.float32)
    api = UsdGeom.PrimvarsAPI(prim)
    v = points.shape[-2]
    uv = rest = pattern = None
    st = api.GetPrimvar("st")
    if st and st.HasValue():
        values = np.asarray(st.Get(), dtype=np.float32)
        idx = np.asarray(st.GetIndices(), dtype=np.int64) if st.IsIndexed() else np.arange(len(values))
        uv = np.zeros((v, 2), dtype=np.float32)
        uv[faces.reshape(-1)] = values[idx]
    if api.HasPrimvar("rest"):
        rest = np.asarray(api.GetPrimvar("rest").Get(), dtype=np.float32)
    if api.HasPrimvar("pattern"):
        pattern = np.asarray(api.GetPrimvar("pattern").Get(), dtype=np.float32)
    subsets = UsdGeom.Subset.GetGeomSubsets(mesh, UsdGeom.Tokens.face, "panel")
    panel_ids, names = None, ()
    if subsets:
        panel_ids = np.zeros(len(faces), dtype=np.int64)
        names = tuple(s.GetPrim().GetName() for s in subsets)
        for k, s in enumerate(subsets):
            panel_ids[np.asarray(s.GetIndicesAttr().Get(), dtype=np.int64)] = k
    seams = None
    material, attributes = {}, {}
    for attr in prim.GetAttributes():
        name = attr.GetName()
        if not name.startswith(NAMESPACE + ":"):
            continue
        value = attr.Get()
        if name == f"{NAMESPACE}:seams":
            seams = np.asarray(value, dtype=np.int64).reshape(-1, 2)
        elif name.startswith(f"{NAMESPACE}:material:"):
            material[name.split(":", 2)[2]] = value
        else:
            key = name.split(":", 1)[1]
            attributes[key] = np.asarray(value) if hasattr(value, "__len__") and not isinstance(
                value, str) else value
    color = api.GetPrimvar("displayColor").Get()
    skeleton = joint_indices = joint_weights = None
    from pxr import UsdSkel

    if prim.HasAPI(UsdSkel.BindingAPI):
        binding = UsdSkel.BindingAPI(prim)
        targets = binding.GetSkeletonRel().GetTargets()
        if targets:
            skel = UsdSkel.Skeleton(prim.GetStage().GetPrimAtPath(targets[0]))
            joints = list(skel.GetJointsAttr().Get())
            parents = np.array([joints.index(j.rsplit("/", 1)[0]) if "/" in j else -1
                                for j in joints])
            positions = np.array([list(m.ExtractTranslation())
                                  for m in skel.GetBindTransformsAttr().Get()])
            skeleton = Skeleton(tuple(j.rsplit("/", 1)[-1] for j in joints), parents, positions)
            k = binding.GetJointIndicesPrimvar().GetElementSize()
            joint_indices = np.asarray(binding.GetJointIndicesPrimvar().Get()).reshape(-1, k)
            joint_weights = np.asarray(binding.GetJointWeightsPrimvar().Get()).reshape(-1, k)
    return MeshAsset(
        name=prim.GetName(), points=points, faces=faces, uv=uv, rest_points=rest, pattern=pattern,
        panel_ids=panel_ids, panel_names=names, seams=seams,
        display_color=tuple(float(c) for c in color[0]) if color else (0.8, 0.8, 0.8),
        material=material, attributes=attributes,
        collider=prim.HasAPI(UsdPhysics.CollisionAPI), skeleton=skeleton,
        joint_indices=joint_indices, joint_weights=joint_weights, state=state, states=states)


def validation_errors(path) -> list[str]:
    """Messages of every error (not warning) OpenUSD's validators (UsdValidation) report for a
    stage, plus mesh topology problems (UsdGeom.Mesh.ValidateTopology)."""
    _, _, Usd, UsdGeom, _, _, _ = _pxr()
    from pxr import UsdValidation

    stage = Usd.Stage.Open(str(path))
    registry = UsdValidation.ValidationRegistry()
    context = UsdValidation.ValidationContext(registry.GetOrLoadAllValidators())
    errors = [e.GetMessage() for e in context.Validate(stage)
              if e.GetType() == UsdValidation.ValidationErrorType.Error]
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh):
            mesh = UsdGeom.Mesh(prim)
            ok, why = UsdGeom.Mesh.ValidateTopology(
                mesh.GetFaceVertexIndicesAttr().Get(), mesh.GetFaceVertexCountsAttr().Get(),
                len(mesh.GetPointsAttr().Get()))
            if not ok:
                errors.append(f"{prim.GetPath()}: {why}")
    return errors
